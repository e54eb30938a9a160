# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A fleet of UAV base stations sharing users and landing spots (docs/fleet.md).

A layer over :class:`~uav_ls_rl.mission.MissionModel`: each UAV keeps its own single-UAV
model (its own altitude, powers and battery), and this module adds the two rules that make
them a fleet, each in one place:

- **association** (:meth:`FleetModel.serving`): each user is served, at each step, by the
  active UAV of highest expected rate from its position after the step, ties to the lower
  UAV index; users with no active UAV collect nothing;
- **separation** (:func:`separated`): after a step no two UAVs share a grid point, and no
  two swapped points during it (so a landing spot holds one UAV).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from uav_ls_rl.fleet_shield import FleetShield
from uav_ls_rl.mission import MissionModel, MissionResult
from uav_ls_rl.scenario import FleetScenario

#: Pair tables are built in blocks of at most this many (point, point, user) entries.
_BLOCK_ENTRIES = 4_000_000


def separated(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Whether a joint step keeps the fleet apart; ``(..., U)`` points in, ``(...)`` out.

    No two UAVs (active or done) at one point after the step, and no two that swapped
    points in it.
    """
    before = np.asarray(before)
    after = np.asarray(after)
    same = after[..., :, None] == after[..., None, :]
    swap = (after[..., :, None] == before[..., None, :]) & \
        (after[..., None, :] == before[..., :, None]) & \
        (before[..., :, None] != before[..., None, :])
    off_diagonal = ~np.eye(after.shape[-1], dtype=bool)
    return ~((same | swap) & off_diagonal).any(axis=(-2, -1))


class FleetModel:
    """The single-UAV models of a fleet, with association and separation on top."""

    def __init__(self, fleet: FleetScenario):
        """Build each UAV's model (its tables use that UAV's altitude)."""
        self.fleet = fleet
        self.models = tuple(MissionModel(member) for member in fleet.members)
        self.size = len(self.models)
        first = self.models[0]
        self.n = first.n
        self.num_points = first.num_points
        self.step_s = first.step_s
        self.points_m = first.points_m
        #: E[R_k] of each UAV at each point, ``(U, points, K)``.
        self.user_rates = np.stack([m.rates.expected_rates for m in self.models])

    @functools.cached_property
    def shield(self) -> FleetShield:
        """Every UAV's battery shield, with the done UAVs in its way."""
        return FleetShield(self.models)

    @property
    def starts(self) -> np.ndarray:
        """Start points of the UAVs, ``(U,)``."""
        return np.array([m.start for m in self.models])

    @property
    def finals(self) -> np.ndarray:
        """Final points of the UAVs, ``(U,)``."""
        return np.array([m.final for m in self.models])

    def _rates_of(self, points: np.ndarray, active: np.ndarray) -> np.ndarray:
        """E[R_k] of each UAV at its point, ``-inf`` for done UAVs: ``(..., U, K)``."""
        points = np.asarray(points)
        rates = self.user_rates[np.arange(self.size), points]
        return np.where(np.asarray(active)[..., None], rates, -np.inf)

    def serving(self, points: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Association: the UAV that serves each user, ``(..., K)``; -1 where none is active.

        The active UAV of highest expected rate from its point, ties to the lower index.
        """
        rates = self._rates_of(points, active)
        best = np.argmax(rates, axis=-2)
        return np.where(np.asarray(active).any(axis=-1)[..., None], best, -1)

    def collected(self, points: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Expected data of a step that ends at ``points``: ``dt * sum_k E[R_k]`` of its server."""
        best = self._rates_of(points, active).max(axis=-2)
        return self.step_s * np.where(np.isfinite(best), best, 0.0).sum(axis=-1)

    def pair_collected(self) -> np.ndarray:
        """:meth:`collected` of two active UAVs at every pair of points, ``(points, points)``."""
        if self.size != 2:
            raise ValueError("pair tables are for fleets of two")
        points = self.num_points
        users = self.user_rates.shape[-1]
        rows = max(1, _BLOCK_ENTRIES // max(1, points * users))
        table = np.empty((points, points))
        both = np.ones(2, dtype=bool)
        for first in range(0, points, rows):
            block = np.arange(first, min(points, first + rows))
            pairs = np.stack(np.broadcast_arrays(block[:, None], np.arange(points)[None, :]),
                             axis=-1)
            table[block] = self.collected(pairs, both)
        table.setflags(write=False)
        return table


@dataclass
class FleetMissionResult:
    """One fleet mission: the fleet's collected data and each UAV's own mission.

    Each UAV's ``collected_data`` is what the users it served collected; the steps of a
    UAV end when it is done, the fleet's when every UAV is.
    """

    collected_data: float
    uavs: list[MissionResult]

    @property
    def returned(self) -> bool:
        """Whether every UAV ended at its own final point."""
        return all(uav.returned for uav in self.uavs)

    @property
    def steps(self) -> int:
        """Joint steps until every UAV was done."""
        return max(uav.steps for uav in self.uavs)

    def ratio_to(self, optimal_data: float) -> float:
        """Collected data as a share of the optimum; 0 unless every UAV returned."""
        if not self.returned or not optimal_data > 0:
            return 0.0
        return self.collected_data / optimal_data

    def to_json(self) -> dict:
        """The JSON object of the command-line tools."""
        return {"collected_data": self.collected_data, "steps": self.steps,
                "returned": self.returned, "uavs": [uav.to_json() for uav in self.uavs]}


def fly_fleet(model: FleetModel, choose_actions, max_steps: int | None = None
              ) -> FleetMissionResult:
    """Fly one fleet mission from the starts with expected rates until every UAV is done.

    ``choose_actions(points, spent, active) -> actions`` (arrays over UAVs) is the joint
    policy; done UAVs' actions are ignored. A joint step that breaks separation raises
    ``ValueError``: the policy must never choose one.
    """
    size = model.size
    points = model.starts.copy()
    spent = np.zeros(size, dtype=np.int64)
    active = np.ones(size, dtype=bool)
    trajectories = [[model.points_m[p].tolist()] for p in points]
    actions: list[list[int]] = [[] for _ in range(size)]
    landed: list[list[bool]] = [[] for _ in range(size)]
    served = np.zeros(size)
    total = 0.0
    limit = max_steps if max_steps is not None else max(
        m.energy.last_spent // m.energy.landed_units + 2 for m in model.models)
    steps = 0
    while active.any() and steps < limit:
        chosen = np.asarray(choose_actions(points.copy(), spent.copy(), active.copy()))
        after = points.copy()
        for u in np.flatnonzero(active):
            nxt, cost, did_land, _ = model.models[u].step(points[u], spent[u], chosen[u])
            after[u], spent[u] = int(nxt), int(cost)
            actions[u].append(int(chosen[u]))
            landed[u].append(bool(did_land))
            trajectories[u].append(model.points_m[after[u]].tolist())
        if not separated(points, after):
            raise ValueError(f"joint actions {chosen.tolist()} break separation at step {steps}")
        server = model.serving(after, active)
        per_user = model.step_s * np.where(server >= 0, _served_rates(model, after, server), 0.0)
        np.add.at(served, server[server >= 0], per_user[server >= 0])
        total += float(model.collected(after, active))
        points = after
        active &= ~np.array([m.energy.exhausted(s) for m, s in zip(model.models, spent)])
        steps += 1
    uavs = [MissionResult(float(served[u]), trajectories[u], actions[u], landed[u],
                          bool(points[u] == model.models[u].final)) for u in range(size)]
    return FleetMissionResult(total, uavs)


def _served_rates(model: FleetModel, points: np.ndarray, server: np.ndarray) -> np.ndarray:
    """Each user's E[R_k] from the UAV that serves it (any value where none does)."""
    users = np.arange(model.user_rates.shape[-1])
    safe = np.maximum(server, 0)
    return model.user_rates[safe, points[safe], users]
