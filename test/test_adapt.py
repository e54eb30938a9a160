# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Adapting a policy to a true world from measured sum rates: contract and learning."""

from __future__ import annotations

import copy
import gc
import inspect
import json

import numpy as np
import pytest
import torch
from conftest import TINY, write_scenario

from uav_ls_rl.adapt import AdaptConfig, Learner, RateBelief, check_compatible, make_learner
from uav_ls_rl.cli import main
from uav_ls_rl.env import observation_size
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import action_values, optimal_mission, solve
from uav_ls_rl.policy import QNetwork, QPolicy, save_policy
from uav_ls_rl.scenario import Scenario, scenario_from_dict
from uav_ls_rl.adapt.world import World, adapt_in_world, fly_mission

#: TINY with a second spot: its optimum rests on (300, 100).
NOMINAL = dict(copy.deepcopy(TINY), name="tiny_two_spots",
               landing_spots_m=[[100, 300], [300, 100]],
               users_m=[[400, 0], [300, 100], [0, 400], [100, 400]])
#: Two unmapped buildings shadow (300, 100): the truth rests on (100, 300) and the nominal
#: plan collects 85% of the true optimum.
TRUE = dict(copy.deepcopy(NOMINAL), name="tiny_two_spots_buildings",
            obstacles=[{"x_m": [200, 280], "y_m": [100, 200], "height_m": 100},
                       {"x_m": [310, 390], "y_m": [10, 90], "height_m": 100}])


def untrained_weights(path, scenario: Scenario, seed: int = 0):
    """A freshly initialized network saved as a weights file for ``scenario``."""
    torch.manual_seed(seed)
    model = MissionModel(scenario)
    network = QNetwork(observation_size(model, "onehot"))
    save_policy(path, network, {"scenario_hash": scenario.content_hash,
                                "scenario_name": scenario.name, "encoding": "onehot",
                                "shield": True})
    return path


@pytest.fixture
def pair(tmp_path):
    """Files of the nominal scenario, the true world and untrained weights for the nominal."""
    nominal = write_scenario(tmp_path, NOMINAL, "nominal.yaml")
    true = write_scenario(tmp_path, TRUE, "true.yaml")
    weights = untrained_weights(tmp_path / "w.pt", scenario_from_dict(NOMINAL))
    return nominal, true, weights


def nominal_plan_ratio() -> float:
    world = World(scenario_from_dict(TRUE))
    _, plan = optimal_mission(MissionModel(scenario_from_dict(NOMINAL)))
    return fly_mission(world, plan.best_action).ratio


def test_the_pair_needs_adapting():
    assert 0.8 < nominal_plan_ratio() < 0.9


