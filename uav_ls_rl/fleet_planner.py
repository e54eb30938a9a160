# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The exact joint optimum of a fleet: dynamic programming over every UAV's point and battery.

The yardstick for fleet planners and learners, as :mod:`uav_ls_rl.planner` is for one UAV.
The state of a fleet of two is (battery level of each UAV, point of each UAV); a done UAV's
levels collapse into one "done" level, at which it stays where it is. Every active step
spends battery, so a transition always raises the sum of the two level indices: the
backward induction runs over those sums, from the largest, and each sum's states are one
vectorized backup over all point pairs and all 81 joint actions. A fleet of one is the
single-UAV planner itself; fleets of three or more are refused.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from uav_ls_rl import limits
from uav_ls_rl.errors import UserError
from uav_ls_rl.fleet import FleetMissionResult, FleetModel, fly_fleet
from uav_ls_rl.mission import NUM_ACTIONS, MissionModel
from uav_ls_rl.planner import optimal_mission, reachable_levels

#: Elements of one vectorized backup (pairs of states x 81 joint actions) at most.
_CHUNK_ELEMENTS = 4_000_000


@dataclass(frozen=True)
class _Levels:
    """One UAV's battery levels: the active spent counts, and the level after each step."""

    spent: np.ndarray       # sorted active spent counts; index len(spent) is "done"
    after_fly: np.ndarray   # (levels,): level index after a flying step
    after_land: np.ndarray  # (levels,): level index after a landed step

    @property
    def done(self) -> int:
        return len(self.spent)

    def index(self, model: MissionModel, spent: int) -> int:
        if model.energy.exhausted(spent):
            return self.done
        return int(np.searchsorted(self.spent, spent))

    @classmethod
    def of(cls, model: MissionModel) -> _Levels:
        every = reachable_levels(model)
        active = every[~model.energy.exhausted(every)]

        def index_after(cost: int) -> np.ndarray:
            nxt = active + cost
            return np.where(model.energy.exhausted(nxt), len(active),
                            np.searchsorted(active, nxt))

        return cls(active, index_after(model.energy.flight_units),
                   index_after(model.energy.landed_units))


def _reachable_pairs(model: FleetModel, levels) -> list[tuple[int, int]]:
    """List the (level, level) pairs a joint mission can reach from full batteries.

    The UAVs step together, so their spent counts move in lockstep: of all pairs only a
    small lattice is reachable (a tenth on the paper's powers), and only it is tabled.
    """
    can_land = [bool(m.is_landing_spot.any()) for m in model.models]
    seen = {(0, 0)}
    frontier = [(0, 0)]
    while frontier:
        nxt = []
        for pair in frontier:
            options = []
            for u, (lv, i) in enumerate(zip(levels, pair)):
                if i == lv.done:
                    options.append([i])
                else:
                    options.append([int(lv.after_fly[i])]
                                   + ([int(lv.after_land[i])] if can_land[u] else []))
            for succ in itertools.product(*options):
                if succ != pair and succ not in seen:
                    seen.add(succ)
                    nxt.append(succ)
        frontier = nxt
    return sorted(seen)


def joint_plan_states(model: FleetModel) -> int:
    """States of the joint table of a fleet of two: reachable level pairs x point pairs."""
    levels = tuple(_Levels.of(m) for m in model.models)
    return len(_reachable_pairs(model, levels)) * model.num_points ** 2


@dataclass
class FleetPlan:
    """Optimal values and joint actions of a fleet of two, for every reachable state."""

    model: FleetModel
    levels: tuple[_Levels, _Levels]
    pair_id: np.ndarray   # (L1 + 1, L2 + 1): row of a level pair in the tables, -1 unreachable
    value: np.ndarray     # (pairs, points, points): best data to go; -inf: fails
    action: np.ndarray    # the same shape: joint action a1 * 9 + a2 (lowest on ties)

    def _state(self, points, spent) -> tuple[int, int, int]:
        i1, i2 = (lv.index(m, int(s)) for lv, m, s in zip(self.levels, self.model.models, spent))
        return int(self.pair_id[i1, i2]), int(points[0]), int(points[1])

    def best_actions(self, points, spent, active=None) -> np.ndarray:
        """Return an optimal joint action in a state reached from the starts, ``(2,)``."""
        joint = int(self.action[self._state(points, spent)])
        return np.array(divmod(joint, NUM_ACTIONS))

    @property
    def optimal_data(self) -> float:
        """The joint optimum from the starts (``-inf`` if no joint mission succeeds)."""
        starts = self.model.starts
        return float(self.value[self.pair_id[0, 0], starts[0], starts[1]])


def _joint_move_slots(model: FleetModel) -> np.ndarray:
    """Where each joint move's value lies in a block's slab, ``(P, P, 81)`` over (p1, p2, a).

    A slab holds, for one state pair, the gain plus value to go of every point pair after a
    step, once per (first lands?, second lands?) successor: ``(2, 2, P, P)`` flattened, and
    one ``-inf`` slot last, where every move that leaves the grid or breaks separation
    points. Gathering from the slab, not from the whole table, keeps the backup in cache.
    """
    first, second = model.models
    points = model.num_points
    p1 = np.arange(points)[:, None, None, None]
    p2 = np.arange(points)[None, None, :, None]
    n1 = first.next_point[:, :, None, None]
    n2 = second.next_point[None, None, :, :]
    allowed = ~first.off_grid[:, :, None, None] & ~second.off_grid[None, None, :, :]
    allowed &= (n1 != n2) & ~((n1 == p2) & (n2 == p1)) & (p1 != p2)
    successor = 2 * first.lands[:, :, None, None] + second.lands[None, None, :, :]
    slots = np.where(allowed, (successor * points + n1) * points + n2, 4 * points * points)
    return slots.transpose(0, 2, 1, 3).reshape(points, points, NUM_ACTIONS ** 2)


