# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A detour within a mission to measure a place: worth it, bounded, inside the shield."""

from __future__ import annotations

import numpy as np
import pytest
from test_adapt import NOMINAL

from uav_ls_rl.adapt.belief import model_with_rates
from uav_ls_rl.adapt.probe import ProbePlan, best_probe, path_to
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import solve
from uav_ls_rl.scenario import scenario_from_dict

MODEL = MissionModel(scenario_from_dict(NOMINAL))   # 5 x 5, spots (100, 300) and (300, 100)
KNOWN, DOUBTED = MODEL.index_of((300, 100)), MODEL.index_of((100, 300))


def test_path_flies_the_fewest_steps_and_stops_where_the_shield_does():
    rates = np.ones(MODEL.num_points)
    path = path_to(MODEL, MODEL.start, 0, MODEL.index_of((300, 300)), rates)
    assert [MODEL.points_m[p].tolist() for p in path] == [[100, 100], [200, 200], [300, 300]]
    # With the battery for three more flying steps, the final point (400, 400) is just
    # reachable from (0, 400)... but not after flying to (0, 0) first.
    last = MODEL.energy.last_spent
    assert path_to(MODEL, MODEL.index_of((0, 400)), last - 3 * MODEL.energy.flight_units,
                   MODEL.start, rates) is None


def _belief_map(doubted_rate: float) -> np.ndarray:
    rates = np.full(MODEL.num_points, 1.0)
    rates[KNOWN], rates[DOUBTED] = 10.0, doubted_rate
    return rates


def test_a_detour_is_worth_it_only_for_what_is_not_known():
    rates = _belief_map(10.0)
    plan = solve(model_with_rates(MODEL, rates))
    spent = 2 * MODEL.energy.flight_units     # landed on the known spot after two steps
    log_sd = np.zeros(MODEL.num_points)
    # Nothing unknown: the plan is the optimum, no detour can add anything.
    assert best_probe(MODEL, rates, log_sd, plan, KNOWN, spent, np.arange(MODEL.num_points),
                      margin=0.0, risk=1e9) is None
    # Hardly unknown: a detour adds nothing (the plan is the optimum of the map).
    log_sd[DOUBTED] = 1e-6
    assert best_probe(MODEL, rates, log_sd, plan, KNOWN, spent, np.array([DOUBTED]),
                      margin=-1e9, risk=1e9).gain <= 1e-6
    # The other spot is believed as good, but it may be much better: go and see.
    log_sd[DOUBTED] = 1.5
    probe = best_probe(MODEL, rates, log_sd, plan, KNOWN, spent, np.array([DOUBTED]),
                       margin=0.01, risk=1.0)
    without = plan.value[np.searchsorted(plan.levels, spent), KNOWN]
    assert probe is not None and probe.target == DOUBTED and probe.gain > 0.01 * without
    assert MODEL.points_m[probe.path[-1]].tolist() == [100, 300]
    # ... unless what it would cost if the place disappoints is more than the risk allowed.
    assert -probe.worst > 0
    assert best_probe(MODEL, rates, log_sd, plan, KNOWN, spent, np.array([DOUBTED]),
                      margin=0.01, risk=0.5 * -probe.worst / without) is None


def test_the_probe_plan_flies_its_path_then_the_plan():
    rates = _belief_map(10.0)
    plan = solve(model_with_rates(MODEL, rates))
    log_sd = np.zeros(MODEL.num_points)
    log_sd[DOUBTED] = 1.5
    spent = 2 * MODEL.energy.flight_units
    probe = best_probe(MODEL, rates, log_sd, plan, KNOWN, spent, np.array([DOUBTED]),
                       margin=0.0, risk=1.0)
    flying = ProbePlan(MODEL, KNOWN, probe, plan)
    point, seen = KNOWN, []
    while point != DOUBTED:
        point, spent, _, _ = MODEL.step(point, spent, flying.best_action(point, spent))
        seen.append(int(point))
    assert seen == probe.path
    assert flying.best_action(DOUBTED, spent) == plan.best_action(DOUBTED, spent)


