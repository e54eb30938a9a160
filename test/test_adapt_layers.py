# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A building that is not on the map, placed from the rates measured on a route.

It is believed in where the UAV has not been: the map is closer to the truth at the
points not measured than the belief without the layer.
"""

from __future__ import annotations

import copy

import numpy as np
from test_adapt import NOMINAL, TRUE

from uav_ls_rl.adapt import AdaptConfig, RateBelief
from uav_ls_rl.channel import shadowed, shadowed_by_each
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import scenario_from_dict

MODEL = MissionModel(scenario_from_dict(NOMINAL))   # 5 x 5, users by (300, 100), (100, 400)


def _measured(truth: dict, route_m: list, cfg: AdaptConfig) -> RateBelief:
    """A belief that measured the truth's mean rates 20 times at each point of ``route_m``."""
    rates = MissionModel(scenario_from_dict(truth)).rates.expected_sum_rate
    belief = RateBelief(MODEL, cfg)
    route = [MODEL.index_of(p) for p in route_m]
    belief.add(np.repeat(route, 20), np.repeat(rates[route], 20))
    belief.fit_prior()
    return belief


def _log_error(belief: RateBelief, truth: dict, route_m: list) -> float:
    """Mean absolute log error of the believed prior at the points not measured."""
    rates = MissionModel(scenario_from_dict(truth)).rates.expected_sum_rate
    away = np.setdiff1d(np.arange(MODEL.num_points), [MODEL.index_of(p) for p in route_m])
    return float(np.abs(np.log(belief.prior[away] / rates[away])).mean())


def test_each_box_shadows_what_all_boxes_shadow_together():
    altitude_m = MODEL.scenario.altitude_m
    truth = scenario_from_dict(TRUE)
    points = MODEL.points_m
    users = np.asarray(truth.users_m, dtype=float)
    lo = np.array([[o.x_m[0], o.y_m[0], 0.0] for o in truth.obstacles])
    hi = np.array([[o.x_m[1], o.y_m[1], o.height_m] for o in truth.obstacles])
    each = shadowed_by_each(points, altitude_m, users, lo, hi)
    assert each.shape == (len(points), len(users), 2)
    assert np.array_equal(each.any(axis=-1), shadowed(points, altitude_m, users,
                                                      truth.obstacles))
    assert each[..., 0].any() and each[..., 1].any() and not np.array_equal(*each.T)


def test_a_building_not_on_the_map_is_placed_and_shadows_only_behind_it():
    route = [[x, 0] for x in range(0, 500, 100)] + [[400, y] for y in (100, 200)]
    truth = dict(copy.deepcopy(NOMINAL), obstacles=[TRUE["obstacles"][1]])
    plain = _measured(truth, route, AdaptConfig(unmapped_buildings=0))
    layered = _measured(truth, route, AdaptConfig())
    assert len(layered.buildings) >= 1
    assert np.all(layered.user_weights == 1.0)          # lost links, not users gone
    assert _log_error(layered, truth, route) < 0.5 * _log_error(plain, truth, route)
