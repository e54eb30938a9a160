# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The fleet's synchronous steps, rebuilt from the UAVs' own states as they arrive.

Each UAV reports its states separately (numbered by ``step``); the fleet's state at step
``t`` exists once every UAV has reported step ``t`` or was done before it (then it stays at
its last point and is not active). The channel serves step ``t`` from it, and each UAV's
policy decides step ``t + 1`` from it, so that a fleet flown over separate processes
steps together as docs/fleet.md has it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class FleetState(NamedTuple):
    """The fleet at one step: arrays over UAVs."""

    step: int
    points: np.ndarray
    spent: np.ndarray
    acted: np.ndarray    # it took an action in the step that ended here (step >= 1)
    done: np.ndarray     # done after this step: it acts no more

    @property
    def active(self) -> np.ndarray:
        """The UAVs that act in the next step."""
        return ~self.done


class FleetSteps:
    """Every UAV's reported states by step, and the fleet states they complete."""

    def __init__(self, size: int):
        self.size = size
        self.states: list[dict[int, tuple[int, int, bool]]] = [{} for _ in range(size)]
        self.done_step: list[int | None] = [None] * size

    def add(self, uav: int, step: int, point: int, spent: int, done: bool) -> None:
        """Record UAV ``uav``'s state of ``step`` (repeats replace, the first done sticks)."""
        self.states[uav][step] = (point, spent, done)
        if done and (self.done_step[uav] is None or step < self.done_step[uav]):
            self.done_step[uav] = step

    def at(self, step: int) -> FleetState | None:
        """The fleet's state at ``step``, or None while a UAV has not reported it."""
        points, spent = np.zeros(self.size, dtype=np.int64), np.zeros(self.size, np.int64)
        acted, done = np.zeros(self.size, dtype=bool), np.zeros(self.size, dtype=bool)
        for u in range(self.size):
            last = self.done_step[u]
            if step in self.states[u] and (last is None or step <= last):
                points[u], spent[u], done[u] = self.states[u][step]
                acted[u] = step >= 1
            elif last is not None and last < step:
                points[u], spent[u], _ = self.states[u][last]
                done[u] = True
            else:
                return None
        return FleetState(step, points, spent, acted, done)

    @property
    def over(self) -> bool:
        """Whether every UAV is done."""
        return all(d is not None for d in self.done_step)