def test_the_cautious_map_discounts_only_what_is_believed_better_than_nominal():
    from uav_ls_rl.adapt import AdaptConfig, RateBelief

    belief = RateBelief(MODEL, AdaptConfig())
    nominal = MODEL.rates.expected_sum_rate
    high, low = MODEL.index_of((200, 200)), MODEL.index_of((300, 100))
    belief.add(np.array([high] * 3 + [low] * 3),
               np.array([2.0 * nominal[high]] * 3 + [0.3 * nominal[low]] * 3))
    mean, log_sd = belief.map_and_deviation()
    cautious, sd = belief.cautious_map(0.5)
    assert np.array_equal(sd, log_sd)
    better = mean > nominal
    assert better[high] and not better[low]
    # Believed worse: as believed. Believed better: lower, but never below the nominal map.
    assert np.array_equal(cautious[~better], mean[~better])
    assert np.all(cautious[better] < mean[better]) and np.all(cautious[better] >= nominal[better])
    assert cautious[high] == max(mean[high] * np.exp(-0.5 * log_sd[high]), nominal[high])


def test_the_cautious_map_may_trust_a_fitted_snr_offset_where_nothing_was_measured():
    import copy

    from test_adapt import NOMINAL as nominal_dict

    from uav_ls_rl.adapt import AdaptConfig, RateBelief

    higher = copy.deepcopy(nominal_dict)
    higher["channel"]["cell_edge_snr_db"] += 12
    truth = MissionModel(scenario_from_dict(higher)).rates.expected_sum_rate
    nominal = MODEL.rates.expected_sum_rate
    path = [MODEL.index_of([x, x]) for x in range(0, 300, 100)]
    far = MODEL.index_of([400, 0])                       # never measured
    cautious = {}
    for floor in (False, True):
        belief = RateBelief(MODEL, AdaptConfig(cautious_floor_prior=floor))
        belief.add(np.repeat(path, 3), np.repeat(truth[path], 3))
        cautious[floor], _ = belief.cautious_map(0.5)
        assert belief.fit_offset() == 12.0
    # By default a place not measured is discounted back to about the nominal map; with the
    # floor it keeps what the map-wide offset, fitted on every measured point, predicts.
    assert cautious[False][far] < 1.1 * nominal[far] < 0.7 * truth[far]
    assert cautious[True][far] == pytest.approx(truth[far], rel=1e-6)
    assert np.all(cautious[True] >= np.maximum(nominal, belief.prior) * (1 - 1e-9))
    assert np.all(cautious[True] <= belief.rate_map() * (1 + 1e-9))


def test_a_replan_that_kept_the_route_does_not_make_the_next_contradiction_wait():
    from uav_ls_rl.adapt import AdaptConfig, InMissionSurprise, RateBelief

    cfg = AdaptConfig(replan_gap_steps=5)
    nominal = MODEL.rates.expected_sum_rate
    point = MODEL.index_of((200, 200))
    waits = {}
    for hold in (True, False):
        surprise = InMissionSurprise(RateBelief(MODEL, cfg), nominal, cfg)
        surprise.planned(None, 3, hold=hold)
        waits[hold] = surprise.add(point, 0.2 * nominal[point], 4)
    assert waits == {True: False, False: True}


def test_with_the_gap_on_change_a_replan_that_kept_the_route_acts_on_the_next_step():
    from uav_ls_rl.adapt import AdaptConfig, make_learner
    from uav_ls_rl.dqn import DEFAULT, new_state

    network = new_state(MODEL, DEFAULT, 0).q_network      # unused: mission 1 flies the plan
    nominal = MODEL.rates.expected_sum_rate
    replans = {}
    for on_change in (False, True):
        learner = make_learner(MODEL.scenario, network, {"encoding": "onehot"},
                               AdaptConfig(seed=1, replan_gap_on_change=on_change,
                                           replan_gap_steps=5, probe_in_mission=False))
        act, point, spent = learner.policy(), MODEL.start, 0
        for factor in (1.5, 0.3, 1.0):     # 50% more (the route stays), then 70% less
            action = act(point, spent)
            nxt, nxt_spent, _, _ = MODEL.step(point, spent, action)
            learner.observe(point, spent, action, int(nxt), int(nxt_spent),
                            factor * nominal[int(nxt)])
            point, spent = int(nxt), int(nxt_spent)
        replans[on_change] = learner.end_mission()["replans"]
    assert replans[False] == 1 and replans[True] >= 2   # the 70% drop waits only without
