# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The mission rules of docs/model.md: grid, the nine actions, exact battery accounting, shield.

This module is the one place the dynamics live. The Gymnasium env, the batched env, the
optimal planner, the trainer and the ROS simulator all step missions through
:class:`MissionModel`, vectorized over any number of missions.

Battery is tracked exactly as an integer count of *spent units*: with ``E_fly`` the energy
of a flying step and ``E_land`` that of a landed one, ``unit_j`` is their greatest common
divisor (as exact rationals of the scenario's decimal values), so a flying step spends
``flight_units`` and a landed step ``landed_units``. The mission is over once fewer than
``flight_units`` remain, i.e. when ``spent > last_spent``; no floating-point drift can flip it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from uav_ls_rl.channel import RateMaps
from uav_ls_rl.grid import point_index
from uav_ls_rl.units import wh_to_j

if TYPE_CHECKING:   # annotations only: the scenario module imports this one's users
    from uav_ls_rl.scenario import Scenario

#: Grid offsets of the nine actions, in the order of docs/model.md.
ACTION_OFFSETS = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [-1, 1],
                           [-1, 0], [-1, -1], [0, -1], [1, -1]], dtype=np.int64)
ACTION_NAMES = ("stay", "+x", "+x+y", "+y", "-x+y", "-x", "-x-y", "-y", "+x-y")
STAY = 0
NUM_ACTIONS = 9


def _exact(value: float) -> Fraction:
    """Return the decimal a scenario file wrote (``12.5`` is 25/2, ``0.1`` is 1/10)."""
    return Fraction(repr(float(value)))


def _gcd(a: Fraction, b: Fraction) -> Fraction:
    return Fraction(math.gcd(a.numerator * b.denominator, b.numerator * a.denominator),
                    a.denominator * b.denominator)


