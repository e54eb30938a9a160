# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Tests of the fine-grid trainer: the grid-independent encoding, the curriculum, the preset.

Training budgets are episode counts; the 41 x 41 and 81 x 81 runs are in bench/.
"""

import copy
import dataclasses

import numpy as np
import pytest
import torch
import yaml
from conftest import BASE

from uav_ls_rl import curriculum, dqn, features
from uav_ls_rl.cli import main
from uav_ls_rl.env import encode_observation, observation_size
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.policy import QPolicy, read_metadata
from uav_ls_rl.scenario import scenario_from_dict

#: A 21 x 21 grid (20 m cells) whose 11 x 11 version is the first stage of its curriculum.
SMALL_FINE = {
    "name": "small_fine", "grid": {"size_m": 400, "cell_m": 20},
    "uav": {"start_m": [0, 0], "final_m": [400, 400], "altitude_m": 40, "speed_mps": 12.5,
            "battery_wh": 8, "flight_power_w": 400, "comm_power_w": 40},
    "channel": {"cell_edge_snr_db": 10, "fading": "rayleigh"},
    "users_m": [[400, 0], [300, 100], [0, 400]],
    "landing_spots_m": [[100, 300]],
}


def paper_on(cell_m: float) -> MissionModel:
    """The paper's Fig. 3 scenario with only the cell size changed."""
    data = copy.deepcopy(BASE)
    data["grid"]["cell_m"] = cell_m
    return MissionModel(scenario_from_dict(data))


def train_file(data: dict, tmp_path, episodes: int, *options: str) -> dict:
    """Train the scenario ``data`` as a file with ``uav-ls-rl train``; the weights' metadata."""
    scenario_file = tmp_path / "fine.yaml"
    scenario_file.write_text(yaml.safe_dump(data))
    assert main(["train", "--scenario", str(scenario_file), "--out", str(tmp_path / "out"),
                 "--episodes", str(episodes), "--no-progress", *options]) == 0
    return read_metadata(tmp_path / "out" / "policy.pt")


@pytest.fixture(scope="module")
def small_fine():
    model = MissionModel(scenario_from_dict(SMALL_FINE))
    optimal, _ = optimal_mission(model)
    return model, optimal


def test_fourier_encoding_holds_what_it_claims():
    model = paper_on(25.0)           # 41 x 41, spot at (100, 600), final at (1000, 1000)
    point = model.index_of((250, 500))
    spent = np.array([0, model.energy.flight_units * 10])
    obs = encode_observation(model, [point, point], spent, "fourier")
    assert obs.shape == (2, features.SIZE) == (2, observation_size(model, "fourier"))
    u = np.array([0.25, 0.5])
    np.testing.assert_allclose(obs[0, :2], u)
    k = np.arange(1, features.FOURIER_FREQUENCIES + 1)
    fourier = obs[0, 2:2 + 4 * len(k)].reshape(2, 2 * len(k))
    np.testing.assert_allclose(fourier[:, :len(k)], np.sin(np.pi * u[:, None] * k), atol=1e-6)
    np.testing.assert_allclose(fourier[:, len(k):], np.cos(np.pi * u[:, None] * k), atol=1e-6)
    rest = obs[0, 2 + 4 * len(k):]
    to_final, final_distance = rest[0:2], rest[2]
    to_spot, spot_distance, flag = rest[3:5], rest[5], rest[6]
    np.testing.assert_allclose(to_final, [0.75, 0.5])
    assert final_distance == pytest.approx(0.75)
    np.testing.assert_allclose(to_spot, [-0.15, 0.1], atol=1e-6)
    assert spot_distance == pytest.approx(0.15) and flag == 0
    battery, flying, slack = obs[:, -3], obs[:, -2], obs[:, -1]
    assert battery[0] == 1.0 and battery[1] < 1.0
    left = model.energy.flying_steps_left(spent)
    np.testing.assert_allclose(flying, left / 40, rtol=1e-6)
    np.testing.assert_allclose(slack, (left - model.steps_to_final[point]) / 40, rtol=1e-6)
    assert flying[0] - flying[1] == pytest.approx(10 / 40)
    spot = encode_observation(model, model.index_of((100, 600)), 0, "fourier")[0]
    assert spot[-4] == 1.0 and spot[-5] == 0.0


def test_fourier_encoding_reads_the_same_on_a_coarse_and_a_fine_grid():
    coarse, fine = paper_on(100.0), paper_on(25.0)
    xy = [(0, 0), (300, 700), (100, 600), (1000, 1000), (800, 200)]
    a = encode_observation(coarse, [coarse.index_of(p) for p in xy], np.zeros(5), "fourier")
    b = encode_observation(fine, [fine.index_of(p) for p in xy], np.zeros(5), "fourier")
    np.testing.assert_allclose(a[:, :features.STATIC_SIZE], b[:, :features.STATIC_SIZE],
                               atol=1e-6)
    # Battery columns agree up to one coarse step's rounding of the flying steps left.
    np.testing.assert_allclose(a[:, -3:], b[:, -3:], atol=0.1)


