# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Scenario files: the paper's four, validation of every kind of bad file, the content hash."""

from __future__ import annotations

import copy
import subprocess
import sys

import pytest
import yaml
from conftest import PAPER_USERS, base_dict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uav_ls_rl.cli import main
from uav_ls_rl.errors import UserError
from uav_ls_rl.scenario import (dump_scenario, load_scenario, scenario_from_dict,
                                shipped_scenarios)

PAPER = {  # name: (snr, nlos, spots, has obstacle), from the table in docs/model.md
    "paper_fig3_snr10": (10, 0.01, [(100, 600)], False),
    "paper_fig3_snr-15": (-15, 0.01, [(100, 600)], False),
    "paper_fig4_beta0.01": (10, 0.01, [(100, 700), (600, 600)], True),
    "paper_fig4_beta0.1": (10, 0.1, [(100, 700), (600, 600)], True),
}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_scenarios_are_shipped_as_model_md_states(name):
    snr, nlos, spots, has_box = PAPER[name]
    sc = load_scenario(shipped_scenarios()[name])
    assert sc.name == name
    assert (sc.cell_edge_snr_db, sc.nlos_factor) == (snr, nlos)
    assert sorted(sc.landing_spots_m) == spots
    assert [list(u) for u in sc.users_m] == PAPER_USERS
    assert (sc.size_m, sc.cell_m, sc.altitude_m, sc.speed_mps, sc.battery_wh) == (
        1000, 100, 40, 12.5, 31)
    assert (sc.flight_power_w, sc.comm_power_w, sc.fading, sc.rayleigh_sigma) == (
        400, 40, "rayleigh_db", 1)
    assert sc.grid_points == 11 and sc.step_s == 8.0
    if has_box:
        (box,) = sc.obstacles
        assert (box.x_m, box.y_m, box.height_m) == ((612, 693), (487, 583), 200)
    else:
        assert sc.obstacles == ()


def test_defaults_fill_optional_keys():
    sc = scenario_from_dict(base_dict(landing_spots_m=None))
    assert (sc.path_loss_exponent, sc.fading, sc.rayleigh_sigma, sc.nlos_factor) == (
        2.0, "rayleigh_db", 1.0, 0.01)
    assert sc.landing_spots_m == () and sc.obstacles == ()


def test_hash_ignores_name_and_spelling_but_not_values():
    a = scenario_from_dict(base_dict())
    renamed = scenario_from_dict(base_dict(name="another"))
    spelled = base_dict(channel={"cell_edge_snr_db": 10.0, "fading": "rayleigh_db"},
                        landing_spots_m=[[100.0, 600.0], [100, 600]])
    assert a.content_hash == renamed.content_hash == scenario_from_dict(spelled).content_hash
    changed = [base_dict(channel={"cell_edge_snr_db": 9}), base_dict(uav={"battery_wh": 30}),
               base_dict(users_m=PAPER_USERS[::-1]), base_dict(landing_spots_m=[])]
    hashes = {scenario_from_dict(d).content_hash for d in changed}
    assert a.content_hash not in hashes and len(hashes) == len(changed)


def test_dump_round_trips(tmp_path):
    sc = load_scenario("paper_fig4_beta0.1")
    path = tmp_path / "copy.yaml"
    path.write_text(dump_scenario(sc))
    assert load_scenario(path) == sc