@dataclass(frozen=True)
class Energy:
    """Exact energy accounting for one scenario, in integer units of ``unit_j`` joules."""

    unit_j: Fraction
    flight_units: int   # a flying step: (p_f + p_c) dt
    landed_units: int   # a landed step: p_c dt
    battery_units: Fraction  # b_max in units (need not be whole)
    last_spent: int     # largest spent count after which another step may start

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "Energy":
        """Build from the scenario's powers, step time and battery."""
        dt = _exact(scenario.cell_m) / _exact(scenario.speed_mps)
        flight_j = (_exact(scenario.flight_power_w) + _exact(scenario.comm_power_w)) * dt
        landed_j = _exact(scenario.comm_power_w) * dt
        unit = _gcd(flight_j, landed_j)
        battery = wh_to_j(_exact(scenario.battery_wh)) / unit
        if battery > 2 ** 40:
            raise ValueError("battery and step energies share no unit coarse enough to count in")
        flight_units = int(flight_j / unit)
        last_spent = math.floor(battery) - flight_units
        return cls(unit, flight_units, int(landed_j / unit), battery, last_spent)

    @property
    def flight_step_j(self) -> float:
        """Energy of a flying (or hovering) step in joules."""
        return float(self.flight_units * self.unit_j)

    @property
    def battery_j(self) -> float:
        """Full battery in joules."""
        return float(self.battery_units * self.unit_j)

    def remaining_j(self, spent: np.ndarray) -> np.ndarray:
        """Battery left in joules after ``spent`` units (for observations and display)."""
        return (float(self.battery_units) - np.asarray(spent, dtype=float)) * float(self.unit_j)

    def spent_from_remaining_j(self, battery_j: np.ndarray) -> np.ndarray:
        """Spent units for a reported battery level (rounded towards *less* battery left).

        Exact for levels this model produced; conservative for a real autopilot's reading.
        """
        spent = np.ceil(float(self.battery_units) - np.asarray(battery_j, dtype=float)
                        / float(self.unit_j) - 1e-6)
        return np.maximum(spent, 0).astype(np.int64)

    def exhausted(self, spent: np.ndarray) -> np.ndarray:
        """The end of a mission (docs/model.md): the battery is below one flying step's energy."""
        return np.asarray(spent) > self.last_spent

    def flying_steps_left(self, spent: np.ndarray) -> np.ndarray:
        """How many more flying steps can be started (0 when exhausted)."""
        return np.maximum((self.last_spent - np.asarray(spent)) // self.flight_units + 1, 0)

    def spare_units(self, spent: np.ndarray) -> np.ndarray:
        """Units that can still be spent before :meth:`flying_steps_left` drops by one.

        Resting costs no flying step until these are used up: the battery's phase, which a
        plan's moment to leave a landing spot depends on (0 when exhausted).
        """
        left = self.last_spent - np.asarray(spent)
        return np.where(left >= 0, np.mod(left, self.flight_units), 0)


def draw_allowed(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One action per row of ``mask`` ``(N, A)``, drawn uniformly among those it allows."""
    return (rng.random(mask.shape) * mask).argmax(axis=1)


class MissionModel:
    """Grid, dynamics, energy, channel tables and shield of one scenario.

    Positions are flat grid indices ``iy * n + ix``; the battery is the integer ``spent``
    count of :class:`Energy`. All methods take and return arrays over missions.
    """

    def __init__(self, scenario: Scenario):
        """Precompute every table of the scenario."""
        self.scenario = scenario
        self.n = n = scenario.grid_points
        self.num_points = n * n
        self.step_s = scenario.step_s
        iy, ix = np.divmod(np.arange(n * n), n)
        self.grid_ix = ix
        self.grid_iy = iy
        self.points_m = np.stack([ix, iy], axis=1) * scenario.cell_m
        self.start = self.index_of(scenario.start_m)
        self.final = self.index_of(scenario.final_m)
        self.is_landing_spot = np.zeros(n * n, dtype=bool)
        for spot in scenario.landing_spots_m:
            self.is_landing_spot[self.index_of(spot)] = True

        tx = ix[:, None] + ACTION_OFFSETS[None, :, 0]
        ty = iy[:, None] + ACTION_OFFSETS[None, :, 1]
        self.off_grid = (tx < 0) | (tx >= n) | (ty < 0) | (ty >= n)   # (P, 9)
        stay_put = np.repeat(np.arange(n * n)[:, None], NUM_ACTIONS, axis=1)
        self.next_point = np.where(self.off_grid, stay_put, ty * n + tx)
        self.lands = np.zeros((n * n, NUM_ACTIONS), dtype=bool)
        self.lands[:, STAY] = self.is_landing_spot

        self.energy = Energy.from_scenario(scenario)
        self.step_cost = np.where(self.lands, self.energy.landed_units,
                                  self.energy.flight_units).astype(np.int64)
        self.steps_to_final = self.chebyshev(np.arange(n * n), self.final)
        self.rates = RateMaps.build(scenario, self.points_m)
        for table in (self.off_grid, self.next_point, self.lands, self.step_cost,
                      self.steps_to_final, self.is_landing_spot, self.points_m):
            table.setflags(write=False)

    def chebyshev(self, point: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Flying steps from ``point`` to ``target`` (Chebyshev distance in cells), broadcast."""
        ix, iy = self.grid_ix, self.grid_iy
        return np.maximum(np.abs(ix[point] - ix[target]), np.abs(iy[point] - iy[target]))

    def grid_xy(self) -> np.ndarray:
        """Each point's position in cells, ``(num_points, 2)``, as the encodings see it."""
        return np.stack([self.grid_ix, self.grid_iy], axis=1).astype(float)

    def index_of(self, point_m) -> int:
        """Flat index of a grid point given in metres."""
        return point_index(point_m, self.scenario.cell_m, self.n)

    def step(self, point: np.ndarray, spent: np.ndarray, action: np.ndarray):
        """Apply actions; returns ``(next_point, next_spent, landed, off_grid)``.

        An off-grid move keeps the UAV in place and costs a flying step. Callers must not
        step a mission that is already :meth:`Energy.exhausted`.
        """
        point = np.asarray(point)
        action = np.asarray(action)
        return (self.next_point[point, action], np.asarray(spent) + self.step_cost[point, action],
                self.lands[point, action], self.off_grid[point, action])

    def can_return(self, point: np.ndarray, spent: np.ndarray,
                   steps: np.ndarray | None = None) -> np.ndarray:
        """Whether a mission in this state can still end at ``final_m``.

        It must start the last of ``D`` (Chebyshev distance) flying steps before the battery
        runs out; once at the final point it hovers there until the end. ``steps``: ``D``
        of each ``point`` where the route is longer (around a fleet's done UAVs).
        """
        dist = self.steps_to_final[np.asarray(point)] if steps is None else np.asarray(steps)
        spent = np.asarray(spent)
        return (dist == 0) | (spent + (dist - 1) * self.energy.flight_units
                              <= self.energy.last_spent)

    def safe_actions(self, point: np.ndarray, spent: np.ndarray) -> np.ndarray:
        """Apply the battery shield: mask ``(..., 9)`` of actions that keep final reachable."""
        point = np.asarray(point)[..., None]
        spent = np.asarray(spent)[..., None]
        return self.can_return(self.next_point[point, np.arange(NUM_ACTIONS)],
                               spent + self.step_cost[point, np.arange(NUM_ACTIONS)])

    def nearer(self, point: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Mask ``(N, 9)`` of the actions that bring ``point`` one step nearer ``target``.

        Each is the first step of a shortest route (Chebyshev distance); at ``target`` none.
        """
        point, target = np.asarray(point), np.asarray(target)
        now = self.chebyshev(point, target)
        then = self.chebyshev(self.next_point[point], target[:, None])
        return then == now[:, None] - 1

    def shield_mask(self, point: np.ndarray, spent: np.ndarray) -> np.ndarray:
        """The shield as every shielded chooser applies it: the one home of its fallback.

        The safe actions of :meth:`safe_actions`; where none is safe (the state is already
        beyond return), all nine, so that the chooser falls back to plain greedy.
        """
        safe = self.safe_actions(point, spent)
        return safe | ~safe.any(axis=-1, keepdims=True)

    def collected(self, point: np.ndarray) -> np.ndarray:
        """Return the expected data of a step that ends at ``point``: ``dt * sum_k E[R_k]``."""
        return self.step_s * self.rates.expected_sum_rate[np.asarray(point)]


@dataclass(frozen=True)
class UavState:
    """One UAV state as ROS carries it on ``/uav/state`` (simulated or from a real vehicle)."""

    x_m: float
    y_m: float
    battery_wh: float
    landed: bool
    ls_available: bool
    done: bool
    step: int = 0   # the mission's state number: 0 the initial state, then one per step


@dataclass
class MissionResult:
    """One flown mission: what ``optimal`` and ``evaluate`` print."""

    collected_data: float          # bit/Hz, sum over steps of dt * sum_k R_k
    trajectory: list[list[float]]  # [x_m, y_m] from the start, one more than steps
    actions: list[int]
    landed: list[bool]             # per step: a landed stay
    returned: bool                 # ended at final_m

    @property
    def steps(self) -> int:
        """Number of steps flown or rested."""
        return len(self.actions)

    @property
    def landed_steps(self) -> int:
        """Number of steps spent landed."""
        return int(sum(self.landed))

    def ratio_to(self, optimal_data: float) -> float:
        """Collected data as a share of the optimum; 0 for a mission that did not return.

        The one rule for reporting a mission against the optimum: a failed mission never
        counts as a share above 0, whatever it collected on the way.
        """
        if not self.returned or not optimal_data > 0:
            return 0.0
        return self.collected_data / optimal_data

    def to_json(self) -> dict:
        """Return the JSON object of the command-line tools."""
        return {"collected_data": self.collected_data, "trajectory": self.trajectory,
                "actions": self.actions, "landed_steps": self.landed_steps,
                "steps": self.steps, "returned": self.returned}


def fly(model: MissionModel, choose_action, max_steps: int | None = None,
        observe=None) -> MissionResult:
    """Fly one mission from the start with expected rates until the battery is exhausted.

    ``choose_action(point, spent) -> int`` is the policy (a DP table, a Q-net, ...);
    ``observe(point, spent, action, next_point, next_spent)``, if given, is called after
    every step, before the next decision.
    """
    point, spent = model.start, 0
    trajectory = [model.points_m[point].tolist()]
    actions: list[int] = []
    landed: list[bool] = []
    total = 0.0
    limit = max_steps if max_steps is not None else model.energy.last_spent + 1
    while not model.energy.exhausted(spent) and len(actions) < limit:
        action = int(choose_action(point, spent))
        nxt, nxt_spent, did_land, _ = model.step(point, spent, action)
        nxt, nxt_spent = int(nxt), int(nxt_spent)
        if observe is not None:
            observe(point, spent, action, nxt, nxt_spent)
        point, spent = nxt, nxt_spent
        total += float(model.collected(point))
        trajectory.append(model.points_m[point].tolist())
        actions.append(action)
        landed.append(bool(did_land))
    return MissionResult(total, trajectory, actions, landed, point == model.final)