@pytest.mark.parametrize("encoding", ["fourier", "fourier_phase"])
def test_torch_features_equal_the_numpy_encoding(encoding):
    model = paper_on(50.0)
    rng = np.random.default_rng(0)
    point = rng.integers(0, model.num_points, 400)
    spent = rng.integers(0, model.energy.last_spent + 20, 400)
    fast = dqn.torch_observation(model, encoding)(point, spent).numpy()
    np.testing.assert_allclose(fast, encode_observation(model, point, spent, encoding),
                               atol=1e-6)


def test_coarse_grids_and_scenarios():
    assert curriculum.coarse_grids(11) == [] and curriculum.coarse_grids(16) == []
    assert curriculum.coarse_grids(41) == [11, 21]
    assert curriculum.coarse_grids(81) == [11, 21, 41]
    assert curriculum.coarse_grids(40) == [14]
    fine = scenario_from_dict(dict(SMALL_FINE, landing_spots_m=[[100, 300], [120, 280]]))
    coarse = curriculum.coarse_scenario(fine, 11)
    assert (coarse.grid_points, coarse.cell_m, coarse.size_m) == (11, 40.0, 400.0)
    assert (120.0, 280.0) in coarse.landing_spots_m         # a coarse point stays put
    for spot in coarse.landing_spots_m:                       # others snap to a neighbour
        assert min(max(abs(spot[0] - x), abs(spot[1] - y))
                   for x, y in fine.landing_spots_m) <= 20.0
    assert (coarse.battery_wh, coarse.users_m) == (fine.battery_wh, fine.users_m)
    assert coarse.start_m == (0.0, 0.0) and coarse.final_m == (400.0, 400.0)


def test_grid_reward_scale_keeps_q_values_in_the_coarse_grid_units():
    coarse, fine = paper_on(100.0), paper_on(25.0)
    scale_coarse = dqn.reward_scale(coarse, dqn.FINE) * float(coarse.collected(
        np.arange(coarse.num_points)).max())
    scale_fine = dqn.reward_scale(fine, dqn.FINE) * float(fine.collected(
        np.arange(fine.num_points)).max())
    assert scale_coarse == pytest.approx(0.1) and scale_fine == pytest.approx(0.1 / 4)
    assert dqn.reward_scale(coarse, dqn.FINE) == dqn.reward_scale(coarse, dqn.DEFAULT)


def test_auto_preset_by_grid_size():
    assert dqn.auto_preset(paper_on(100.0)) == "default"
    assert dqn.auto_preset(paper_on(50.0)) == "fine"          # 21 x 21
    assert dqn.auto_preset(paper_on(25.0)) == "fine"          # 41 x 41


def test_fine_preset_trains_a_fine_grid_through_its_curriculum(small_fine):
    model, optimal = small_fine
    cfg = dataclasses.replace(dqn.FINE, num_envs=8, buffer_size=20_000, learning_starts=256,
                              batch_size=64)
    state = dqn.new_state(model, cfg, 0)
    reports = []
    reason = curriculum.train(model, cfg, state, optimal_data=optimal.collected_data,
                              episodes=5_000, stop_ratio=0.99,
                              progress=lambda st, eps, ratio, stage=None: reports.append(
                                  (stage, st is state, st.episodes)))
    assert reason == "ratio", f"best greedy ratio only {state.best_ratio:.3f}"
    # Progress is reported in every stage: first the coarse one's own state, then the run's.
    stages = [stage for stage, _, _ in reports]
    assert stages[0] == 11 and stages[-1] is None
    assert stages == sorted(stages, key=lambda stage: stage is None)
    assert all(is_run == (stage is None) for stage, is_run, _ in reports)
    assert state.best_result["returned"] and state.best_result["landed_steps"] > 0
    assert {row[0] for row in state.stages} == {11}          # attempts of one stage
    stage_episodes = sum(row[1] for row in state.stages)
    stage_steps = sum(row[2] for row in state.stages)
    assert max(row[4] for row in state.stages) > 0.9
    # The fine stage counts on from the coarse one and explores from the seeded epsilon.
    fine_rows = [row for row in state.metrics]
    assert fine_rows[0][0] == stage_episodes + 1 and state.env_steps > stage_steps
    assert fine_rows[0][6] <= curriculum.SEEDED["eps_start"] + 1e-9
    assert state.first_ratio_99_episode > stage_episodes


