# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The fleet model: scenario rules, association, separation and the exact joint optimum."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest

from conftest import base_dict, write_scenario
from reference_fleet import FleetReference
from uav_ls_rl.cli import main
from uav_ls_rl.errors import UserError
from uav_ls_rl.fleet import FleetModel, separated
from uav_ls_rl.fleet_planner import optimal_fleet_mission
from uav_ls_rl.fleet_priority import plan_fleet, upper_bound
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import fleet_from_dict, load_scenario, scenario_from_dict


def _uav(start, final, battery_wh, altitude_m=40, flight_power_w=100, comm_power_w=100):
    return {"start_m": start, "final_m": final, "altitude_m": altitude_m, "speed_mps": 12.5,
            "battery_wh": battery_wh, "flight_power_w": flight_power_w,
            "comm_power_w": comm_power_w}


def _fleet(uavs, size_m=200, users=((200, 0), (0, 200)), spots=((100, 100),), **channel):
    return {"name": "fleet", "grid": {"size_m": size_m, "cell_m": 100}, "uavs": uavs,
            "channel": {"cell_edge_snr_db": 10, **channel},
            "users_m": [list(u) for u in users], "landing_spots_m": [list(s) for s in spots]}


def random_fleet(rng: random.Random) -> dict:
    """A small random fleet of two: 3 x 3 points, own batteries, altitudes and powers."""
    points = [[x, y] for x in (0, 100, 200) for y in (0, 100, 200)]
    starts = rng.sample(points, 2)
    finals = rng.sample(points, 2)
    uavs = [_uav(starts[u], finals[u], rng.choice([2.5, 3.0, 3.5]),
                 altitude_m=rng.choice([30, 40, 60]), comm_power_w=rng.choice([50, 100]))
            for u in range(2)]
    users = [(rng.randrange(0, 201), rng.randrange(0, 201)) for _ in range(rng.randint(1, 4))]
    spots = rng.sample(points, rng.randint(0, 2))
    fading = rng.choice(["rayleigh_db", "rayleigh", "none"])
    data = _fleet(uavs, users=users, spots=spots, fading=fading)
    if rng.random() < 0.5:
        data["obstacles"] = [{"x_m": [120, 160], "y_m": [20, 180], "height_m": 80}]
    return data


@pytest.mark.parametrize("seed", range(6))
def test_joint_optimum_equals_the_reference(seed):
    data = random_fleet(random.Random(seed))
    expected = FleetReference(data).best()
    fleet = fleet_from_dict(data)
    if expected == -np.inf:
        with pytest.raises(UserError, match="infeasible"):
            optimal_fleet_mission(FleetModel(fleet))
        return
    result, plan = optimal_fleet_mission(FleetModel(fleet))
    assert plan.optimal_data == pytest.approx(expected, rel=1e-9)
    assert result.collected_data == pytest.approx(expected, rel=1e-9)
    assert result.returned
    assert sum(u.collected_data for u in result.uavs) == pytest.approx(expected, rel=1e-9)


def test_a_fleet_of_one_is_the_single_uav_scenario():
    single = base_dict()
    listed = {k: v for k, v in single.items() if k != "uav"}
    listed["uavs"] = [single["uav"]]
    assert scenario_from_dict(listed) == scenario_from_dict(single)
    fleet = fleet_from_dict(listed)
    assert fleet.content_hash == scenario_from_dict(single).content_hash
    result, _ = optimal_fleet_mission(FleetModel(fleet))
    expected, _ = optimal_mission(MissionModel(load_scenario("paper_fig3_snr10")))
    assert result.collected_data == expected.collected_data
    assert result.uavs[0].trajectory == expected.trajectory


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(uav=d["uavs"][0]), "exactly one of uav"),
    (lambda d: d["uavs"][1].update(speed_mps=10), r"uavs\[1\].speed_mps: 10 differs"),
    (lambda d: d["uavs"][1].update(start_m=[0, 0]), r"uavs\[1\].start_m: \(0, 0\) is also"),
    (lambda d: d["uavs"][1].update(final_m=[200, 200]), r"uavs\[1\].final_m"),
    (lambda d: d["uavs"][1].update(battery_wh=-1), r"uavs\[1\].battery_wh: must be positive"),
    (lambda d: d["uavs"][0].pop("altitude_m"), r"uavs\[0\].altitude_m: missing"),
    (lambda d: d.update(uavs=[]), "uavs: must be a non-empty list"),
])
def test_fleet_rules_are_refused_naming_the_key(change, message):
    data = _fleet([_uav([0, 0], [200, 200], 3), _uav([200, 0], [0, 200], 3)])
    change(data)
    with pytest.raises(UserError, match=message):
        fleet_from_dict(data)


def test_separation_holds_and_costs_when_both_want_one_spot():
    # one spot beside both users: each UAV alone would rest there for most of its mission
    uavs = [_uav([0, 0], [200, 200], 2, comm_power_w=20),
            _uav([200, 0], [0, 200], 2, comm_power_w=20)]
    data = _fleet(uavs, users=((100, 100), (120, 80)), spots=((100, 100),))
    model = FleetModel(fleet_from_dict(data))
    result, plan = optimal_fleet_mission(model)
    alone = [optimal_mission(m)[0] for m in model.models]
    assert all(a.landed_steps > 10 for a in alone)
    spot = [100.0, 100.0]
    # together only one can rest on the spot at a time
    steps = max(len(u.trajectory) for u in result.uavs)
    paths = [u.trajectory + [u.trajectory[-1]] * (steps - len(u.trajectory))
             for u in result.uavs]
    for t in range(steps):
        assert paths[0][t] != paths[1][t]
        if t:
            assert not (paths[0][t] == paths[1][t - 1] and paths[1][t] == paths[0][t - 1])
    assert sum(p[t] == spot for p in paths for t in range(1, steps)) < \
        sum(a.landed_steps for a in alone)
    assert result.returned and result.collected_data == pytest.approx(plan.optimal_data)


