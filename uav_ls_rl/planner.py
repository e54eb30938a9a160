# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The exact optimum: dynamic programming over grid point and battery.

The benchmark of Gangula et al. that the paper calls optimal: the largest expected
collected data over all missions that end at ``final_m``. The state is (grid point,
spent battery units); the landing state needs no dimension of its own because a landed
step is exactly a "stay" on a landing spot, whose cost the table ``step_cost`` already
holds. Values are vectorized over all grid points and actions; the Python loop runs
over the distinct reachable battery levels only (349 on the paper's scenarios).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel, MissionResult, fly


@dataclass
class OptimalPlan:
    """Optimal values and actions for every reachable (battery level, grid point)."""

    model: MissionModel
    levels: np.ndarray   # sorted reachable spent counts
    value: np.ndarray    # (levels, points): best expected data to go; -inf = cannot return
    action: np.ndarray   # (levels, points): an optimal action (lowest index on ties)

    def best_action(self, point: int, spent: int) -> int:
        """Return an optimal action in a state reached from the start."""
        return int(self.action[np.searchsorted(self.levels, spent), point])

    def actions(self, points: np.ndarray, spent: np.ndarray) -> np.ndarray:
        """Optimal actions at a batch of states (flat points, spent battery units).

        A spent count between two reachable levels takes the next level's (the one with
        less battery left: the cautious choice); beyond the last, the last level's.
        """
        rows = np.minimum(np.searchsorted(self.levels, spent), len(self.levels) - 1)
        return self.action[rows, points]

    @property
    def optimal_data(self) -> float:
        """The optimum from the start state (``-inf`` if infeasible)."""
        return float(self.value[0, self.model.start])


def reachable_levels(model: MissionModel) -> np.ndarray:
    """List the spent counts ``k*flight + m*landed`` reachable until the mission ends."""
    energy = model.energy
    top = energy.last_spent + energy.flight_units
    if top < 0:
        return np.zeros(1, dtype=np.int64)
    parts = []
    for k in range(top // energy.flight_units + 1):
        base = k * energy.flight_units
        landed = np.arange((top - base) // energy.landed_units + 1)
        parts.append(base + energy.landed_units * landed)
    return np.unique(np.concatenate(parts).astype(np.int64))


def _value_after(model: MissionModel, value_landed: np.ndarray,
                 value_flown: np.ndarray) -> np.ndarray:
    """Value ``(..., points, 9)`` of the state each action leads to (Bellman's backup).

    ``value_landed`` / ``value_flown``: values ``(..., points)`` at the battery level after a
    landed / a flying step.
    """
    nxt = model.next_point
    return np.where(model.lands, value_landed[..., nxt], value_flown[..., nxt])


def action_values(plan: OptimalPlan) -> np.ndarray:
    """Optimal Q-values ``(levels, points, 9)``: data of the step plus the best data to go.

    ``-inf`` where the action cannot end at ``final_m`` (or leaves the grid) and on levels
    where the mission is already over.
    """
    model, levels = plan.model, plan.levels
    top = len(levels) - 1
    after_fly = np.minimum(np.searchsorted(levels, levels + model.energy.flight_units), top)
    after_land = np.minimum(np.searchsorted(levels, levels + model.energy.landed_units), top)
    gain = np.where(model.off_grid, -np.inf, model.collected(model.next_point))
    q = gain + _value_after(model, plan.value[after_land], plan.value[after_fly])
    q[model.energy.exhausted(levels)] = -np.inf
    return q


def solve(model: MissionModel, point_gain: np.ndarray | None = None) -> OptimalPlan:
    """Backward induction from the emptiest battery level to the full battery.

    ``point_gain`` replaces the data of a step ending at each point
    (:meth:`MissionModel.collected`), for planners that price the users differently.
    """
    levels = reachable_levels(model)
    exhausted = model.energy.exhausted(levels)
    after_fly = np.searchsorted(levels, levels + model.energy.flight_units)
    after_land = np.searchsorted(levels, levels + model.energy.landed_units)
    num_points = model.num_points
    value = np.full((len(levels), num_points), -np.inf)
    action = np.zeros((len(levels), num_points), dtype=np.int8)
    nxt = model.next_point
    step_gain = model.collected(nxt) if point_gain is None else np.asarray(point_gain)[nxt]
    gain = np.where(model.off_grid, -np.inf, step_gain)   # never leave the grid
    end_value = np.full(num_points, -np.inf)
    end_value[model.final] = 0.0
    for i in range(len(levels) - 1, -1, -1):
        if exhausted[i]:
            value[i] = end_value
            continue
        q = gain + _value_after(model, value[after_land[i]], value[after_fly[i]])
        action[i] = np.argmax(q, axis=1)
        value[i] = np.take_along_axis(q, action[i][:, None].astype(np.intp), axis=1)[:, 0]
    return OptimalPlan(model, levels, value, action)


def optimal_mission(model: MissionModel) -> tuple[MissionResult, OptimalPlan]:
    """Fly the optimal mission from the start; :class:`UserError` if none can return."""
    plan = solve(model)
    if not np.isfinite(plan.optimal_data):
        scenario = model.scenario
        need = int(model.steps_to_final[model.start])
        can = int(model.energy.flying_steps_left(0))
        raise UserError(
            f"scenario '{scenario.name}' is infeasible: final_m {list(scenario.final_m)} is "
            f"{need} steps from start_m {list(scenario.start_m)} but the battery allows "
            f"only {can} flying steps")
    result = fly(model, plan.best_action)
    return result, plan