def test_adapt_json_contract_and_learning(pair, tmp_path, capsys):
    nominal, true, weights = pair
    out = tmp_path / "out"
    code = main(["adapt", "--scenario", str(nominal), "--world", str(true), "--weights",
                 str(weights), "--missions", "3", "--seed", "1", "--out", str(out), "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert [m["mission"] for m in result["missions"]] == [1, 2, 3]
    for entry in result["missions"] + [result["final"]]:
        assert set(entry) >= {"collected_data", "ratio", "returned"}
        assert entry["returned"] is True        # the shield holds on every mission
        assert 0.0 < entry["ratio"] <= 1.0 + 1e-9
    assert result["final"]["ratio"] >= 0.95 > nominal_plan_ratio()
    # The adapted weights load where weights for the nominal scenario load, atomically written.
    policy = QPolicy.load(out / "policy.pt", scenario_from_dict(NOMINAL))
    assert policy.metadata["adapted"]["world_name"] == TRUE["name"]
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert (out / "adapt.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # ... and for the world they were adapted to, where they fly the final mission again.
    assert main(["evaluate", "--scenario", str(true), "--weights", str(out), "--json"]) == 0
    evaluated = json.loads(capsys.readouterr().out)
    assert evaluated["ratio"] == pytest.approx(result["final"]["ratio"], rel=1e-9)


@pytest.mark.parametrize("section, key, value", [
    ("grid", "size_m", 500), ("uav", "battery_wh", 9), ("uav", "final_m", [300, 400]),
    (None, "landing_spots_m", [[100, 300]]),
])
def test_incompatible_worlds_are_rejected(pair, tmp_path, capsys, section, key, value):
    nominal, _, weights = pair
    data = copy.deepcopy(TRUE)
    if section is None:
        data[key] = value
    else:
        data[section][key] = value
    world = write_scenario(tmp_path, data, "bad.yaml")
    code = main(["adapt", "--scenario", str(nominal), "--world", str(world), "--weights",
                 str(weights), "--missions", "2"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and key in err and "Traceback" not in err
    with pytest.raises(UserError):
        check_compatible(scenario_from_dict(NOMINAL), scenario_from_dict(data))


def test_channel_users_and_obstacles_may_differ():
    data = copy.deepcopy(TRUE)
    data["channel"] = {"cell_edge_snr_db": -5, "fading": "rayleigh", "nlos_factor": 0.1}
    data["users_m"] = [[0, 0]]
    check_compatible(scenario_from_dict(NOMINAL), scenario_from_dict(data))


def _reachable(root, depth: int = 6):
    """Every object reachable from ``root`` through references (breadth first)."""
    seen, frontier, found = {id(root)}, [root], [root]
    for _ in range(depth):
        nxt = []
        for obj in frontier:
            for ref in gc.get_referents(obj):
                if id(ref) not in seen and not isinstance(ref, type):
                    seen.add(id(ref))
                    nxt.append(ref)
        found += nxt
        frontier = nxt
    return found


def test_learner_sees_only_its_measurements():
    nominal, true = scenario_from_dict(NOMINAL), scenario_from_dict(TRUE)
    # Its interface: built from the nominal scenario, fed plain numbers.
    params = list(inspect.signature(Learner.observe).parameters)
    assert params == ["self", "point", "spent", "action", "next_point", "next_spent",
                      "measured_sum_rate"]
    network = QNetwork(observation_size(MissionModel(nominal), "onehot"))
    meta = {"encoding": "onehot"}
    learner = make_learner(nominal, network, meta, AdaptConfig(seed=3))
    world = World(true, seed=4)
    seen_steps = []

    def observe(*step):
        seen_steps.append(step)
        learner.observe(*step)

    bounds = [0]
    for _ in range(2):
        fly_mission(world, learner.policy(), observe)
        learner.end_mission()
        bounds.append(len(seen_steps))
    # Nothing reachable from the learner is the true world or its users and obstacles.
    hidden = [np.array([[o.x_m[0], o.y_m[0], o.x_m[1], o.y_m[1]] for o in true.obstacles])]
    if true.users_m != nominal.users_m:
        hidden.append(np.asarray(true.users_m, dtype=float))
    for obj in _reachable(learner):
        assert obj is not world and obj is not true and obj is not world.model
        if isinstance(obj, Scenario):
            assert obj.content_hash == nominal.content_hash
        for truth in hidden:
            if isinstance(obj, np.ndarray) and obj.shape == truth.shape:
                assert not np.array_equal(obj, truth)
    # What it learns is a function of the measured tuples alone: replaying them reproduces it.
    replay = make_learner(nominal, network, meta, AdaptConfig(seed=3))
    for k in range(2):
        for step in seen_steps[bounds[k]:bounds[k + 1]]:
            replay.observe(*step)
        replay.end_mission()
    assert replay.log == learner.log
    weights = replay.weights()
    for name, value in learner.weights().items():
        assert torch.equal(value, weights[name])


@pytest.mark.parametrize("method", ["model", "live"])
def test_every_mission_returns(method):
    nominal, true = scenario_from_dict(NOMINAL), scenario_from_dict(TRUE)
    network = QNetwork(observation_size(MissionModel(nominal), "onehot"))
    learner = make_learner(nominal, network, {"encoding": "onehot"},
                           AdaptConfig(method=method, seed=0, live_updates=50))
    flown, final = adapt_in_world(learner, World(true, seed=0), 3)
    assert all(f.result.returned for f in flown) and final.result.returned
    assert all(f.ratio > 0 for f in flown)


def test_belief_follows_measurements_and_keeps_the_prior_elsewhere():
    model = MissionModel(scenario_from_dict(NOMINAL))
    belief = RateBelief(model, AdaptConfig())
    mean0, sd0 = belief.log_posterior()
    np.testing.assert_allclose(belief.rate_map(), model.rates.expected_sum_rate)
    # A path along the south edge measures the nominal rates, except at one shadowed point.
    path = [model.index_of([x, 0]) for x in range(0, 500, 100)]
    here, far = model.index_of([300, 0]), model.index_of([0, 400])
    nominal = model.rates.expected_sum_rate
    for point in path:
        value = 0.3 * nominal[point] if point == here else nominal[point]
        belief.add(np.full(50, point), np.full(50, value))
    assert belief.fit_offset() == 0.0
    rate = belief.rate_map()
    assert rate[here] == pytest.approx(0.3 * nominal[here], rel=0.1)
    assert rate[far] == pytest.approx(nominal[far], rel=0.05)
    _, sd = belief.log_posterior()
    assert sd[here] < 0.2 * sd0[here]
    assert sd[far] > 0.5 * sd0[far]


def test_users_layer_removes_users_gone_from_the_whole_map():
    model = MissionModel(scenario_from_dict(NOMINAL))
    gone = copy.deepcopy(NOMINAL)
    gone["users_m"] = [[0, 400], [100, 400]]          # the two users by (300, 100) left
    truth = MissionModel(scenario_from_dict(gone)).rates.expected_sum_rate
    unseen = model.index_of([400, 100])               # never measured, by the users gone
    beliefs = {sd: RateBelief(model, AdaptConfig(user_weight_sd=sd, unmapped_buildings=0,
                                                 user_min_points=1))
               for sd in (0.0, 0.5)}   # the shares alone: a tall box on users is users gone
    path = [model.index_of([x, 0]) for x in range(0, 400, 100)]
    for belief in beliefs.values():
        belief.add(np.repeat(path, 20), np.repeat(truth[path], 20))
    with_users, without = beliefs[0.5].rate_map(), beliefs[0.0].rate_map()
    assert beliefs[0.5].user_weights[:2].max() < 0.3 < 0.5 < beliefs[0.5].user_weights[2:].min()
    assert abs(with_users[unseen] / truth[unseen] - 1) < 0.5 * abs(without[unseen] /
                                                                   truth[unseen] - 1)


def test_belief_finds_another_cell_edge_snr():
    model = MissionModel(scenario_from_dict(NOMINAL))
    lower = copy.deepcopy(NOMINAL)
    lower["channel"]["cell_edge_snr_db"] -= 12
    truth = MissionModel(scenario_from_dict(lower)).rates.expected_sum_rate
    belief = RateBelief(model, AdaptConfig())
    path = [model.index_of([x, x]) for x in range(0, 500, 100)]
    belief.add(np.repeat(path, 20), np.repeat(truth[path], 20))
    assert belief.fit_offset() == -12.0
    np.testing.assert_allclose(belief.rate_map(), truth, rtol=1e-6)


def test_action_values_agree_with_the_plan():
    model = MissionModel(scenario_from_dict(TRUE))
    plan = solve(model)
    q = action_values(plan)
    live = ~model.energy.exhausted(plan.levels)
    best = q[live].max(axis=2)
    finite = np.isfinite(plan.value[live])
    np.testing.assert_allclose(best[finite], plan.value[live][finite], rtol=1e-12)
    assert (q[live].argmax(axis=2)[finite] == plan.action[live][finite]).all()
