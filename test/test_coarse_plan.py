# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Plan missions: a share of a coarse stage's missions flown by that grid's optimal plan.

With ``plan`` and ``plan_share`` the training loop flies that share of its missions by the
dynamic-programming optimum (from the start or from an exploring start), so the optimal
route's and rest's n-step returns are in the replay whatever the network's greedy plan is.
The curriculum's coarse stages use it with ``coarse_plan_share`` (on in ``fine``); the last
stage only with ``last_plan_share`` (off unless asked).
"""

import dataclasses

import numpy as np
import pytest
from test_fine_grids import SMALL_FINE

from uav_ls_rl import curriculum, dqn
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import load_scenario, scenario_from_dict
from uav_ls_rl.train_config import build_config

#: A loop that only flies (no update before its budget ends): the missions are the test.
FLY_ONLY = dataclasses.replace(dqn.DEFAULT, num_envs=4, learning_starts=1_000_000,
                               buffer_size=1_000_000, eval_every_episodes=1_000)


@pytest.fixture(scope="module")
def paper():
    model = MissionModel(load_scenario("paper_fig3_snr10"))
    return model, *optimal_mission(model)


def _starts(state):
    return [row[3] for row in state.metrics]


def test_plan_missions_fly_the_optimal_plan_from_the_start(paper):
    model, optimal, plan = paper
    cfg = dataclasses.replace(FLY_ONLY, exploring_starts=0.0)
    state = dqn.new_state(model, cfg, 0)
    dqn.train(model, cfg, state, optimal_data=optimal.collected_data, episodes=8,
              plan=plan, plan_share=1.0)
    assert _starts(state) == ["plan"] * len(state.metrics) and len(state.metrics) >= 8
    # The optimum's steps (rates are sampled, so the data differs, not the route).
    assert {row[5] for row in state.metrics} == {optimal.steps}
    # Without a plan the same loop flies epsilon-greedy missions, which are not the optimum.
    other = dqn.new_state(model, cfg, 0)
    dqn.train(model, cfg, other, optimal_data=optimal.collected_data, episodes=8)
    assert set(_starts(other)) == {"start"} and {row[5] for row in other.metrics} != {
        optimal.steps}


def test_plan_missions_are_the_share_asked_and_follow_the_plan_from_exploring_starts(paper):
    model, optimal, plan = paper
    state = dqn.new_state(model, FLY_ONLY, 0)
    dqn.train(model, FLY_ONLY, state, optimal_data=optimal.collected_data, episodes=200,
              plan=plan, plan_share=0.25)
    starts = _starts(state)
    assert 0.15 < starts.count("plan") / len(starts) < 0.35
    assert "explore" in starts and "start" in starts
    # A plan mission from the start flies the optimum's steps; unplanned ones do not all.
    start_steps = {row[5] for row in state.metrics if row[3] == "start"}
    assert start_steps != {optimal.steps}


def test_the_plan_gives_the_optimal_action_at_any_battery_level(paper):
    model, optimal, plan = paper
    points = np.array([model.start] * 3)
    spent = plan.levels[[0, 5, 9]]
    expected = [plan.best_action(p, s) for p, s in zip(points, spent)]
    assert plan.actions(points, spent).tolist() == expected
    # A count between two levels takes the next one's; beyond the last, the last one's.
    between = plan.levels[5] + 1 if plan.levels[6] > plan.levels[5] + 1 else plan.levels[6]
    assert plan.actions(points[:1], np.array([between])).tolist() == [
        plan.best_action(model.start, int(plan.levels[6]))]
    assert plan.actions(points[:1], np.array([10 ** 9])).tolist() == [
        int(plan.action[-1, model.start])]


def test_a_share_outside_zero_to_one_is_refused_by_name():
    with pytest.raises(UserError, match=r"coarse_plan_share.*must be in \[0, 1\]"):
        build_config("fine", [("--set", {"coarse_plan_share": 1.5})])
    cfg = build_config("fine", [("--set", {"coarse_plan_share": 0.25})])
    assert cfg.coarse_plan_share == 0.25 and dqn.DEFAULT.coarse_plan_share == 0.0
    assert dqn.PAPER.last_plan_share == 0.0


def test_a_coarse_stage_with_plan_missions_reaches_its_optimum_sooner():
    # SMALL_FINE (21 x 21) has one coarse stage, 11 x 11 shifted onto its spot; from the
    # same seed, a quarter of plan missions gets that stage to its optimum in fewer missions.
    fine = MissionModel(scenario_from_dict(SMALL_FINE))
    missions = {}
    for share in (0.0, 0.25):
        cfg = dataclasses.replace(dqn.FINE, num_envs=8, buffer_size=20_000,
                                  learning_starts=256, batch_size=64, coarse_shift=True,
                                  coarse_plan_share=share)
        state = dqn.new_state(fine, cfg, 0)
        _, _, stopped = curriculum.coarse_stages(fine, cfg, state, episodes=3_000)
        assert stopped is None and state.stages[-1][4] >= curriculum.STAGE_RATIO
        missions[share] = state.episodes
    assert missions[0.25] < missions[0.0], missions


def test_the_last_stage_flies_its_share_by_the_asked_grids_optimum():
    fine = MissionModel(scenario_from_dict(SMALL_FINE))
    optimal, _ = optimal_mission(fine)
    base = dataclasses.replace(dqn.FINE, num_envs=4, learning_starts=1_000_000,
                               buffer_size=1_000_000, exploring_starts=0.0)
    for share, planned in ((0.0, 0), (1.0, 1)):
        cfg = curriculum.seeded_config(dataclasses.replace(base, last_plan_share=share),
                                       fine.n)
        cfg = dataclasses.replace(cfg, exploring_starts=0.0)
        state = dqn.new_state(fine, cfg, 0)
        curriculum.last_stage(fine, cfg, state, optimal_data=optimal.collected_data,
                              episodes=12)
        starts = _starts(state)
        assert starts.count("plan") == planned * len(starts) and len(starts) >= 12
        if planned:   # each flies the fine grid's optimal route and rest
            assert {row[5] for row in state.metrics} == {optimal.steps}
