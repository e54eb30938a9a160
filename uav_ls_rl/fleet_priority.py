# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A fleet planner that scales: prioritised planning and best responses, with an upper bound.

The exact joint optimum (:mod:`uav_ls_rl.fleet_planner`) grows as the product of the UAVs'
states. This planner never builds a joint table: each UAV is planned by an exact
single-UAV dynamic programme over (time, battery level, point) against the *fixed*
trajectories of the others:

- its points are reserved: it never stands where another stands after a step, never swaps
  with one, and ends on its final point only if no other passes there later;
- each step is worth its *marginal* data, what the users gain when it serves those it
  serves better than the others do (association, as the fleet model has it).

In priority order each UAV plans against those planned before it; then each, in turn,
re-plans against all the others (a best response) until no UAV improves the fleet's data.
Every best response keeps the others' data and maximises the fleet's total given them, so
the total never falls. Every order of the UAVs is tried for fleets of up to three.

The **upper bound** is the sum of the UAVs' single-UAV optima, each flying alone for every
user: in any successful joint mission each UAV flies a mission that ends at its final
point, the users it serves collect at most its full sum rate, and separation only removes
missions. The gap to it is an honest measure on fleets too large for the exact optimum.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from uav_ls_rl.errors import UserError
from uav_ls_rl.fleet import FleetMissionResult, FleetModel, fly_fleet
from uav_ls_rl.mission import NUM_ACTIONS, MissionModel, fly
from uav_ls_rl.planner import reachable_levels, solve

#: Best-response rounds after the priority pass, at most.
MAX_ROUNDS = 10
#: Subgradient steps of the upper bound's search over user prices.
BOUND_ITERATIONS = 30


@dataclass
class Track:
    """A planned UAV: its point at every time and whether it acts in each step."""

    actions: list[int]
    points: np.ndarray   # (steps + 1,): point at t = 0 .. steps

    def point_at(self, t: int) -> int:
        """Where the UAV is at time ``t`` (it stays where it ended once done)."""
        return int(self.points[min(t, len(self.points) - 1)])

    @property
    def steps(self) -> int:
        """Steps it acts in."""
        return len(self.actions)


def _track(model: MissionModel, actions: list[int]) -> Track:
    points, spent = [model.start], 0
    for action in actions:
        nxt, spent, _, _ = model.step(points[-1], spent, action)
        points.append(int(nxt))
    return Track(list(actions), np.array(points))


def best_response(fleet: FleetModel, u: int, others: dict[int, Track]) -> list[int] | None:
    """Plan UAV ``u`` against the fixed tracks of ``others``: the best marginal data.

    Returns its actions, or None when no mission of ``u`` can end at its final point
    around the others.
    """
    model = fleet.models[u]
    energy = model.energy
    every = reachable_levels(model)
    levels = every[~energy.exhausted(every)]
    done = len(levels)

    def after(cost: int) -> np.ndarray:
        nxt = levels + cost
        return np.where(energy.exhausted(nxt), done, np.searchsorted(levels, nxt))

    after_fly, after_land = after(energy.flight_units), after(energy.landed_units)
    horizon = done + 1   # every active step raises the level
    tracks = list(others.items())
    span = max([horizon] + [track.steps + 1 for _, track in tracks])
    occupied = np.zeros((span + 1, model.num_points), dtype=bool)
    base = np.zeros((span + 1, fleet.user_rates.shape[-1]))
    swap = np.zeros((span + 1, model.num_points, NUM_ACTIONS), dtype=bool)
    for j, track in tracks:
        for t in range(span + 1):
            occupied[t, track.point_at(t)] = True
            if 1 <= t <= track.steps:   # j acts in the step that ends at t
                base[t] = np.maximum(base[t], fleet.user_rates[j, track.point_at(t)])
                came, went = track.point_at(t - 1), track.point_at(t)
                if came != went:
                    swap[t, went] |= model.next_point[went] == came
    # final_free[t]: no other stands on u's final point at any time from t on
    final_free = np.flip(np.cumsum(np.flip(occupied[:, model.final]))) == 0
    rates = fleet.user_rates[u]
    gain = np.array([fleet.step_s * np.maximum(rates - base[t], 0.0).sum(axis=1)
                     for t in range(span + 1)])   # (span + 1, P)
    reach = [np.array([0])]
    for t in range(horizon):
        active = reach[-1][reach[-1] < done]
        reach.append(np.unique(np.concatenate([after_fly[active], after_land[active],
                                               reach[-1][reach[-1] == done]])))
    nxt = model.next_point
    value: list[np.ndarray] = [np.empty(0)] * (horizon + 1)
    choice: list[np.ndarray] = [np.empty(0)] * (horizon + 1)
    row_of = np.zeros(done + 1, dtype=np.int64)
    for t in range(horizon, -1, -1):
        rows = reach[t]
        table = np.full((len(rows), model.num_points), -np.inf)
        best = np.zeros(table.shape, dtype=np.int8)
        resting = rows == done
        if final_free[t]:
            table[resting, model.final] = 0.0
        moving = np.flatnonzero(~resting) if t < horizon else np.zeros(0, dtype=np.int64)
        if len(moving):
            row_of[reach[t + 1]] = np.arange(len(reach[t + 1]))
            level = rows[moving][:, None, None]
            succ = np.where(model.lands[None], after_land[level], after_fly[level])  # (R, P, 9)
            q = gain[t + 1][nxt][None] + value[t + 1][row_of[succ], nxt[None]]
            q[:, model.off_grid | occupied[t + 1][nxt] | swap[t + 1]] = -np.inf
            q[:, occupied[t]] = -np.inf   # u never stands where another stands
            best[moving] = np.argmax(q, axis=2)
            table[moving] = q.max(axis=2)
        value[t], choice[t] = table, best
    if not np.isfinite(value[0][0, model.start]):
        return None
    actions, point, level, t = [], model.start, 0, 0
    while level != done:
        r = int(np.searchsorted(reach[t], level))
        action = int(choice[t][r, point])
        actions.append(action)
        level = int(after_land[level] if model.lands[point, action] else after_fly[level])
        point = int(nxt[point, action])
        t += 1
    return actions


