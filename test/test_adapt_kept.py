# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What adaptation keeps: a network that flies what was learned, or a line saying it does not.

The world of the case that once fell back silently: two user clusters and two landing
spots, 15 users at -10 dB, weights trained on it with the project's trainer; in the true
world one cluster has moved 450 m. The missions learn it at once, but a fit warm-started
from those weights does not fly the new plan.
"""

from __future__ import annotations

import copy
import dataclasses
import json

import pytest
from conftest import write_scenario
from test_adapt import NOMINAL, TRUE, untrained_weights

from uav_ls_rl.adapt import AdaptConfig, Learner, make_learner
from uav_ls_rl.cli import main
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.online import OnlineLearner
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.policy import QPolicy
from uav_ls_rl.scenario import scenario_from_dict
from uav_ls_rl.adapt.world import World, adapt_in_world, fly_expected, fly_mission

_UAV = {"start_m": [0, 0], "final_m": [1000, 1000], "altitude_m": 40, "speed_mps": 12.5,
        "battery_wh": 31, "flight_power_w": 400, "comm_power_w": 40}
_A = [[800, 100], [900, 200], [700, 100], [1000, 100], [900, 0], [800, 300], [1000, 300],
      [700, 200]]
_B = [[200, 800], [100, 1000], [300, 900], [200, 600], [0, 700], [100, 800], [300, 700]]
TWO_SPOTS = {"name": "clusters2_spots2_m10db", "grid": {"size_m": 1000, "cell_m": 100},
             "uav": _UAV, "channel": {"cell_edge_snr_db": -10}, "users_m": _A + _B,
             "landing_spots_m": [[700, 300], [300, 700]], "obstacles": []}
MOVED = dict(copy.deepcopy(TWO_SPOTS), name="clusters2_spots2_m10db_moved",
             users_m=_A + [[x, y - 450] for x, y in _B])


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Weights for the two-cluster scenario from the project's trainer (to 99%)."""
    folder = tmp_path_factory.mktemp("two_spots")
    scenario = write_scenario(folder, TWO_SPOTS, "nominal.yaml")
    assert main(["train", "--scenario", str(scenario), "--out", str(folder / "w"),
                 "--episodes", "3000", "--stop-ratio", "0.99", "--seed", "0",
                 "--no-progress"]) == 0
    return QPolicy.load(folder / "w" / "policy.pt", scenario_from_dict(TWO_SPOTS))


def _adapted(policy: QPolicy, missions: int = 2, **cfg) -> tuple[Learner, World, list]:
    learner = make_learner(scenario_from_dict(TWO_SPOTS), policy.network, policy.metadata,
                           AdaptConfig(seed=1, **cfg))
    world = World(scenario_from_dict(MOVED), seed=0)
    flown, _ = adapt_in_world(learner, world, missions)
    return learner, world, flown


def test_the_warm_fit_with_its_hinge_flies_the_moved_plan(trained):
    learner, world, flown = _adapted(trained)
    check = learner.kept_check
    assert check.stages[0]["share"] < 0.9      # the trained weights fly the old plan
    assert check.within_tolerance and check.stages[-1]["stage"] == "warm"
    assert fly_expected(world, learner.final_policy()).ratio >= 0.95


def test_a_fit_that_does_not_converge_at_first_goes_on_until_it_flies_the_plan(trained):
    # Without the hinge on the plan's action, the warm start does not get there.
    learner, world, flown = _adapted(trained, fit_steps=1000, keep_tolerance=0.005,
                                     margin_weight=0.0)
    assert flown[-1].ratio >= 0.95            # the missions have learned the moved cluster
    check = learner.kept_check
    start, warm = check.stages[0], check.stages[1]
    assert start["stage"] == "start" and warm["stage"] == "warm"
    assert start["share"] < 0.9 and warm["share"] < 0.995   # the warm start does not get there
    assert check.within_tolerance and check.problem() is None
    assert len(check.stages) > 2               # ... so a later stage did
    final = fly_expected(world, learner.final_policy())
    assert final.ratio >= 0.95
    assert final.ratio >= flown[-1].ratio - 0.02
    assert learner.log[-1]["fit_within_tolerance"] is True


def test_a_fit_that_never_converges_is_reported_not_passed_off(trained):
    learner, world, _ = _adapted(trained, fit_steps=250, fit_stages=("warm",))
    network = learner.fit_network()
    check = learner.kept_check
    assert not check.within_tolerance
    line = check.problem()
    assert line is not None and "\n" not in line
    assert f"{100 * check.share:.1f}%" in line and "warm 250" in line
    # The network returned is the one the check flew, not a silently restored other one.
    final = fly_expected(world, learner.final_policy())
    assert learner.fit_network() is network
    assert final.ratio < 0.95
    assert learner.log[-1]["fit_within_tolerance"] is False


def test_in_mission_replanning_recovers_much_of_the_first_mission(trained):
    nominal = scenario_from_dict(TWO_SPOTS)
    world = World(scenario_from_dict(MOVED), seed=0)
    without = fly_mission(world, trained.act).ratio      # mission 1 without re-planning
    learner = make_learner(nominal, trained.network, trained.metadata, AdaptConfig(seed=1))
    with_replan = fly_mission(World(scenario_from_dict(MOVED), seed=0), learner.policy(),
                              learner.observe)
    entry = learner.end_mission()
    assert entry["replans"] >= 1
    assert with_replan.result.returned
    assert with_replan.ratio > without + 0.2


