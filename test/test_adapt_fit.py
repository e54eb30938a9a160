# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The fit of the kept network to a plan: the states it trains on, and what the hinge does."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from test_adapt import NOMINAL

from uav_ls_rl.adapt.fit import (FitSettings, PlanTargets, fit_to_plan, greedy_share,
                                 regress)
from uav_ls_rl.env import observation_size
from uav_ls_rl.mission import MissionModel, fly
from uav_ls_rl.planner import solve
from uav_ls_rl.adapt import AdaptConfig, make_learner
from uav_ls_rl.adapt.world import World, fly_mission
from uav_ls_rl.policy import QNetwork, QPolicy, save_policy
from uav_ls_rl.scenario import load_scenario, scenario_from_dict
from uav_ls_rl.torch_encoding import torch_observation

METADATA = {"encoding": "onehot", "shield": True}
#: Rests at its spot, then leaves with the battery used to the last unit.
REST_THEN_HOVER = Path(__file__).with_name("rest_then_hover.yaml")


@pytest.fixture(scope="module")
def tiny():
    model = MissionModel(scenario_from_dict(NOMINAL))
    return model, solve(model), torch_observation(model, "onehot")


def fresh_network(model: MissionModel, seed: int = 0) -> QNetwork:
    torch.manual_seed(seed)
    return QNetwork(observation_size(model, "onehot"))


def test_the_states_of_a_flown_mission_are_the_plans_states(tiny):
    model, plan, _ = tiny
    targets = PlanTargets(model, plan)
    visited: list[tuple[int, int]] = []
    fly(model, plan.best_action, observe=lambda p, s, a, n, ns: visited.append((p, s)))
    targets.add_visited(visited)
    flown = {(int(f // model.num_points), int(f % model.num_points))
             for f in targets.flown_level}
    on_path = set(zip(targets.path_level.tolist(), targets.path_points.tolist()))
    assert flown == on_path and len(flown) == len(set(visited))
    for (point, spent) in visited:
        level = int(np.searchsorted(plan.levels, spent))
        assert plan.levels[level] == spent
        assert (level, point) in flown


def test_a_flight_off_the_plan_adds_states_the_plan_never_flies(tiny):
    model, plan, _ = tiny
    targets = PlanTargets(model, plan)
    visited: list[tuple[int, int]] = []
    share, _, returned = greedy_share(model, fresh_network(model), METADATA,
                                      plan.optimal_data, visited)
    assert returned and share < 0.99           # an untrained network does not fly the plan
    targets.add_visited(visited)
    on_path = set(zip(targets.path_level.tolist(), targets.path_points.tolist()))
    flown = {(int(f // model.num_points), int(f % model.num_points))
             for f in targets.flown_level}
    assert flown - on_path
    levels, points, uniform = targets.batch(np.random.default_rng(0), 300)
    drawn = set(zip(levels[2 * 100:].tolist(), points[2 * 100:].tolist()))
    assert uniform == 100 and drawn <= flown   # the last third is drawn from the flights


def test_the_hinge_makes_a_fresh_network_fly_the_plan_within_the_tolerance(tiny):
    model, plan, encode = tiny
    settings = FitSettings(steps=1500, stages=("fresh",))
    network, check = fit_to_plan(model, fresh_network(model, seed=3), plan, METADATA,
                                 encode, np.random.default_rng(0), settings)
    assert check.within_tolerance and check.problem() is None
    assert check.stages[-1]["stage"] == "fresh"
    share, _, returned = greedy_share(model, network, METADATA, plan.optimal_data)
    assert returned and share == pytest.approx(check.share)


def test_the_hinge_orders_the_actions_on_the_states_it_was_shown(tiny):
    model, plan, encode = tiny
    targets = PlanTargets(model, plan)
    network = fresh_network(model, seed=5)

    def never_stop(net, visited):
        return 0.0
    regress(network, targets, encode, np.random.default_rng(1), steps=1500, lr=1e-3,
            batch=512, advantage_weight=0.0, margin_weight=10.0, stop=never_stop,
            stop_share=1.0)
    with torch.no_grad():
        q = network(encode(targets.path_points, plan.levels[targets.path_level])).numpy()
    goal = targets.target.numpy()[targets.path_level, targets.path_points]
    valid = targets.valid.numpy()[targets.path_level, targets.path_points]
    chosen = np.where(valid, q, -np.inf).argmax(axis=1)
    # On the plan's path the network's greedy action is one the plan rates best.
    best = np.where(valid, goal, -np.inf).max(axis=1)
    lost = best - goal[np.arange(len(chosen)), chosen]
    assert np.all(lost <= 1e-6 * np.abs(best).max())


def test_a_plan_that_leaves_at_one_battery_level_in_eleven_is_kept_with_the_phase(tmp_path):
    scenario = load_scenario(REST_THEN_HOVER)
    model = MissionModel(scenario)
    plan = solve(model)
    settings = FitSettings(steps=1000, stages=("fresh", "phase"))
    network, check = fit_to_plan(model, fresh_network(model), plan, METADATA,
                                 torch_observation(model, "onehot"), np.random.default_rng(0),
                                 settings)
    fresh = next(s for s in check.stages if s["stage"] == "fresh")
    assert fresh["steps"] == 2000 and fresh["share"] < 0.99   # the battery fraction alone
    assert check.within_tolerance and check.encoding == "onehot_phase"
    assert network.obs_size == observation_size(model, "onehot_phase")
    save_policy(tmp_path / "policy.pt", network,
                {**METADATA, "encoding": check.encoding, "scenario_hash": scenario.content_hash})
    loaded = QPolicy.load(tmp_path / "policy.pt", scenario)
    assert fly(model, loaded.act).collected_data == pytest.approx(check.kept_data, rel=1e-12)


def test_a_learner_whose_kept_network_needs_the_phase_keeps_it_and_its_encoding():
    true = load_scenario(REST_THEN_HOVER)
    nominal = scenario_from_dict({**true.to_dict(), "channel": {"cell_edge_snr_db": -10}})
    model = MissionModel(nominal)
    learner = make_learner(nominal, fresh_network(model), METADATA,
                           AdaptConfig(fit_steps=1000, fit_stages=("fresh", "phase"), seed=1))
    world = World(true, seed=0)
    fly_mission(world, learner.policy(), learner.observe)
    learner.end_mission()
    network = learner.fit_network()
    check = learner.kept_check
    assert check.within_tolerance and check.encoding == "onehot_phase", check.stages
    assert learner.metadata["encoding"] == "onehot_phase"
    assert network.obs_size == observation_size(model, "onehot_phase")
    final = fly_mission(world, learner.final_policy())
    assert final.result.returned and final.ratio > 0.95
