# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Route missions: a share of the missions from the start first fly to a landing spot.

With ``route_share`` that share of the missions that start at the start first fly the
shortest route to a landing spot drawn at random; there the network takes over. The route
needs the landing spots only, not the rates: it shows the replay what going to each spot
is worth, whichever spot the greedy mission rests at (``fine``'s last stage).
"""

import dataclasses

import numpy as np
import pytest
from test_coarse_plan import FLY_ONLY
from test_fine_grids import SMALL_FINE

from uav_ls_rl import curriculum, dqn
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import scenario_from_dict
from uav_ls_rl.train_config import build_config

#: SMALL_FINE with a second landing spot, so that a route has a spot to choose.
TWO_SPOTS = dict(SMALL_FINE, landing_spots_m=[*SMALL_FINE["landing_spots_m"], [40, 160]])


@pytest.fixture(scope="module")
def two_spots():
    return MissionModel(scenario_from_dict(TWO_SPOTS))


def _distance(model, point, target):
    return np.maximum(np.abs(model.grid_ix[point] - model.grid_ix[target]),
                      np.abs(model.grid_iy[point] - model.grid_iy[target]))


def test_nearer_moves_take_the_chebyshev_distance_from_every_point(two_spots):
    model = two_spots
    points = np.arange(model.num_points)
    rng = np.random.default_rng(0)
    for spot in np.flatnonzero(model.is_landing_spot):
        target = np.full(model.num_points, spot)
        nearer = model.nearer(points, target)
        ahead = _distance(model, model.next_point[points], spot)   # (P, 9)
        assert (nearer == (ahead == _distance(model, points, spot)[:, None] - 1)).all()
        assert not nearer[spot].any() and nearer[points != spot].any(axis=1).all()
        # Any choice among them, step after step, gets there in the distance.
        at, steps = points.copy(), np.zeros_like(points)
        for _ in range(model.n):
            moving = at != spot
            choice = (rng.random((len(at), 9)) * model.nearer(at, target)).argmax(axis=1)
            at = np.where(moving, model.next_point[at, choice], at)
            steps += moving
        assert (at == spot).all() and (steps == _distance(model, points, spot)).all()


def test_route_missions_fly_to_a_landing_spot_then_the_network_flies_on(two_spots):
    model = two_spots
    spots = np.flatnonzero(model.is_landing_spot)
    flight = model.energy.flight_units
    seen = {}
    for share in (0.0, 1.0):
        cfg = dataclasses.replace(FLY_ONLY, num_envs=1, exploring_starts=0.0, eps_start=1.0,
                                  eps_end=1.0, route_share=share)
        state = dqn.new_state(model, cfg, 0)
        dqn.train(model, cfg, state, optimal_data=1.0, episodes=12)
        assert {row[3] for row in state.metrics} == ({"route"} if share else {"start"})
        size = state.buffer.size
        point, spent = state.buffer.point[:size], state.buffer.spent[:size]
        # A spot reached with only flying steps, as many as its distance: a shortest route.
        arrivals = [int(((point == spot) & (spent == _distance(model, model.start, spot)
                                            * flight)).sum()) for spot in spots]
        # Points on a shortest route to each spot, with only flying steps spent so far.
        steps = spent // flight
        on_way = [{(int(p), int(k)) for p, k in zip(point[spent % flight == 0],
                                                    steps[spent % flight == 0])
                   if 0 < k < _distance(model, model.start, spot)
                   and _distance(model, model.start, p) == k
                   and _distance(model, p, spot) == _distance(model, model.start, spot) - k}
                  for spot in spots]
        seen[share] = arrivals, on_way, len(state.metrics)
    arrivals, on_way, missions = seen[1.0]
    # Every route mission reached its spot by a shortest route (the replay also holds the
    # first steps of the mission under way); both spots were drawn ...
    assert missions <= sum(arrivals) <= missions + 1 and min(arrivals) > 0
    # ... by more than one route to each: more points on the way than steps.
    for spot, points in zip(spots, on_way):
        assert len(points) > _distance(model, model.start, spot) - 1
    # Random flights from the start do not.
    assert seen[0.0][0] == [0, 0]


def test_the_last_stage_flies_routes_from_the_start_only():
    cfg = curriculum.last_stage_config(dqn.FINE, 41)
    assert cfg.route_share == curriculum.LAST_STAGE["route_share"] > 0
    assert dqn.FINE.route_share == dqn.DEFAULT.route_share == dqn.PAPER.route_share == 0.0
    model = MissionModel(scenario_from_dict(TWO_SPOTS))
    fly = dataclasses.replace(FLY_ONLY, exploring_starts=0.5, route_share=1.0)
    state = dqn.new_state(model, fly, 0)
    dqn.train(model, fly, state, optimal_data=1.0, episodes=60)
    kinds = [row[3] for row in state.metrics]
    assert set(kinds) == {"route", "explore"}   # every mission from the start is routed
    assert 0.3 < kinds.count("route") / len(kinds) < 0.7


def test_a_route_share_outside_zero_to_one_is_refused_by_name():
    with pytest.raises(UserError, match=r"route_share.*must be in \[0, 1\]"):
        build_config("fine", [("--set", {"route_share": 1.5})])
