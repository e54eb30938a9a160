# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The curriculum's coarse grids shifted so that the landing spots are their points.

With ``coarse_shift`` a coarse grid's origin moves by a multiple of the fine cell so that
the spots are coarse points: every coarse point is then where a fine point is, with that
point's rates and network input, and a seed trained on it lands on the fine grid's spot.
The fine scenario, its optimum and the reported numbers stay the scenario's own.
"""

import copy
import dataclasses

import numpy as np
import torch
import pytest
from test_fine_grids import SMALL_FINE, train_file

from uav_ls_rl import curriculum, dqn, features
from uav_ls_rl.coarse import CoarseMissionModel, coarse_scenario, spot_offset
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import load_scenario, scenario_from_dict

#: SMALL_FINE's spot (100, 300) is no point of its 11 x 11 grid (40 m cells) ...
SPOT = (100.0, 300.0)
#: ... but is one of that grid shifted by (-20, -20) m.
OFFSET = (-20.0, -20.0)
#: The static input columns that depend on the position and the spots, not on final_m.
POSITION_AND_SPOT = np.r_[0:2 + 4 * features.FOURIER_FREQUENCIES,
                          features.STATIC_SIZE - 4:features.STATIC_SIZE]


@pytest.fixture(scope="module")
def fine():
    return MissionModel(scenario_from_dict(SMALL_FINE))


def _fine_points_of(coarse, fine):
    """The coarse points inside the area, and the fine point at each one's position."""
    inside = np.flatnonzero(((coarse.position_m >= 0)
                             & (coarse.position_m <= fine.scenario.size_m)).all(axis=1))
    return inside, np.array([fine.index_of(coarse.position_m[p]) for p in inside])


def test_a_shifted_grid_has_the_spot_as_a_point_and_every_point_on_the_fine_grid(fine):
    assert spot_offset(fine.scenario, 11) == OFFSET
    coarse = curriculum.coarse_model(fine.scenario, 11, shift=True)
    assert coarse.offset_m == OFFSET and coarse.true_spots_m == {}
    spots = np.flatnonzero(coarse.is_landing_spot)
    assert [tuple(coarse.position_m[p]) for p in spots] == [SPOT]
    # Each coarse point is a fine point (or half a coarse cell beyond the area's edge) ...
    cell = fine.scenario.cell_m
    np.testing.assert_array_equal(coarse.position_m % cell, 0.0)
    assert coarse.position_m.min() == -20.0 and coarse.position_m.max() == 380.0
    inside, at = _fine_points_of(coarse, fine)
    assert len(inside) == 10 * 10
    # ... with the fine point's rates and the fine grid's input of position and spot.
    np.testing.assert_array_equal(coarse.rates.expected_sum_rate[inside],
                                  fine.rates.expected_sum_rate[at])
    np.testing.assert_array_equal(coarse.rates.snr[inside], fine.rates.snr[at])
    np.testing.assert_allclose(features.static_table(coarse)[inside][:, POSITION_AND_SPOT],
                               features.static_table(fine)[at][:, POSITION_AND_SPOT],
                               atol=1e-6)
    # The plain coarse grid has none of that: its spot is 28 m off, its input differs.
    plain = curriculum.coarse_model(fine.scenario, 11)
    assert not fine.is_landing_spot[fine.index_of(plain.points_m[plain.is_landing_spot][0])]
    # Dynamics: the coarse grid's own moves (the unshifted one's), its rest on the spot.
    for table in ("next_point", "off_grid"):
        np.testing.assert_array_equal(getattr(coarse, table), getattr(plain, table))
    assert coarse.lands[spots[0]].sum() == 1
    # Start and final: the shifted points nearest the fine ones.
    assert tuple(coarse.position_m[coarse.start]) == (-20.0, -20.0)   # 20 m either way
    assert tuple(coarse.position_m[coarse.final]) == (380.0, 380.0)


def test_spots_already_on_the_coarse_grid_are_not_shifted(fine):
    data = copy.deepcopy(SMALL_FINE)
    data["landing_spots_m"] = [[80, 320], [200, 200]]
    scenario = scenario_from_dict(data)
    assert spot_offset(scenario, 11) == (0.0, 0.0)
    shifted = curriculum.coarse_model(scenario, 11, shift=True)
    plain = MissionModel(coarse_scenario(scenario, 11))
    np.testing.assert_array_equal(shifted.position_m, plain.points_m)
    np.testing.assert_array_equal(shifted.rates.expected_sum_rate,
                                  plain.rates.expected_sum_rate)
    np.testing.assert_array_equal(features.static_table(shifted), features.static_table(plain))


def test_spots_that_cannot_all_be_points_place_the_one_where_a_rest_collects_most():
    data = copy.deepcopy(SMALL_FINE)
    # (300, 100) is by the user at (300, 100); (100, 280) is far from all three users. Their
    # residues modulo 40 m differ on the y axis: no shift puts both on coarse points.
    data["landing_spots_m"] = [[100, 280], [300, 100]]
    scenario = scenario_from_dict(data)
    offset = spot_offset(scenario, 11)
    assert offset == (-20.0, -20.0)
    coarse = CoarseMissionModel(scenario, 11, offset, true_spots=False)
    placed = {tuple(coarse.position_m[p]) for p in np.flatnonzero(coarse.is_landing_spot)}
    assert (300.0, 100.0) in placed and (100.0, 280.0) not in placed
    # With true spots as well, the other one is stood for by its nearest shifted point.
    both = CoarseMissionModel(scenario, 11, offset, true_spots=True)
    placed = {tuple(both.position_m[p]) for p in np.flatnonzero(both.is_landing_spot)}
    assert placed == {(300.0, 100.0), (100.0, 280.0)}


