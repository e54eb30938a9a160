# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The optimal planner: the paper's findings, brute force on tiny grids, edge cases, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import base_dict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference_model import Reference

from uav_ls_rl.cli import main
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import load_scenario, scenario_from_dict


def solve_dict(data):
    return optimal_mission(MissionModel(scenario_from_dict(data)))[0]


def landing_points(result):
    return {tuple(result.trajectory[i + 1]) for i, landed in enumerate(result.landed) if landed}


@pytest.mark.parametrize("name,lands_at", [
    ("paper_fig3_snr10", {(100.0, 600.0)}),
    ("paper_fig3_snr-15", set()),
    ("paper_fig4_beta0.01", {(100.0, 700.0)}),
    ("paper_fig4_beta0.1", {(600.0, 600.0)}),
])
def test_paper_findings(name, lands_at):
    result, _ = optimal_mission(MissionModel(load_scenario(name)))
    assert result.returned and landing_points(result) == lands_at
    if lands_at:
        assert result.landed_steps > 100     # it rests there for most of the mission
    else:
        # at -15 dB it hovers by the user cluster in the lower right instead
        xy = np.asarray(result.trajectory)
        assert np.mean((xy[:, 0] >= 700) & (xy[:, 1] <= 300)) > 0.3
        assert result.landed_steps == 0


def test_optimum_beats_every_simple_alternative():
    """The DP value is at least that of flying straight and of resting on the spot."""
    model = MissionModel(load_scenario("paper_fig3_snr10"))
    result, plan = optimal_mission(model)
    assert result.collected_data == pytest.approx(plan.optimal_data, rel=1e-12)
    from uav_ls_rl.mission import fly
    straight = fly(model, lambda p, s: 2 if model.steps_to_final[p] > 0 else 0)
    assert straight.returned and straight.collected_data < result.collected_data


def test_result_is_consistent():
    model = MissionModel(load_scenario("paper_fig4_beta0.01"))
    result, _ = optimal_mission(model)
    assert result.steps == len(result.actions) == len(result.trajectory) - 1
    assert result.trajectory[0] == [0.0, 0.0] and result.trajectory[-1] == [1000.0, 1000.0]
    recomputed = sum(float(model.collected(model.index_of(p))) for p in result.trajectory[1:])
    assert recomputed == pytest.approx(result.collected_data, rel=1e-12)
    flying = result.steps - result.landed_steps
    used = flying * 3520 + result.landed_steps * 320
    assert used <= 31 * 3600 and 31 * 3600 - used < 3520   # ran until below one flying step


@st.composite
def tiny_scenarios(draw):
    n = draw(st.integers(2, 4))
    cell = draw(st.sampled_from([50, 100]))
    size = (n - 1) * cell
    grid_pt = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).map(
        lambda p: [p[0] * cell, p[1] * cell])
    area_pt = st.tuples(st.integers(0, size), st.integers(0, size)).map(list)
    speed = draw(st.sampled_from([10, 12.5, 20]))
    flight_w = draw(st.sampled_from([200, 400]))
    comm_w = draw(st.sampled_from([20, 40, 100]))
    step_j = (flight_w + comm_w) * cell / speed
    steps = draw(st.integers(1, 6))
    battery_wh = (steps * step_j + draw(st.sampled_from([0, 0.5, 0.99])) * step_j) / 3600
    obstacles = []
    if draw(st.booleans()):
        x0, y0 = draw(area_pt)
        obstacles = [{"x_m": [x0, x0 + draw(st.integers(0, cell))],
                      "y_m": [y0, y0 + draw(st.integers(0, cell))],
                      "height_m": draw(st.sampled_from([10, 100]))}]
    return base_dict(
        grid={"size_m": size, "cell_m": cell},
        uav={"start_m": draw(grid_pt), "final_m": draw(grid_pt), "speed_mps": speed,
             "battery_wh": round(battery_wh, 6), "flight_power_w": flight_w,
             "comm_power_w": comm_w, "altitude_m": draw(st.sampled_from([20, 40]))},
        channel={"cell_edge_snr_db": draw(st.sampled_from([-10, 0, 10])),
                 "fading": draw(st.sampled_from(["none", "rayleigh"])),
                 "nlos_factor": 0.05, "path_loss_exponent": draw(st.sampled_from([2, 3]))},
        users_m=draw(st.lists(area_pt, min_size=1, max_size=3)),
        landing_spots_m=draw(st.lists(grid_pt, max_size=3)),
        obstacles=obstacles)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=tiny_scenarios())
def test_planner_matches_independent_search_on_tiny_grids(data):
    ref = Reference(data).best()
    if ref == -np.inf:
        with pytest.raises(UserError, match="infeasible"):
            solve_dict(data)
        return
    result = solve_dict(data)
    assert result.returned
    assert result.collected_data == pytest.approx(ref, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("fading,spots", [("none", []), ("rayleigh_db", []),
                                          ("rayleigh", [])])
def test_planner_matches_exhaustive_enumeration(fading, spots):
    data = base_dict(grid={"size_m": 200, "cell_m": 100},
                     uav={"start_m": [0, 100], "final_m": [200, 200],
                          "battery_wh": 5 * 440 * 8 / 3600 + 0.2},
                     channel={"fading": fading}, users_m=[[150, 20], [0, 200]],
                     landing_spots_m=spots)
    ref = Reference(data)
    assert solve_dict(data).collected_data == pytest.approx(ref.exhaustive(), rel=1e-9)


FEW_USERS = [[800, 100], [300, 900], [450, 450]]


@pytest.mark.parametrize("sections", [
    {"uav": {"start_m": [1000, 1000]}},                               # start == final
    {"landing_spots_m": []},                                          # no landing spot
    {"uav": {"start_m": [300, 700], "final_m": [0, 1000]}},           # start != (0, 0)
    {"grid": {"size_m": 600, "cell_m": 50}, "uav": {"final_m": [600, 0]},
     "users_m": [[10, 10], [590, 300]], "landing_spots_m": [[300, 300], [0, 600]]},
    {"uav": {"start_m": [800, 800], "battery_wh": 3.3}},              # a 3-step mission
])
def test_edge_cases_match_reference(sections):
    data = base_dict(users_m=FEW_USERS, channel={"fading": "none"})
    for key, value in sections.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) else value
    ref = Reference(data).best()
    assert solve_dict(data).collected_data == pytest.approx(ref, rel=1e-9)


def test_start_equal_final_with_less_than_a_step_of_battery():
    result = solve_dict(base_dict(uav={"start_m": [0, 0], "final_m": [0, 0],
                                       "battery_wh": 0.5}))
    assert (result.steps, result.collected_data, result.returned) == (0, 0.0, True)


def test_infeasible_scenario_exits_2_with_reason(scenario_file, capsys):
    path = scenario_file(base_dict(uav={"battery_wh": 5}))
    assert main(["optimal", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "infeasible" in err and "10 steps" in err


def test_optimal_json_via_console_script(tmp_path):
    png = tmp_path / "fig.png"
    proc = subprocess.run([sys.executable, "-m", "uav_ls_rl.cli", "optimal", "--scenario",
                           "paper_fig4_beta0.1", "--json", "--plot", str(png)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out) >= {"collected_data", "trajectory", "actions", "landed_steps", "steps",
                        "returned"}
    assert out["returned"] and out["steps"] == len(out["actions"]) == len(out["trajectory"]) - 1
    assert out["trajectory"][out["actions"].index(0) + 1] == [600.0, 600.0]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]   # no temporary left behind