def _alone_gain(model: FleetModel, mover: int) -> np.ndarray:
    """Gain ``(P, 9)`` of UAV ``mover`` stepping while the other is done (``-inf`` off grid)."""
    member = model.models[mover]
    active = np.zeros(2, dtype=bool)
    active[mover] = True
    after = np.zeros((model.num_points, NUM_ACTIONS, 2), dtype=np.int64)
    after[..., mover] = member.next_point
    return np.where(member.off_grid, -np.inf, model.collected(after, active))


def solve_fleet(model: FleetModel) -> FleetPlan:
    """Backward induction over the reachable joint states of a fleet of two."""
    if model.size != 2:
        raise UserError(f"uavs: the exact joint optimum is implemented for fleets of up to 2 "
                        f"UAVs; this fleet has {model.size}")
    first, second = model.models
    lv1, lv2 = _Levels.of(first), _Levels.of(second)
    d1, d2 = lv1.done, lv2.done
    pairs = _reachable_pairs(model, (lv1, lv2))
    points = model.num_points
    states = len(pairs) * points * points
    if states > limits.MAX_FLEET_PLAN_STATES:
        raise UserError(f"uavs: the exact joint optimum needs {states:,} states (reachable "
                        f"battery levels x grid points of both UAVs), above the limit "
                        f"{limits.MAX_FLEET_PLAN_STATES:,} (see docs/limits.md)")
    pair_id = np.full((d1 + 1, d2 + 1), len(pairs), dtype=np.int64)   # last row: all -inf
    for row, (i1, i2) in enumerate(pairs):
        pair_id[i1, i2] = row
    value = np.full((len(pairs) + 1, points, points), -np.inf)
    action = np.zeros(value.shape, dtype=np.int8)
    final1, final2 = int(first.final), int(second.final)
    if pair_id[d1, d2] < len(pairs):
        value[pair_id[d1, d2], final1, final2] = 0.0
    slots = _joint_move_slots(model)
    pair_gain = model.pair_collected()
    alone = (_alone_gain(model, 0), _alone_gain(model, 1))
    chunk = max(1, _CHUNK_ELEMENTS // (points * NUM_ACTIONS) ** 2)
    by_sum: dict[int, list[tuple[int, int]]] = {}
    for i1, i2 in pairs:
        by_sum.setdefault(i1 + i2, []).append((i1, i2))
    for total in sorted(by_sum, reverse=True):
        both = [(i1, i2) for i1, i2 in by_sum[total] if i1 < d1 and i2 < d2]
        for start in range(0, len(both), chunk):
            block = np.array(both[start:start + chunk])
            i1s, i2s = block[:, 0], block[:, 1]
            # successor rows for (first lands?, second lands?), flattened to (B, 4)
            succ = pair_id[np.stack([lv1.after_fly[i1s], lv1.after_land[i1s]], 1)[:, :, None],
                           np.stack([lv2.after_fly[i2s], lv2.after_land[i2s]], 1)[:, None, :]]
            slab = np.full((len(block), 4 * points * points + 1), -np.inf)
            slab[:, :-1] = (value[succ.reshape(len(block), 4)] + pair_gain).reshape(len(block), -1)
            q = slab[np.arange(len(block))[:, None, None, None], slots[None]]   # (B, P, P, 81)
            best = np.argmax(q, axis=-1)
            ids = pair_id[i1s, i2s]
            action[ids] = best
            value[ids] = np.take_along_axis(q, best[..., None], axis=-1)[..., 0]
        for i1, i2 in by_sum[total]:
            if i1 == d1 and i2 < d2:        # the first UAV done, at its final point
                after = pair_id[d1, np.where(second.lands, lv2.after_land[i2], lv2.after_fly[i2])]
                q = np.where(second.next_point == final1, -np.inf,
                             alone[1] + value[after, final1, second.next_point])
                q[final1] = -np.inf
                action[pair_id[i1, i2], final1] = np.argmax(q, axis=1)
                value[pair_id[i1, i2], final1] = q.max(axis=1)
            elif i2 == d2 and i1 < d1:      # the second UAV done, at its final point
                after = pair_id[np.where(first.lands, lv1.after_land[i1], lv1.after_fly[i1]), d2]
                q = np.where(first.next_point == final2, -np.inf,
                             alone[0] + value[after, first.next_point, final2])
                q[final2] = -np.inf
                action[pair_id[i1, i2], :, final2] = np.argmax(q, axis=1) * NUM_ACTIONS
                value[pair_id[i1, i2], :, final2] = q.max(axis=1)
    return FleetPlan(model, (lv1, lv2), pair_id, value, action)


def optimal_fleet_mission(model: FleetModel) -> tuple[FleetMissionResult, object]:
    """Fly the joint optimum from the starts; :class:`UserError` if no joint mission succeeds.

    A fleet of one is the single-UAV optimum (:func:`uav_ls_rl.planner.optimal_mission`),
    with its plan.
    """
    if model.size == 1:
        result, plan = optimal_mission(model.models[0])
        return FleetMissionResult(result.collected_data, [result]), plan
    plan = solve_fleet(model)
    if not np.isfinite(plan.optimal_data):
        raise UserError(f"scenario '{model.fleet.name}' is infeasible: no joint mission "
                        "brings every UAV to its own final point")
    return fly_fleet(model, plan.best_actions), plan