def test_the_scale_layouts_have_more_spots_on_points_when_shifted():
    for name in ("fringe", "harbour", "ridge", "scatter", "twin"):
        scenario = load_scenario(f"bench/scale41/{name}.yaml")
        spots = {tuple(map(float, s)) for s in scenario.landing_spots_m}
        for grid in curriculum.coarse_grids(41):
            plain = curriculum.coarse_model(scenario, grid)
            shifted = curriculum.coarse_model(scenario, grid, shift=True)
            on_plain = spots & {tuple(p) for p in plain.points_m[plain.is_landing_spot]}
            on_shifted = spots & {tuple(p) for p in shifted.position_m[shifted.is_landing_spot]}
            assert len(on_shifted) > len(on_plain), (name, grid)
            # The spot where a rest collects most is a point wherever there is a tie.
            rest = shifted.rates.expected_sum_rate[shifted.is_landing_spot]
            assert tuple(shifted.position_m[shifted.is_landing_spot][rest.argmax()]) in spots


@pytest.fixture(scope="module")
def coarse_runs(fine):
    """The coarse stages of ``fine`` (seed 0) with three candidates."""
    runs = {}
    for picks in (3,):
        cfg = dataclasses.replace(dqn.FINE, num_envs=8, buffer_size=20_000,
                                  learning_starts=256, batch_size=64, coarse_shift=True,
                                  coarse_fine_attempts=picks, coarse_plan_share=0.0)
        state = dqn.new_state(fine, cfg, 0)
        _, _, stopped = curriculum.coarse_stages(fine, cfg, state, episodes=6_000)
        assert stopped is None
        runs[picks] = (cfg, state, dqn.greedy_mission(fine, state.q_network, cfg.encoding,
                                                      cfg.shield))
    return runs


def test_a_seed_picked_by_its_fine_flight_lands_on_the_fine_grids_spot(coarse_runs):
    # The coarse plans rest on the spot; picked by its flight on the fine grid, the seed
    # lands on the fine grid's spot (100, 300) there too (the first candidate alone, the
    # seed without picking, hovers beside it and flies 25 % of the optimum).
    seed = coarse_runs[3][2]
    rests = {tuple(seed.trajectory[i + 1]) for i, landed in enumerate(seed.landed) if landed}
    assert rests == {SPOT} and seed.returned


def test_the_last_coarse_grid_trains_until_enough_candidates_reach_its_optimum(coarse_runs):
    stages = coarse_runs[3][1].stages
    reached = [row for row in stages if row[4] >= curriculum.STAGE_RATIO]
    assert len(reached) == 3 and all(row[0] == 11 for row in stages)
    assert stages[-1] in reached        # it stopped at the third, not before or after


def test_picking_among_candidates_keeps_the_one_that_flies_the_fine_grid_best(
        fine, coarse_runs):
    cfg, trained, _ = coarse_runs[3]
    good = copy.deepcopy(trained.q_network.state_dict())
    bad = copy.deepcopy(dqn.new_state(fine, cfg, 1).q_network.state_dict())   # untrained

    def flown(weights):
        net = copy.deepcopy(trained.q_network)
        net.load_state_dict(weights)
        result = dqn.greedy_mission(fine, net, cfg.encoding, cfg.shield)
        return result.collected_data if result.returned else -1.0
    assert flown(good) > flown(bad)
    for order in ((bad, good), (good, bad)):
        pick = curriculum._FinePick(fine, cfg, trained.q_network)
        for weights in order:
            pick.offer(weights, reached=True)
        assert pick.reached == 2 and pick.score == flown(good)
        assert all(torch.equal(pick.weights[k], good[k]) for k in good)


def test_the_trained_and_reported_scenario_and_optimum_are_the_fine_ones(tmp_path):
    meta = train_file(SMALL_FINE, tmp_path, 150, "--set", "coarse_shift=true")
    assert meta["config"]["curriculum"] is True and meta["config"]["coarse_shift"] is True
    assert [list(p) for p in meta["scenario"]["landing_spots_m"]] == [list(SPOT)]
    assert meta["scenario"]["grid"] == SMALL_FINE["grid"]
    optimal, _ = optimal_mission(MissionModel(scenario_from_dict(SMALL_FINE)))
    assert meta["training"]["optimal_data"] == optimal.collected_data


@pytest.mark.parametrize("name", ["paper_fig3_snr10", "paper_fig4_beta0.1"])
def test_the_paper_scenarios_train_with_no_coarse_stage(name):
    model = MissionModel(load_scenario(name))
    assert model.n == 11 and dqn.auto_preset(model) == "default"
    assert curriculum.coarse_grids(model.n) == []
    # Even the fine preset with both options has no coarser grid to train there.
    cfg = dataclasses.replace(dqn.FINE, coarse_shift=True, coarse_fine_attempts=3)
    state = dqn.new_state(model, cfg, 0)
    seeded, _, stopped = curriculum.coarse_stages(model, cfg, state, episodes=100)
    assert stopped is None and state.stages == [] and state.episodes == 0
    assert seeded == dataclasses.replace(cfg, curriculum=False)
