# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The fleet's battery shield: each UAV's own, with the done UAVs in its way.

A UAV's single-UAV shield (:meth:`MissionModel.shield_mask`) keeps its final point within
reach along its shortest route. In a fleet a done UAV stays where it is for the rest of
the mission, and separation keeps every other UAV off its point, so a route through it is
no route: here each active UAV's shield counts its flying steps to its final point around
the done UAVs' points (:func:`steps_around`), and allows only the actions after which
those steps still fit its battery (:meth:`MissionModel.can_return`, the one home of that
rule). Where no done UAV is in the fleet it is the single-UAV shield, number for number.
Active UAVs move on, so they are not in the way of the shield; a joint action that meets
one is refused by separation (:func:`uav_ls_rl.fleet.separated`).
"""

from __future__ import annotations

import numpy as np

from uav_ls_rl.mission import MissionModel, NUM_ACTIONS, STAY

#: Steps of a point from which the final point cannot be reached at all.
UNREACHABLE = np.iinfo(np.int32).max
#: Route tables kept per fleet (one per UAV and set of done UAVs' points).
MAX_TABLES = 4096


def steps_around(member: MissionModel, blocked: tuple[int, ...]) -> np.ndarray:
    """Flying steps from each point to ``member``'s final point around ``blocked`` points.

    :data:`UNREACHABLE` where no route avoids them. With nothing blocked it is the
    Chebyshev distance, ``member.steps_to_final``.
    """
    free = np.ones(member.num_points, dtype=bool)
    free[list(blocked)] = False
    dist = np.full(member.num_points, UNREACHABLE, dtype=np.int64)
    if not free[member.final]:
        return dist
    dist[member.final] = 0
    moves = member.next_point[:, 1:]
    while True:
        nearer = np.where(free, np.minimum(dist, dist[moves].min(axis=1) + 1), UNREACHABLE)
        nearer[member.final] = 0
        if np.array_equal(nearer, dist):
            return dist
        dist = nearer


class FleetShield:
    """Every UAV's battery shield in fleet states, done UAVs in the way (module docstring)."""

    def __init__(self, models: tuple[MissionModel, ...]):
        self.models = models
        self._tables: dict[tuple[int, tuple[int, ...]], np.ndarray] = {}

    def route(self, u: int, blocked: tuple[int, ...]) -> np.ndarray:
        """:func:`steps_around` of UAV ``u``, kept."""
        key = (u, blocked)
        table = self._tables.get(key)
        if table is None:
            table = steps_around(self.models[u], blocked)
            if len(self._tables) < MAX_TABLES:
                self._tables[key] = table
        return table

    def masks(self, points: np.ndarray, spent: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Each UAV's shielded actions ``(N, U, 9)`` in fleet states ``(N, U)``.

        An active UAV's safe actions, or all nine where none is safe (the single shield's
        fallback); a done UAV only stays.
        """
        points = np.asarray(points, dtype=np.int64)
        spent = np.asarray(spent, dtype=np.int64)
        count, size = points.shape
        actions = np.arange(NUM_ACTIONS)
        out = np.empty((count, size, NUM_ACTIONS), dtype=bool)
        for u, member in enumerate(self.models):
            own = member.shield_mask(points[:, u], spent[:, u])
            others = np.delete(np.arange(size), u)
            blocked = np.where(active[:, others], -1, points[:, others])       # (N, U-1)
            rows = np.flatnonzero(active[:, u] & (blocked >= 0).any(axis=1))
            if len(rows):
                keys, inverse = np.unique(np.sort(blocked[rows], axis=1), axis=0,
                                          return_inverse=True)
                tables = np.stack([self.route(u, tuple(int(b) for b in key if b >= 0))
                                   for key in keys])
                at = points[rows, u][:, None]
                after = member.next_point[at, actions]
                dist = tables[inverse.reshape(-1)[:, None], after]
                reachable = dist < UNREACHABLE
                safe = reachable & member.can_return(
                    after, spent[rows, u][:, None] + member.step_cost[at, actions],
                    np.where(reachable, dist, 0))
                own[rows] = safe | ~safe.any(axis=1, keepdims=True)
            out[:, u] = np.where(active[:, u, None], own, actions == STAY)
        return out
