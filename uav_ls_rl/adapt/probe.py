# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Whether a detour to measure a place is worth it within a mission (value of information).

A plan on the believed map stays at the best place it *knows*; a place it has not measured
may be better, and going there tells. Going there first is worth it when what the UAV can
expect to collect (the detour, then the best plan once the place's rate is known) beats the
best plan without knowing, on the same map. The place's rate is unknown as the belief says:
log-normal around the map with the posterior deviation, integrated by three-point
Gauss-Hermite quadrature, each point the exact optimum (:func:`uav_ls_rl.planner.solve`) of
the map with that rate at the place. The detour flies inside the shield: a probe whose
every branch cannot end at ``final_m`` is not taken.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_ls_rl.adapt.belief import model_with_rates
from uav_ls_rl.mission import NUM_ACTIONS, MissionModel
from uav_ls_rl.planner import OptimalPlan, solve

#: Gauss-Hermite nodes and weights for a standard normal (three points, exact to degree 5).
_NODES = np.array([-np.sqrt(3.0), 0.0, np.sqrt(3.0)])
_WEIGHTS = np.array([1.0, 4.0, 1.0]) / 6.0


def path_to(model: MissionModel, point: int, spent: int, target: int,
            rates: np.ndarray) -> list[int] | None:
    """Points flown from ``point`` to ``target`` by the fewest steps, inside the shield.

    Among the moves that shorten the (Chebyshev) distance, the one to the higher believed
    rate. None if the shield forbids a step of it.
    """
    path = []
    while point != target:
        nxt = model.next_point[point, 1:]
        closer = (model.shield_mask(point, spent)
                  & model.nearer(np.array([point]), np.array([target]))[0])[1:]
        if not closer.any():
            return None
        action = 1 + int(np.argmax(np.where(closer, rates[nxt], -np.inf)))
        point, spent = int(model.next_point[point, action]), spent + int(
            model.step_cost[point, action])
        path.append(point)
    return path


@dataclass(frozen=True)
class Probe:
    """A detour to measure ``target``, and what it is expected to be worth (bit/Hz)."""

    target: int
    path: list[int]
    gain: float        # expected data with the detour less the best plan's without
    worst: float       # the same if the place disappoints (the lowest quadrature point)


def best_probe(nominal: MissionModel, rates: np.ndarray, log_sd: np.ndarray,
               plan: OptimalPlan, point: int, spent: int,
               candidates: np.ndarray, margin: float, risk: float) -> Probe | None:
    """The candidate whose detour is worth most in state ``(point, spent)``, if any is.

    ``rates``: the believed map the comparison is made on, ``log_sd`` its posterior
    deviation in log; ``plan``: its exact optimum (the value without knowing). A detour is
    worth it if it is expected to add ``margin`` of the plan's data from here, losing at
    most ``risk`` of it if the place disappoints.
    """
    level = np.searchsorted(plan.levels, spent)
    without = float(plan.value[level, point])
    if not np.isfinite(without):
        return None
    best = None
    for target in (int(c) for c in candidates):
        if target == point or log_sd[target] <= 0:
            continue
        path = path_to(nominal, point, spent, target, rates)
        if not path:
            continue
        arrive = spent + nominal.energy.flight_units * len(path)
        on_way = float(nominal.step_s * rates[path[:-1]].sum())
        expected, branches = 0.0, []
        for node, weight in zip(_NODES, _WEIGHTS):
            if node == 0.0:
                branch = plan
            else:
                changed = rates.copy()
                changed[target] = rates[target] * np.exp(node * log_sd[target])
                branch = solve(model_with_rates(nominal, changed))
            value = float(branch.value[np.searchsorted(branch.levels, arrive), target])
            # The step onto the target collects the rate of the branch.
            branches.append(value + nominal.step_s * rates[target] * np.exp(
                node * log_sd[target]))
            expected += weight * branches[-1]
        gain, worst = on_way + expected - without, on_way + branches[0] - without
        if (np.isfinite(gain) and gain > margin * without and -worst <= risk * without
                and (best is None or gain > best.gain)):
            best = Probe(target, path, gain, worst)
    return best


class ProbePlan:
    """Fly the probe's path from ``point``, then ``then`` (a plan's ``best_action``)."""

    def __init__(self, model: MissionModel, point: int, probe: Probe, then: OptimalPlan):
        self.model, self.probe, self.then = model, probe, then
        self.next_of = dict(zip([point] + probe.path[:-1], probe.path))

    def best_action(self, point: int, spent: int) -> int:
        """The move to the next point of the path while on it, else the plan's action."""
        nxt = self.next_of.get(point)
        if nxt is not None:
            for action in range(1, NUM_ACTIONS):
                if self.model.next_point[point, action] == nxt:
                    return action
        return self.then.best_action(point, spent)


__all__ = ["Probe", "ProbePlan", "best_probe", "path_to"]
