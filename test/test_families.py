# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Scenario families: deterministic draws, valid scenario files, the shipped families."""

import os
import subprocess
import sys

import pytest
import yaml

from uav_ls_rl.cli import main
from uav_ls_rl.errors import UserError
from uav_ls_rl.families import family_from_dict, load_family, shipped_families
from uav_ls_rl.scenario import dump_scenario, load_scenario

TINY_FAMILY = {
    "name": "tiny_test", "seed": 5, "grid": {"size_m": 400, "cell_m": 100},
    "uav": {"start_m": [0, 0], "final_m": [400, 400], "altitude_m": 40, "speed_mps": 12.5,
            "battery_wh": 8, "flight_power_w": 400, "comm_power_w": 40},
    "channel": {"cell_edge_snr_db": [0, 10]},
    "users": {"count": [2, 4], "clusters": [1, 2], "spread_m": 60},
    "landing_spots": {"count": [1, 2]},
    "buildings": {"count": [0, 1], "width_m": [20, 60], "height_m": [10, 50]},
}

_HASHES = """
import sys
from uav_ls_rl.families import load_family
for name in sys.argv[1:]:
    family = load_family(name)
    print(name, *[family.scenario(i).content_hash for i in range(5)])
"""


def test_a_family_and_an_index_give_the_same_scenario_in_any_process():
    names = sorted(shipped_families())
    assert {"paper_random", "dense_city", "spread_rural", "fine_grids"} <= set(names)
    here = {name: [load_family(name).scenario(i).content_hash for i in range(5)]
            for name in names}
    for seed in ("0", "12345"):   # another process, another hash seed: the same draws
        out = subprocess.run([sys.executable, "-c", _HASHES, *names], capture_output=True,
                             text=True, check=True,
                             env={**os.environ, "PYTHONHASHSEED": seed}).stdout
        there = {line.split()[0]: line.split()[1:] for line in out.splitlines()}
        assert there == here
    for hashes in here.values():   # and different indices give different scenarios
        assert len(set(hashes)) == len(hashes)


def test_paper_random_is_the_papers_setting_with_random_users_and_spot():
    family = load_family("paper_random")
    paper = load_scenario("paper_fig3_snr10")
    counts, spots = set(), set()
    for index in range(30):
        s = family.scenario(index)
        assert s.name == f"paper_random_{index}"
        assert (s.size_m, s.cell_m, s.grid_points) == (1000, 100, 11)
        assert (s.start_m, s.final_m, s.altitude_m, s.speed_mps, s.battery_wh,
                s.flight_power_w, s.comm_power_w) == (
            paper.start_m, paper.final_m, paper.altitude_m, paper.speed_mps,
            paper.battery_wh, paper.flight_power_w, paper.comm_power_w)
        assert (s.cell_edge_snr_db, s.fading, s.nlos_factor) == (10, "rayleigh_db", 0.01)
        assert len(s.landing_spots_m) == 1 and not s.obstacles
        assert 5 <= len(s.users_m) <= 15
        counts.add(len(s.users_m))
        spots.add(s.landing_spots_m[0])
    assert len(counts) > 3 and len(spots) > 10   # drawn per index, not fixed


@pytest.mark.parametrize("name", ["paper_random", "dense_city", "spread_rural", "fine_grids"])
def test_drawn_scenarios_are_plain_scenario_files_every_command_accepts(tmp_path, name, capsys):
    family = load_family(name)
    for index in range(3):
        scenario = family.scenario(index)
        path = tmp_path / f"{name}_{index}.yaml"
        path.write_text(dump_scenario(scenario))
        assert load_scenario(path) == scenario
        for spot in scenario.landing_spots_m:   # spots lie on free ground
            assert not any(o.x_m[0] <= spot[0] <= o.x_m[1] and o.y_m[0] <= spot[1] <= o.y_m[1]
                           for o in scenario.obstacles)
    assert main(["optimal", "--scenario", str(path), "--json"]) == 0
    assert '"returned": true' in capsys.readouterr().out


def test_shipped_families_differ_as_described():
    city = [load_family("dense_city").scenario(i) for i in range(10)]
    rural = [load_family("spread_rural").scenario(i) for i in range(10)]
    fine = [load_family("fine_grids").scenario(i) for i in range(10)]
    assert all(len(s.users_m) >= 20 and len(s.obstacles) >= 4 for s in city)
    assert all(s.grid_points == 16 and not s.obstacles for s in rural)
    assert {s.fading for s in rural} == {"rayleigh", "rayleigh_db"}
    assert {s.grid_points for s in fine} == {21, 41}


def test_a_family_file_draws_within_its_ranges(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY_FAMILY))
    family = load_family(path)
    for index in range(20):
        s = family.scenario(index)
        assert 0 <= s.cell_edge_snr_db <= 10 and 2 <= len(s.users_m) <= 4
        assert 1 <= len(s.landing_spots_m) <= 2 and len(s.obstacles) <= 1
        assert all(0 <= c <= 400 for user in s.users_m for c in user)


@pytest.mark.parametrize("change, message", [
    ({"colour": 1}, "colour: unknown key"),
    ({"users": {"count": [4, 2]}}, "users.count: low 4 is greater than high 2"),
    ({"users": {"count": 2.5}}, "users.count: must be an integer or [low, high]"),
    ({"channel": {"cell_edge_snr_db": 10, "fading": "ricean"}}, "channel.fading: must be one"),
    ({"grid": {"size_m": 400, "cell_m": 100, "points": [5]}}, "exactly one of cell_m"),
    ({"seed": -1}, "seed: must be an integer"),
])
def test_bad_family_files_are_one_line_errors(change, message):
    with pytest.raises(UserError, match=message.replace("[", r"\[")) as error:
        family_from_dict({**TINY_FAMILY, **change})
    assert "\n" not in str(error.value)


def test_a_family_whose_draw_breaks_a_scenario_rule_names_family_and_index():
    family = family_from_dict({**TINY_FAMILY, "uav": {**TINY_FAMILY["uav"], "speed_mps": -1}})
    with pytest.raises(UserError, match=r"family tiny_test, index 3: uav.speed_mps: must be "
                                        r"positive"):
        family.scenario(3)
    with pytest.raises(UserError, match="no such family file"):
        load_family("no_such_family")