@dataclass
class PlannedFleet:
    """The planner's fleet mission, the upper bound and the gap between them."""

    result: FleetMissionResult
    upper_bound: float
    order: tuple[int, ...]
    rounds: int

    @property
    def gap(self) -> float:
        """Share of the upper bound the plan leaves: ``1 - data / bound``."""
        return 1.0 - self.result.collected_data / self.upper_bound


def _longest_mission(model: MissionModel) -> int:
    """Most steps a mission that returns can take: its shortest route flown, all else landed."""
    energy = model.energy
    route = int(model.steps_to_final[model.start])
    left = energy.last_spent + energy.flight_units - route * energy.flight_units
    cheapest = min(energy.landed_units, energy.flight_units)
    return route + max(0, left // cheapest)


def upper_bound(fleet: FleetModel, iterations: int = BOUND_ITERATIONS) -> float:
    """A Lagrangian upper bound on the fleet's data (see the module's docstring).

    For prices ``lambda_k >= 0`` per user, ``T * sum_k lambda_k + sum_u OPT_u(lambda)`` bounds
    every joint mission, where ``T`` is the longest possible mission and ``OPT_u`` is UAV
    u's single-UAV optimum when each user pays it only ``(E[R_k] - lambda_k)^+``: at each
    step ``max_u a_u <= lambda + sum_u (a_u - lambda)^+``, and each UAV's part of a joint
    mission is one of its own missions. ``lambda = 0`` gives the sum of the single optima;
    a projected subgradient search lowers it, and the lowest value found is returned.
    """
    longest = max(_longest_mission(m) for m in fleet.models)
    rates = fleet.user_rates                       # (U, P, K)
    scale = float(rates.max()) if rates.size else 0.0
    prices = np.zeros(rates.shape[-1])
    best = np.inf
    for i in range(iterations):
        bound, served = longest * fleet.step_s * prices.sum(), np.zeros(len(prices))
        for u, member in enumerate(fleet.models):
            paid = np.maximum(rates[u] - prices, 0.0)
            plan = solve(member, point_gain=fleet.step_s * paid.sum(axis=1))
            bound += plan.optimal_data
            path = fly(member, plan.best_action).trajectory[1:]
            points = np.array([member.index_of(p) for p in path], dtype=np.int64)
            served += (rates[u][points] > prices).sum(axis=0)
        best = min(best, bound)
        if scale == 0.0:
            break
        step = 0.5 * scale / np.sqrt(i + 1.0)
        prices = np.maximum(prices - step * (longest - served) / longest, 0.0)
    return float(best)


def _fly(fleet: FleetModel, tracks: dict[int, Track]) -> FleetMissionResult:
    """Fly the tracks together (the fleet model checks separation and counts the data)."""
    step = itertools.count()

    def choose(points, spent, active):
        t = next(step)
        return [tracks[u].actions[t] if active[u] else 0 for u in range(fleet.size)]

    return fly_fleet(fleet, choose)


def plan_fleet(fleet: FleetModel) -> PlannedFleet:
    """Prioritised planning, then best responses, over the UAV orders; the best plan found.

    :class:`UserError` when no order finds a mission in which every UAV returns.
    """
    orders = (list(itertools.permutations(range(fleet.size))) if fleet.size <= 3
              else [tuple(range(fleet.size)), tuple(reversed(range(fleet.size)))])
    best: PlannedFleet | None = None
    for order in orders:
        tracks: dict[int, Track] = {}
        for u in order:
            actions = best_response(fleet, u, tracks)
            if actions is None:
                break
            tracks[u] = _track(fleet.models[u], actions)
        if len(tracks) < fleet.size:
            continue
        total = _fly(fleet, tracks).collected_data
        rounds = 0
        while rounds < MAX_ROUNDS:
            rounds += 1
            improved = False
            for u in order:
                others = {j: track for j, track in tracks.items() if j != u}
                actions = best_response(fleet, u, others)
                if actions is None:   # cannot happen: its own track is still feasible
                    continue
                trial = {**tracks, u: _track(fleet.models[u], actions)}
                data = _fly(fleet, trial).collected_data
                if data > total * (1 + 1e-12):
                    tracks, total, improved = trial, data, True
            if not improved:
                break
        result = _fly(fleet, tracks)
        if best is None or result.collected_data > best.result.collected_data:
            best = PlannedFleet(result, 0.0, tuple(order), rounds)
    if best is None:
        raise UserError(f"scenario '{fleet.fleet.name}': the fleet planner found no mission in "
                        "which every UAV reaches its final point")
    best.upper_bound = upper_bound(fleet)
    return best
