# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The fleet's battery shield: routes around done UAVs, and no UAV freed of its shield."""

from __future__ import annotations

import random

import numpy as np

from test_fleet import random_fleet
from uav_ls_rl.fleet import FleetModel, fly_fleet
from uav_ls_rl.fleet_env import active_of, joint_actions, joint_index, joint_mask
from uav_ls_rl.fleet_shield import steps_around, UNREACHABLE
from uav_ls_rl.mission import STAY
from uav_ls_rl.scenario import fleet_from_dict


def _uav(start, final, battery_wh):
    return {"start_m": start, "final_m": final, "altitude_m": 40, "speed_mps": 12.5,
            "battery_wh": battery_wh, "flight_power_w": 400, "comm_power_w": 40}


#: 4 x 4 points: UAV 2 is done after one step at its final point (2, 2), on UAV 1's only
#: shortest route, the diagonal from (0, 0) to (3, 3); UAV 1 has eight flying steps.
BLOCKED = {"name": "blocked", "grid": {"size_m": 300, "cell_m": 100},
           "uavs": [_uav([0, 0], [300, 300], 7.9), _uav([200, 200], [200, 200], 1.5)],
           "channel": {"cell_edge_snr_db": 10}, "users_m": [[0, 0]], "landing_spots_m": []}


def lowest_allowed(model: FleetModel):
    """A chooser that takes the first joint action the masks allow: it stays while it may."""
    table = joint_actions(model.size)

    def act(points, spent, active):
        return table[joint_mask(model, points[None], spent[None])[0].argmax()]
    return act


def single_shields(model: FleetModel):
    """Each UAV's own single-UAV shield, blind to the others (what the fleet shield adds to)."""
    def masks(points, spent, active):
        return np.stack([np.where(active[:, u, None], m.shield_mask(points[:, u], spent[:, u]),
                                  np.arange(9) == STAY) for u, m in enumerate(model.models)],
                        axis=1)
    return masks


def test_routes_around_done_uavs_are_the_chebyshev_distance_with_nothing_in_the_way():
    model = FleetModel(fleet_from_dict(BLOCKED))
    member = model.models[0]
    assert np.array_equal(steps_around(member, ()), member.steps_to_final)
    around = steps_around(member, (member.index_of([200, 200]),)).reshape(4, 4)
    assert around[0, 0] == 4 and around[1, 1] == 3 and around[2, 2] == UNREACHABLE
    assert (steps_around(member, (member.final,)) == UNREACHABLE).all()


def test_a_uav_is_not_shielded_into_a_route_a_done_uav_blocks():
    """The single shield lets UAV 1 hover until the diagonal is its only way, into UAV 2."""
    model = FleetModel(fleet_from_dict(BLOCKED))
    flown = fly_fleet(model, lowest_allowed(model))
    assert flown.returned, flown.uavs[0].trajectory
    assert flown.uavs[0].trajectory[-4:] == [
        [100.0, 0.0], [200.0, 100.0], [300.0, 200.0], [300.0, 300.0]]
    blind = FleetModel(fleet_from_dict(BLOCKED))
    blind.shield.masks = single_shields(blind)
    stranded = fly_fleet(blind, lowest_allowed(blind))
    assert stranded.uavs[1].returned and not stranded.uavs[0].returned
    assert stranded.uavs[0].trajectory[-1] == [100.0, 100.0]


def test_where_shields_collide_the_allowed_joint_actions_keep_one_uav_shielded():
    """Both UAVs can return only through the middle point: one of them goes there."""
    crossing = {"name": "crossing", "grid": {"size_m": 200, "cell_m": 100},
                "uavs": [_uav([0, 0], [200, 200], 8), _uav([200, 0], [0, 200], 8)],
                "channel": {"cell_edge_snr_db": 10}, "users_m": [[0, 0]],
                "landing_spots_m": []}
    model = FleetModel(fleet_from_dict(crossing))
    points = np.array([[model.models[0].start, model.models[1].start]])
    spent = np.array([[m.energy.last_spent - m.energy.flight_units for m in model.models]])
    middle = model.models[0].index_of([100, 100])
    mask = joint_mask(model, points, spent)[0]
    assert not mask[joint_index([STAY, STAY])]
    allowed = joint_actions(2)[mask]
    to_middle = np.stack([m.next_point[points[0, u], allowed[:, u]] == middle
                          for u, m in enumerate(model.models)], axis=1)
    assert len(allowed) > 0 and (to_middle.sum(axis=1) == 1).all()
    assert to_middle[:, 0].any() and to_middle[:, 1].any()


def test_with_every_uav_active_the_fleet_shield_is_each_uavs_own():
    """No done UAV: the joint mask is every UAV's single-UAV shield and separation."""
    rng = np.random.default_rng(3)
    for seed in range(6):
        model = FleetModel(fleet_from_dict(random_fleet(random.Random(seed))))
        points = rng.integers(0, model.num_points, size=(200, 2))
        spent = np.stack([rng.integers(0, m.energy.last_spent + 1, size=200)
                          for m in model.models], axis=1)
        active = active_of(model, spent)
        assert np.array_equal(model.shield.masks(points, spent, active),
                              single_shields(model)(points, spent, active))


def test_a_refused_move_falls_back_to_the_moves_the_fleet_shield_allows_first():
    """UAV 1 at (0, 0), four flying steps left, UAV 2 done on the diagonal."""
    from uav_ls_rl.fleet_deciders import fallback_actions
    model = FleetModel(fleet_from_dict(BLOCKED))
    first, second = model.models
    points = np.array([first.start, second.start])
    spent = np.array([first.energy.last_spent - 3 * first.energy.flight_units,
                      second.energy.last_spent + 1])
    order = fallback_actions(model, points, spent, 0, STAY)
    assert order[0] == STAY and sorted(order) == list(range(9))
    reached = [first.points_m[first.next_point[first.start, a]].tolist() for a in order]
    assert sorted(reached[1:4]) == [[0.0, 100.0], [100.0, 0.0], [100.0, 100.0]]
    assert all(first.next_point[first.start, a] == first.start for a in order[4:])