@pytest.fixture
def tiny_pair(tmp_path):
    nominal = write_scenario(tmp_path, NOMINAL, "nominal.yaml")
    true = write_scenario(tmp_path, TRUE, "true.yaml")
    return nominal, true, untrained_weights(tmp_path / "w.pt", scenario_from_dict(NOMINAL))


def test_adapt_says_so_when_the_kept_network_does_not_fly_the_plan(tiny_pair, tmp_path,
                                                                   capsys):
    nominal, true, weights = tiny_pair
    out = tmp_path / "out"
    # Model-free learning from one mission cannot fit the believed map's plan.
    code = main(["adapt", "--scenario", str(nominal), "--world", str(true), "--weights",
                 str(weights), "--missions", "1", "--method", "live", "--out", str(out),
                 "--json"])
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert code == 1
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "not adapted" in err[0] and "policy.pt not written" in err[0]
    assert result["final"]["adapted"] is False
    assert result["final"]["kept"]["within_tolerance"] is False
    assert f"{100 * result['final']['kept']['share_of_plan']:.1f}%" in err[0]
    assert not (out / "policy.pt").exists()
    assert (out / "adapt_checkpoint.pt").is_file() and (out / "adapt.png").is_file()


def node_act(online: OnlineLearner):
    """``act`` as policy_node flies it: record the state, send the action, record it."""
    def act(point, spent):
        index = online.record_state(point, spent)
        action = int(online.act(point, spent))
        online.record_action(index, action)
        return action
    return act


def test_policy_node_learner_does_not_save_a_network_that_does_not_fly_the_plan(tmp_path):
    nominal = scenario_from_dict(NOMINAL)
    policy = QPolicy.load(untrained_weights(tmp_path / "w.pt", nominal), nominal)
    save = tmp_path / "adapted.pt"
    lines = []
    online = OnlineLearner(nominal, policy, seed=0, save_weights=str(save),
                           report=lines.append)
    # No gradient step may be taken: the untrained network cannot fly the plan.
    online.learner.cfg = dataclasses.replace(online.learner.cfg, fit_steps=0)
    rates = {}

    act = node_act(online)

    def measured(point, spent, action, next_point, next_spent, rate):
        rates[len(online.states)] = rate    # the sum_rate answering the next state

    online.new_mission()
    fly_mission(World(scenario_from_dict(TRUE), seed=0), act, measured)
    online.end_mission(rates)
    online.thread.join()
    assert online.missions == 1
    assert not online.learner.kept_check.within_tolerance
    assert not save.exists()
    assert len(lines) == 1 and "NOT ADAPTED" in lines[0] and "weights not saved" in lines[0]
    # What the node flies next is the plan, which returns and beats the unsaved network.
    plan = fly_mission(World(scenario_from_dict(TRUE), seed=1), online.act)
    kept = fly_mission(World(scenario_from_dict(TRUE), seed=1), online.learner.final_policy())
    assert plan.result.returned and plan.ratio > kept.ratio


def test_plan_first_mission_flies_the_nominal_plan_from_the_start(tmp_path):
    nominal = scenario_from_dict(NOMINAL)
    policy = QPolicy.load(untrained_weights(tmp_path / "w.pt", nominal), nominal)
    flights = {}
    for plan_first in (False, True):
        learner = make_learner(nominal, policy.network, policy.metadata,
                               AdaptConfig(seed=0, plan_first_mission=plan_first,
                                           replan_in_mission=False))
        flights[plan_first] = fly_mission(World(nominal, seed=0), learner.policy(),
                                          learner.observe).ratio
    assert flights[True] == pytest.approx(1.0)       # the nominal world: its plan is optimal
    assert flights[False] < 0.9                      # the untrained weights are not


#: The two users by (300, 100), where the nominal plan rests, left.
GONE = dict(copy.deepcopy(NOMINAL), name="tiny_two_spots_gone", users_m=[[0, 400], [100, 400]])


def test_policy_node_learner_replans_within_the_mission_from_rates_as_they_arrive(tmp_path):
    nominal = scenario_from_dict(NOMINAL)
    policy = QPolicy.load(untrained_weights(tmp_path / "w.pt", nominal), nominal)
    online = OnlineLearner(nominal, policy, seed=0, report=lambda line: None)
    rates = {}

    act = node_act(online)

    def measured(point, spent, action, next_point, next_spent, rate):
        index = len(online.states)          # the state this rate answers, not yet received
        rates[index] = rate
        if index > 1:
            online.measured(index - 1, rates[index - 1])   # answers trail their states

    online.new_mission()
    flown = fly_mission(World(scenario_from_dict(GONE), seed=0), act, measured)
    fed_during = len(online.fed)
    online.end_mission(rates)
    online.thread.join()
    entry = online.learner.log[0]
    assert fed_during >= flown.result.steps - 2 and entry["replans"] >= 1
    # Every step whose end state was received is learned from, once.
    assert len(online.learner.measured[0]) == len(online.states) - 1
    # The re-plans were flown: the mission left the nominal plan's route.
    _, plan = optimal_mission(MissionModel(nominal))
    nominal_route = fly_mission(World(scenario_from_dict(GONE), seed=0), plan.best_action)
    assert flown.result.returned and flown.result.actions != nominal_route.result.actions
