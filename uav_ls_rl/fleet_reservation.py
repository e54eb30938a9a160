# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Reservations of grid points, step by step: the one arbiter of a fleet's separation.

A UAV asks before each move: "in step ``t`` I go from my point with this battery by this
action". The move is granted only if no other UAV holds the point it leads to after the
step and no granted move of that step swaps with it; a UAV that is done after its move
holds its point for every later step. Requests are decided one at a time in arrival order,
so of two UAVs asking for one point at once exactly one gets it. The moves, energy and
doneness are each UAV's own :class:`~uav_ls_rl.mission.MissionModel`'s; separation in the
sense of :func:`uav_ls_rl.fleet.separated` follows from these holds (docs/fleet.md).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uav_ls_rl.fleet import FleetModel
from uav_ls_rl.mission import NUM_ACTIONS


class Request(NamedTuple):
    """One reservation request: UAV ``uav`` (0-based) moves in step ``step`` (1-based)."""

    uav: int
    step: int
    point: int
    spent: int
    action: int


class Grant(NamedTuple):
    """The answer: granted or not, the point the move leads to (-1 if refused), and why."""

    granted: bool
    point: int
    reason: str


class Reservations:
    """The points every UAV holds, by step, and the moves granted in each step."""

    def __init__(self, model: FleetModel):
        self.model = model
        starts = model.starts
        self.at = [{0: int(p)} for p in starts]      # uav -> step -> point held after it
        self.done_at: list[tuple[int, int] | None] = [None] * model.size  # (step, point)
        self.moves: dict[int, dict[int, tuple[int, int]]] = {}   # step -> uav -> (from, to)

    def holder(self, step: int, point: int, asking: int) -> int | None:
        """Another UAV that holds ``point`` after ``step``, if any."""
        for u in range(self.model.size):
            if u == asking:
                continue
            if self.at[u].get(step) == point:
                return u
            done = self.done_at[u]
            if done is not None and done[0] <= step and done[1] == point:
                return u
        return None

    def reserve(self, request: Request) -> Grant:
        """Decide one request (see the module's docstring)."""
        size, u, step = self.model.size, request.uav, request.step
        if not 0 <= u < size:
            return Grant(False, -1, f"uav {u + 1} is not one of the fleet's {size}")
        if not 0 <= request.action < NUM_ACTIONS:
            return Grant(False, -1, f"action {request.action}: actions are 0..8")
        if step < 1:
            return Grant(False, -1, f"step {step}: steps are numbered from 1")
        if self.done_at[u] is not None:
            return Grant(False, -1, f"uav {u + 1} is done since step {self.done_at[u][0]}")
        held = self.at[u].get(step)
        if held is not None:
            granted = self.moves.get(step, {}).get(u)
            if granted is not None and granted == (request.point, held):
                return Grant(True, held, "granted before")   # a repeated request
            return Grant(False, -1, f"uav {u + 1} already holds its point after step {step}")
        before = self.at[u].get(step - 1)
        if before != request.point:
            return Grant(False, -1, f"uav {u + 1} is at point {before} before step {step}, "
                                    f"not {request.point}")
        member = self.model.models[u]
        if not 0 <= request.spent <= member.energy.last_spent:
            return Grant(False, -1, f"spent {request.spent} is not an active battery level")
        nxt, cost, _, _ = member.step(np.int64(request.point), np.int64(request.spent),
                                      np.int64(request.action))
        target = int(nxt)
        other = self.holder(step, target, u)
        if other is not None:
            return Grant(False, -1, f"point {target} is held by uav {other + 1} after "
                                    f"step {step}")
        for v, (came, went) in self.moves.get(step, {}).items():
            if came == target and went == request.point and came != went:
                return Grant(False, -1, f"uav {v + 1} comes the other way in step {step}")
        self.at[u][step] = target
        self.moves.setdefault(step, {})[u] = (request.point, target)
        if member.energy.exhausted(int(cost)):
            self.done_at[u] = (step, target)
        return Grant(True, target, "granted")
