# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""One blocked point is a shadow there, not users gone and not a shadow on its neighbours."""

from __future__ import annotations

import copy

import numpy as np
from test_adapt import NOMINAL

from uav_ls_rl.adapt import AdaptConfig, RateBelief
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import scenario_from_dict

MODEL = MissionModel(scenario_from_dict(NOMINAL))   # users by (300, 100) and by (100, 400)
SOUTH_EDGE = [MODEL.index_of([x, 0]) for x in range(0, 500, 100)]
BLOCKED = MODEL.index_of([300, 0])                  # beside the users at (400, 0), (300, 100)


def shares_alone(**fields) -> AdaptConfig:
    """The belief's shares and correction alone: no buildings placed."""
    return AdaptConfig(unmapped_buildings=0, **fields)


def believe(cfg: AdaptConfig, blocked_share: float) -> RateBelief:
    """The south edge measured once per point at the nominal rates, but ``BLOCKED`` lower."""
    nominal = MODEL.rates.expected_sum_rate
    belief = RateBelief(MODEL, cfg)
    for point in SOUTH_EDGE:
        share = blocked_share if point == BLOCKED else 1.0
        belief.add(np.array([point]), np.array([share * nominal[point]]))
    return belief


def test_a_point_of_its_own_keeps_a_deep_shadow_off_the_neighbours():
    nominal = MODEL.rates.expected_sum_rate
    neighbour = MODEL.index_of([300, 100])
    maps = {sd: believe(shares_alone(point_sd=sd, user_min_points=1), 0.1).rate_map()
            for sd in (0.0, 1.0)}
    for rates in maps.values():
        assert rates[BLOCKED] / nominal[BLOCKED] < 0.15       # the point itself is as measured
    assert maps[0.0][neighbour] / nominal[neighbour] < 0.3     # without: the shadow spreads
    assert maps[1.0][neighbour] / nominal[neighbour] > 0.5


def test_users_gone_must_show_at_two_points():
    shares = {points: believe(shares_alone(user_min_points=points), 0.5)
              for points in (1, 2)}
    for belief in shares.values():
        belief.fit_prior()
    assert shares[1].user_weights[:2].max() < 0.8   # one point is taken for users partly gone
    assert np.all(shares[2].user_weights == 1.0)


def test_users_gone_from_two_points_are_still_found_with_two_points_required():
    gone = copy.deepcopy(NOMINAL)
    gone["users_m"] = [[0, 400], [100, 400]]          # the two users by (300, 100) left
    truth = MissionModel(scenario_from_dict(gone)).rates.expected_sum_rate
    belief = RateBelief(MODEL, shares_alone(user_min_points=2))
    path = [MODEL.index_of([x, 0]) for x in range(0, 400, 100)]
    belief.add(np.repeat(path, 20), np.repeat(truth[path], 20))
    belief.fit_prior()
    assert belief.user_weights[:2].max() < 0.4 < 0.5 < belief.user_weights[2:].min()