def test_a_stalled_coarse_stage_starts_again_and_its_best_attempt_seeds_the_next(
        monkeypatch):
    model = MissionModel(scenario_from_dict(dict(SMALL_FINE, grid={"size_m": 400,
                                                                   "cell_m": 10})))
    monkeypatch.setattr(curriculum, "ATTEMPT_EPISODES", 40)   # too few to reach 99%
    monkeypatch.setattr(curriculum, "SEEDED_ATTEMPT_EPISODES", 20)
    cfg = dataclasses.replace(dqn.FINE, num_envs=8, buffer_size=5_000, learning_starts=256,
                              batch_size=32, eval_every_episodes=20, coarse_shift=False,
                              coarse_plan_share=0.0)   # no help towards 99 %
    state = dqn.new_state(model, cfg, 0)
    made = []   # (grid, learning rate) of each attempt's fresh state
    new_state = dqn.new_state
    monkeypatch.setattr(dqn, "new_state", lambda m, c, seed: made.append(
        (m.n, c.learning_rate, c.exploring_starts)) or new_state(m, c, seed))
    seeded, _, stopped = curriculum.coarse_stages(model, cfg, state, episodes=10_000)
    # Fresh weights learn at the run's rate; every stage seeded by a coarser one fine-tunes.
    fine_tune = curriculum.SEEDED["learning_rate"]
    seeded_starts = curriculum.SEEDED["exploring_starts"]
    assert made == [(11, cfg.learning_rate, cfg.exploring_starts)] * curriculum.ATTEMPTS + \
        [(21, fine_tune, seeded_starts)] * curriculum.ATTEMPTS
    assert seeded.learning_rate == fine_tune < cfg.learning_rate   # the fine stage too
    # The asked grid starts more missions away from the start, many on a landing spot.
    assert (seeded.exploring_starts, seeded.spot_starts) == (
        curriculum.LAST_STAGE["exploring_starts"], curriculum.LAST_STAGE["spot_starts"])
    assert seeded.exploring_starts * seeded.spot_starts > seeded_starts * cfg.spot_starts
    assert seeded.gradient_steps == curriculum.LAST_STAGE["gradient_steps"] < cfg.gradient_steps
    # Its first update waits for a replay of whole missions, within what its buffer holds.
    assert seeded.learning_starts == cfg.buffer_size < curriculum.LAST_STAGE["learning_starts"]
    assert curriculum.last_stage_config(dqn.FINE, 41).learning_starts == \
        curriculum.LAST_STAGE["learning_starts"] > dqn.FINE.learning_starts
    later = dataclasses.replace(dqn.FINE, learning_starts=50_000)
    assert curriculum.last_stage_config(later, 41).learning_starts == 50_000
    # Beyond 41 x 41 the fine-tuning steps shrink with the cell.
    assert curriculum.seeded_config(cfg, 81).learning_rate == pytest.approx(fine_tune / 2)
    assert {group["lr"] for group in state.optimizer.param_groups} == {fine_tune}
    assert stopped is None and seeded.eps_start == curriculum.SEEDED["eps_start"]
    assert [row[0] for row in state.stages] == [11] * curriculum.ATTEMPTS + [21] * \
        curriculum.ATTEMPTS
    for row in state.stages:
        budget = 40 if row[0] == 11 else 20
        assert budget <= row[1] < budget + cfg.num_envs
    assert state.episodes == sum(row[1] for row in state.stages)
    ratios = [row[4] for row in state.stages if row[0] == 21]
    assert len(set(ratios)) > 1                                    # a new seed each time
    # The run now holds the best 21 x 21 attempt's weights: its greedy mission is the best.
    coarse = curriculum.coarse_model(model.scenario, 21)
    optimal, _ = optimal_mission(coarse)
    flown = dqn.greedy_mission(coarse, state.q_network, cfg.encoding, cfg.shield)
    assert flown.ratio_to(optimal.collected_data) == pytest.approx(max(ratios))


def test_train_command_picks_the_fine_preset_for_a_fine_grid(tmp_path):
    data = dict(SMALL_FINE, grid={"size_m": 220, "cell_m": 10}, users_m=[[220, 0], [150, 50]],
                landing_spots_m=[[50, 150]])
    data["uav"] = dict(SMALL_FINE["uav"], final_m=[220, 220], battery_wh=3)
    out = tmp_path / "out"
    meta = train_file(data, tmp_path, 300)
    assert (meta["preset"], meta["encoding"]) == ("fine", "fourier")
    assert meta["obs_size"] == features.SIZE and meta["config"]["curriculum"] is True
    assert meta["config"]["coarse_true_spots"] is False             # no stand-ins unless told
    assert meta["config"]["coarse_shift"] is True                   # the spots are points
    assert meta["config"]["coarse_plan_share"] == 0.25              # the coarse grids' optima
    assert meta["config"]["last_plan_share"] == 0.0                 # ... not the asked grid's
    scenario = scenario_from_dict(data)
    policy = QPolicy.load(out / "policy.pt", scenario)
    model = MissionModel(scenario)
    assert policy.act(model.start, 0) in range(9)
    saved = torch.load(out / "checkpoint.pt", weights_only=True)
    assert [row[0] for row in saved["state"]["stages"]] == [12]    # 23 x 23: one coarse stage