def test_separation_rule():
    assert separated(np.array([0, 1]), np.array([2, 3]))
    assert not separated(np.array([0, 1]), np.array([2, 2]))        # one point
    assert not separated(np.array([0, 1]), np.array([1, 0]))        # a swap
    assert separated(np.array([0, 1]), np.array([1, 2]))            # a follow is fine
    # crossing diagonals (3 x 3 points: 0 -> 4 and 1 -> 3 cross between the four) are
    # neither a shared point nor a swap: the model allows them
    assert separated(np.array([0, 1]), np.array([4, 3]))
    assert not separated(np.array([[0, 1], [0, 1]]), np.array([[1, 0], [2, 3]])).all()


def test_each_user_is_served_by_its_best_active_uav():
    data = _fleet([_uav([0, 0], [200, 200], 3), _uav([200, 0], [0, 200], 3)],
                  users=((0, 0), (200, 0), (100, 0)))
    model = FleetModel(fleet_from_dict(data))
    at = np.array([model.models[0].index_of([0, 0]), model.models[1].index_of([200, 0])])
    both = np.array([True, True])
    # the user midway is equally far from both: the tie goes to the lower index
    assert model.serving(at, both).tolist() == [0, 1, 0]
    assert model.serving(at, np.array([False, True])).tolist() == [1, 1, 1]
    assert model.serving(at, np.array([False, False])).tolist() == [-1, -1, -1]
    assert model.collected(at, np.array([False, False])) == 0.0
    rates = model.user_rates
    expected = model.step_s * (rates[0, at[0], 0] + rates[1, at[1], 1] + rates[0, at[0], 2])
    assert model.collected(at, both) == pytest.approx(expected)


def test_optimal_command_on_a_fleet(tmp_path, capsys):
    data = random_fleet(random.Random(2))
    path = write_scenario(tmp_path, data)
    assert main(["optimal", "--scenario", str(path), "--json",
                 "--plot", str(tmp_path / "fleet.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["collected_data"] == pytest.approx(FleetReference(data).best(), rel=1e-9)
    assert out["returned"] and len(out["uavs"]) == 2
    assert (tmp_path / "fleet.png").stat().st_size > 10_000


def test_fleets_beyond_the_exact_planner_are_refused_in_one_line(tmp_path, capsys):
    paper = base_dict()
    big = {k: v for k, v in paper.items() if k != "uav"}
    big["uavs"] = [paper["uav"], dict(paper["uav"], start_m=[1000, 0], final_m=[0, 1000])]
    path = write_scenario(tmp_path, big, "big.yaml")
    assert main(["optimal", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "above the limit" in err
    third = dict(paper["uav"], start_m=[0, 1000], final_m=[1000, 0])
    three = dict(big, uavs=big["uavs"] + [third])
    assert main(["optimal", "--scenario", str(write_scenario(tmp_path, three, "3.yaml"))]) == 2
    assert "fleets of up to 2 UAVs" in capsys.readouterr().err
    assert main(["evaluate", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no shipped weights for fleet scenario" in err


@pytest.mark.parametrize("seed", range(6))
def test_the_planner_lies_between_the_optimum_and_the_bound(seed):
    model = FleetModel(fleet_from_dict(random_fleet(random.Random(seed))))
    exact, _ = optimal_fleet_mission(model)
    planned = plan_fleet(model)   # fly_fleet refuses any plan that breaks separation
    assert planned.result.returned
    assert planned.result.collected_data <= exact.collected_data * (1 + 1e-12)
    assert planned.upper_bound >= exact.collected_data * (1 - 1e-12)
    assert planned.upper_bound <= upper_bound(model, iterations=1) * (1 + 1e-12)


def test_the_plan_command_reports_the_gap_and_the_optimum(tmp_path, capsys):
    data = _fleet([_uav([0, 0], [200, 200], 2, comm_power_w=20),
                   _uav([200, 0], [0, 200], 2, comm_power_w=20)],
                  users=((100, 100), (120, 80)), spots=((100, 100),))
    path = write_scenario(tmp_path, data)
    assert main(["plan", "--scenario", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["collected_data"] <= out["optimum"] * (1 + 1e-12) <= out["upper_bound"] * (1 + 1e-9)
    assert out["gap"] == pytest.approx(1 - out["collected_data"] / out["upper_bound"])


def test_plot_draws_a_fleet_and_says_when_it_is_the_planner(tmp_path, capsys):
    uavs = [_uav([0, 0], [200, 200], 2.5), _uav([200, 0], [0, 200], 2.5),
            _uav([0, 100], [200, 100], 2.5)]
    path = write_scenario(tmp_path, _fleet(uavs))
    assert main(["plot", "--scenario", str(path), "--out", str(tmp_path / "three.png")]) == 0
    out = capsys.readouterr().out
    assert "beyond its limit" in out and "below the upper bound" in out
    assert (tmp_path / "three.png").stat().st_size > 10_000
    assert main(["plan", "--scenario", str(path), "--json"]) == 0
    planned = json.loads(capsys.readouterr().out)
    assert planned["returned"] and planned["optimum"] is None and len(planned["uavs"]) == 3
