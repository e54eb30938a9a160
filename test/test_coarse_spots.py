# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The curriculum's coarse grids keep each landing spot at its true position.

A landing spot between the coarse grid's points is stood for by the nearest coarse point,
with the true spot's rates and network input, so that a seed trained on the coarse grids
lands on the fine grid's spot; the fine scenario and its optimum stay the scenario's own.
The ``fine`` preset trains with ``coarse_true_spots: false`` (snapped spots) unless told.
"""

import copy
import dataclasses

import numpy as np
import pytest
from test_fine_grids import SMALL_FINE, train_file

from uav_ls_rl import curriculum, dqn, features
from uav_ls_rl.coarse import CoarseMissionModel, coarse_scenario
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import scenario_from_dict

#: A 21 x 21 grid (20 m cells) whose spot (100, 300) is no point of its 11 x 11 grid (40 m):
#: that grid snaps it to (80, 320).
OFF_GRID_SPOT = SMALL_FINE
SPOT = (100.0, 300.0)
SNAPPED = (80.0, 320.0)


@pytest.fixture(scope="module")
def fine():
    return MissionModel(scenario_from_dict(OFF_GRID_SPOT))


def test_the_coarse_stand_in_of_a_spot_has_the_spots_position_rates_and_input(fine):
    coarse = CoarseMissionModel(fine.scenario, 11)
    snapped = MissionModel(coarse_scenario(fine.scenario, 11))
    stand_in = coarse.index_of(SNAPPED)
    assert coarse.true_spots_m == {stand_in: SPOT}
    assert coarse.scenario.landing_spots_m == ((80.0, 320.0),)
    # The dynamics are the snapped coarse grid's: same moves, same step energies, same spot.
    for table in ("next_point", "step_cost", "is_landing_spot", "points_m", "steps_to_final"):
        np.testing.assert_array_equal(getattr(coarse, table), getattr(snapped, table))
    # Resting on the stand-in collects what resting on the true spot collects, per second.
    spot = fine.index_of(SPOT)
    assert coarse.rates.expected_sum_rate[stand_in] == pytest.approx(
        fine.rates.expected_sum_rate[spot], rel=1e-12)
    assert coarse.rates.expected_sum_rate[stand_in] != pytest.approx(
        snapped.rates.expected_sum_rate[stand_in], rel=1e-3)
    np.testing.assert_array_equal(coarse.rates.snr[stand_in], fine.rates.snr[spot])
    others = np.arange(coarse.num_points) != stand_in
    np.testing.assert_array_equal(coarse.rates.expected_sum_rate[others],
                                  snapped.rates.expected_sum_rate[others])
    # The network sees the stand-in as the fine grid's spot (every static input), and
    # every other coarse point with its offset to the true spot, as the fine grid shows it.
    table, fine_table = features.static_table(coarse), features.static_table(fine)
    np.testing.assert_array_equal(table[stand_in], fine_table[spot])
    for point_m in ((0, 0), (200, 200), (120, 280), (400, 400)):
        np.testing.assert_allclose(table[coarse.index_of(point_m)],
                                   fine_table[fine.index_of(point_m)], atol=1e-6)
    assert not np.allclose(features.static_table(snapped)[snapped.index_of((200, 200))],
                           fine_table[fine.index_of((200, 200))], atol=1e-6)


def test_spots_that_snap_to_one_point_are_stood_for_by_the_nearest():
    data = copy.deepcopy(OFF_GRID_SPOT)
    data["landing_spots_m"] = [[100, 300], [80, 300]]     # both snap to (80, 320)
    coarse = curriculum.coarse_model(scenario_from_dict(data), 11, true_spots=True)
    assert coarse.true_spots_m == {coarse.index_of(SNAPPED): (80.0, 300.0)}
    plain = curriculum.coarse_model(scenario_from_dict(data), 11, true_spots=False)
    assert not hasattr(plain, "true_spots_m")
    np.testing.assert_array_equal(plain.grid_xy(), np.stack([plain.grid_ix, plain.grid_iy],
                                                            axis=1))


def test_a_seed_of_the_coarse_grid_lands_on_the_fine_grids_spot(fine):
    optimal, _ = optimal_mission(fine)
    assert optimal.landed_steps > 0
    cfg = dataclasses.replace(dqn.FINE, num_envs=8, buffer_size=20_000, learning_starts=256,
                              batch_size=64, coarse_true_spots=True, coarse_shift=False,
                              coarse_plan_share=0.0)
    state = dqn.new_state(fine, cfg, 0)
    _, _, stopped = curriculum.coarse_stages(fine, cfg, state, episodes=3_000)
    assert stopped is None and max(row[4] for row in state.stages) >= curriculum.STAGE_RATIO
    seed = dqn.greedy_mission(fine, state.q_network, cfg.encoding, cfg.shield)
    first_rest = seed.landed.index(True) if any(seed.landed) else None
    assert first_rest is not None, "the seed never lands on the fine grid"
    # It rests on the true spot (100, 300), not on the coarse grid's (80, 320), and returns;
    # how long it rests there is the last stage's to learn (docs/training.md).
    assert tuple(seed.trajectory[first_rest + 1]) == SPOT
    assert all(tuple(seed.trajectory[i + 1]) == SPOT
               for i, landed in enumerate(seed.landed) if landed)
    assert seed.returned and seed.landed_steps > 0


def test_the_trained_and_reported_scenario_and_optimum_are_the_fine_ones(tmp_path, fine):
    meta = train_file(OFF_GRID_SPOT, tmp_path, 150, "--set", "coarse_true_spots=true")
    assert meta["config"]["curriculum"] is True and meta["config"]["coarse_true_spots"]
    assert [list(p) for p in meta["scenario"]["landing_spots_m"]] == [list(SPOT)]
    assert meta["scenario"]["grid"] == OFF_GRID_SPOT["grid"]
    optimal, _ = optimal_mission(MissionModel(scenario_from_dict(OFF_GRID_SPOT)))
    assert meta["training"]["optimal_data"] == optimal.collected_data
    # The fine model itself: the spot where the file puts it, inputs of its own grid points.
    assert fine.is_landing_spot[fine.index_of(SPOT)] and fine.is_landing_spot.sum() == 1
    np.testing.assert_array_equal(fine.grid_xy(), np.stack([fine.grid_ix, fine.grid_iy], 1))