def test_one_grid_loop_refuses_a_curriculum_config(small_fine):
    model, _ = small_fine
    cfg = dqn.preset("fine")
    with pytest.raises(ValueError, match="curriculum.train"):
        dqn.train(model, cfg, dqn.new_state(model, cfg, 0), optimal_data=1.0, episodes=1)


def test_stall_watch_counts_missions_since_the_last_real_gain(small_fine):
    model, _ = small_fine
    state = dqn.new_state(model, dqn.FINE, 0)
    state.best_score, state.episodes = 0.9, 100
    watch = curriculum._stall_watch(state, 50, None)
    gain = curriculum.STALL_GAIN

    def check(episodes, ratio=None, returned=True):
        state.episodes = episodes
        if ratio is not None:
            state.greedy.append((episodes, 0, 0.0, 0.0, ratio, returned))
        return watch(state)

    assert check(125, 0.9 + gain / 2) is None       # too small a gain: still counting
    assert check(150) == "stalled"                  # 50 missions since the stage began
    assert check(150, 0.9 + 2 * gain) is None       # a real gain starts the count again
    assert check(175, 0.99, returned=False) is None   # a failed mission is no gain
    assert check(200) == "stalled"
    assert curriculum._stall_watch(state, 0, None)(state) is None    # 0: never
    stop = curriculum._stall_watch(state, 50, lambda st: "signal")
    assert stop(state) == "signal"                  # the run's own reasons come first


def test_a_stalled_last_stage_escapes_with_more_exploration_and_a_faster_rate(
        monkeypatch):
    data = dict(SMALL_FINE, grid={"size_m": 220, "cell_m": 10}, users_m=[[220, 0], [150, 50]],
                landing_spots_m=[[50, 150]])
    data["uav"] = dict(SMALL_FINE["uav"], final_m=[220, 220], battery_wh=2.5)
    model = MissionModel(scenario_from_dict(data))               # 23 x 23, one coarse stage
    optimal, _ = optimal_mission(model)
    monkeypatch.setattr(curriculum, "ATTEMPT_EPISODES", 60)
    monkeypatch.setattr(curriculum, "ATTEMPTS", 1)
    monkeypatch.setattr(curriculum, "STALL_GAIN", 2.0)       # no mission counts as a gain
    monkeypatch.setattr(curriculum, "ESCAPES", 2)
    cfg = dataclasses.replace(dqn.FINE, num_envs=8, buffer_size=5_000, learning_starts=256,
                              batch_size=32, gradient_steps=1, stall_episodes=30)
    state = dqn.new_state(model, cfg, 0)
    reason = curriculum.train(model, cfg, state, optimal_data=optimal.collected_data,
                              episodes=200, stop_ratio=1.5)
    assert reason == "episodes" and state.episodes >= 200
    coarse = [row for row in state.stages if row[0] == 12]
    escapes = [row for row in state.stages if row[0] == model.n]
    assert len(coarse) == 1 and len(escapes) == curriculum.ESCAPES   # then it trains on
    assert all(30 <= row[1] < 30 + cfg.num_envs for row in escapes)
    escaped = curriculum.escape_config(cfg, model.n)
    assert escaped.learning_rate == curriculum.ESCAPE["learning_rate"] \
        > curriculum.SEEDED["learning_rate"]
    assert curriculum.escape_config(cfg, 81).learning_rate == pytest.approx(
        curriculum.ESCAPE["learning_rate"] / 2)
    assert {group["lr"] for group in state.optimizer.param_groups} == {escaped.learning_rate}
    # The seeded part explores at the seeded epsilon; each escape starts again from ESCAPE's.
    seeded_end = coarse[0][1] + escapes[0][1]
    assert max(row[6] for row in state.metrics if row[0] <= seeded_end) \
        <= curriculum.SEEDED["eps_start"] + 1e-9
    first_after = next(row for row in state.metrics if row[0] > seeded_end)
    assert first_after[6] == pytest.approx(curriculum.ESCAPE["eps_start"], rel=0.05)
    assert state.best_state is not None