BAD = [  # (mutation of the base dictionary, key the message must name, reason fragment)
    (lambda d: d.update(extra=1), "extra", "unknown key"),
    (lambda d: d["uav"].update(colour="red"), "uav.colour", "unknown key"),
    (lambda d: d["channel"].update(fadding="none"), "channel.fadding", "unknown key"),
    (lambda d: d.pop("users_m"), "users_m", "missing"),
    (lambda d: d["uav"].pop("battery_wh"), "uav.battery_wh", "missing"),
    (lambda d: d["grid"].pop("cell_m"), "grid.cell_m", "missing"),
    (lambda d: d["channel"].pop("cell_edge_snr_db"), "channel.cell_edge_snr_db", "missing"),
    (lambda d: d.update(name=5), "name", "string"),
    (lambda d: d["uav"].update(speed_mps="fast"), "uav.speed_mps", "number"),
    (lambda d: d["uav"].update(altitude_m=True), "uav.altitude_m", "number"),
    (lambda d: d["uav"].update(speed_mps=0), "uav.speed_mps", "positive"),
    (lambda d: d["uav"].update(battery_wh=-1), "uav.battery_wh", "positive"),
    (lambda d: d["uav"].update(flight_power_w=0), "uav.flight_power_w", "positive"),
    (lambda d: d["uav"].update(comm_power_w=-5), "uav.comm_power_w", "positive"),
    (lambda d: d["uav"].update(start_m=[50, 0]), "uav.start_m", "grid point"),
    (lambda d: d["uav"].update(final_m=[1100, 1000]), "uav.final_m", "outside"),
    (lambda d: d["uav"].update(final_m=[1000]), "uav.final_m", "two numbers"),
    (lambda d: d.update(landing_spots_m=[[150, 600]]), "landing_spots_m[0]", "grid point"),
    (lambda d: d.update(users_m=[[-1, 5]]), "users_m[0]", "outside"),
    (lambda d: d.update(users_m="everywhere"), "users_m", "list"),
    (lambda d: d["grid"].update(cell_m=300), "grid.cell_m", "does not divide"),
    (lambda d: d["grid"].update(size_m=0), "grid.size_m", "positive"),
    (lambda d: d["grid"].update(cell_m=1e-300), "grid.cell_m", "more than 401"),
    (lambda d: d["channel"].update(fading="ricean"), "channel.fading", "one of"),
    (lambda d: d["channel"].update(nlos_factor=2), "channel.nlos_factor", "at most"),
    (lambda d: d["channel"].update(rayleigh_sigma=0), "channel.rayleigh_sigma", "positive"),
    (lambda d: d["channel"].update(cell_edge_snr_db=float("nan")), "channel.cell_edge_snr_db",
     "finite"),
    (lambda d: d.update(obstacles=[{"x_m": [700, 600], "y_m": [0, 1], "height_m": 5}]),
     "obstacles[0].x_m", "greater than max"),
    (lambda d: d.update(obstacles=[{"x_m": [0, 1], "y_m": [0, 1]}]), "obstacles[0].height_m",
     "missing"),
    (lambda d: d.update(obstacles={"x_m": [0, 1]}), "obstacles", "list"),
    (lambda d: d.update(grid=[1000, 100]), "grid", "mapping"),
]


@pytest.mark.parametrize("mutate,key,reason", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_bad_scenarios_name_key_and_reason(mutate, key, reason):
    data = base_dict()
    mutate(data)
    with pytest.raises(UserError) as err:
        scenario_from_dict(data)
    message = str(err.value)
    assert message.startswith(f"{key}: ") and reason in message and "\n" not in message


@pytest.mark.parametrize("text,fragment", [
    ("name: [unclosed\n", "not valid YAML at line"),
    ("", "must be a mapping"),
    ("- just\n- a list\n", "must be a mapping"),
])
def test_unparseable_files_are_rejected(scenario_file, text, fragment):
    path = scenario_file(text)
    with pytest.raises(UserError, match=fragment) as err:
        load_scenario(path)
    assert str(err.value).startswith(str(path))


def test_cli_rejects_bad_file_with_exit_2_one_line_and_writes_nothing(scenario_file, tmp_path):
    data = base_dict()
    data["uav"]["speed_mps"] = -3
    path = scenario_file(data)
    png = tmp_path / "fig.png"
    proc = subprocess.run([sys.executable, "-m", "uav_ls_rl.cli", "optimal", "--scenario",
                           str(path), "--plot", str(png)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "uav.speed_mps" in lines[0] and "positive" in lines[0]
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == [path]


def test_cli_names_missing_scenario(capsys):
    assert main(["optimal", "--scenario", "no_such_scenario"]) == 2
    err = capsys.readouterr().err
    assert "no such scenario file" in err and "paper_fig3_snr10" in err


_JUNK = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 6, 10 ** 6),
                  st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
                  st.lists(st.integers(-2000, 2000), max_size=3),
                  st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


def _paths(data, prefix=()):
    for key, value in data.items():
        yield prefix + (key,)
        if isinstance(value, dict):
            yield from _paths(value, prefix + (key,))


_PATHS = list(_paths(base_dict()))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(_PATHS), junk=_JUNK, action=st.sampled_from(["set", "drop"]))
def test_random_malformed_files_never_crash(path, junk, action):
    """Any mutation is either still valid or rejected with a UserError naming its key."""
    data = copy.deepcopy(base_dict())
    parent = data
    for key in path[:-1]:
        parent = parent[key]
    if action == "drop":
        parent.pop(path[-1])
    else:
        parent[path[-1]] = junk
    try:
        scenario_from_dict(yaml.safe_load(yaml.safe_dump(data)))
    except UserError as exc:
        named = str(exc).split(":")[0].split(".")[0].split("[")[0]
        # the grid frames every point, so a bad grid may surface at a point's key
        assert named == path[0] or (path[0] == "grid" and named in base_dict())
        assert "\n" not in str(exc)
