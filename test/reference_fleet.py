# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""An independent, deliberately naive implementation of the fleet model for the tests.

Scalar Python over every joint action, exact fractions for each battery, and the per-user
expected rates of :mod:`reference_model` (mpmath), evaluated at each UAV's own altitude.
Nothing is shared with the package.
"""

from __future__ import annotations

import functools
import itertools
import math
from fractions import Fraction

from reference_model import MOVES, user_rate


def _frac(value) -> Fraction:
    return Fraction(repr(float(value)))


class FleetReference:
    """The joint optimum of a fleet scenario dictionary (``uavs:``), by memoized search."""

    def __init__(self, sc: dict):
        self.cell = sc["grid"]["cell_m"]
        self.n = int(round(sc["grid"]["size_m"] / self.cell)) + 1
        self.uavs = sc["uavs"]
        self.dt = _frac(self.cell) / _frac(self.uavs[0]["speed_mps"])
        self.spots = {self._cell_of(p) for p in sc.get("landing_spots_m", []) or []}
        self.e_fly = [(_frac(u["flight_power_w"]) + _frac(u["comm_power_w"])) * self.dt
                      for u in self.uavs]
        self.e_land = [_frac(u["comm_power_w"]) * self.dt for u in self.uavs]
        self.battery = tuple(_frac(u["battery_wh"]) * 3600 for u in self.uavs)
        self.starts = tuple(self._cell_of(u["start_m"]) for u in self.uavs)
        self.finals = tuple(self._cell_of(u["final_m"]) for u in self.uavs)
        # rates[u][(i, j)] = [E[R_k] for each user], the UAV at its own altitude
        self.rates = []
        for u in self.uavs:
            view = dict(sc, uav=u)
            self.rates.append({(i, j): [user_rate(view, (i * self.cell, j * self.cell), user)
                                        for user in sc["users_m"]]
                               for i, j in itertools.product(range(self.n), repeat=2)})
        self.users = len(sc["users_m"])

    def _cell_of(self, point):
        return tuple(int(round(v / self.cell)) for v in point)

    def _done(self, u, battery) -> bool:
        return battery < self.e_fly[u]

    def gain(self, positions, active) -> float:
        """Return dt times the sum over users of the best active UAV's expected rate."""
        total = 0.0
        for k in range(self.users):
            rates = [self.rates[u][positions[u]][k] for u in range(len(positions)) if active[u]]
            if rates:
                total += max(rates)
        return float(self.dt) * total

    def best(self) -> float:
        """The optimum over joint missions in which every UAV ends at its final point."""
        size = len(self.uavs)

        @functools.lru_cache(maxsize=None)
        def value(positions, batteries):
            active = [not self._done(u, batteries[u]) for u in range(size)]
            if not any(active):
                return 0.0 if positions == self.finals else -math.inf
            best = -math.inf
            choices = [range(9) if active[u] else [None] for u in range(size)]
            for joint in itertools.product(*choices):
                after, left, legal = [], [], True
                for u, action in enumerate(joint):
                    pos = positions[u]
                    if action is None:
                        after.append(pos)
                        left.append(batteries[u])
                        continue
                    dx, dy = MOVES[action]
                    nxt = (pos[0] + dx, pos[1] + dy)
                    if not (0 <= nxt[0] < self.n and 0 <= nxt[1] < self.n):
                        legal = False
                        break
                    landed = action == 0 and pos in self.spots
                    after.append(nxt)
                    left.append(batteries[u] - (self.e_land[u] if landed else self.e_fly[u]))
                if not legal or len(set(after)) < size:
                    continue
                if any(after[a] == positions[b] and after[b] == positions[a]
                       for a in range(size) for b in range(a + 1, size)):
                    continue
                after_t = tuple(after)
                best = max(best, self.gain(after_t, active) + value(after_t, tuple(left)))
            return best

        return value(self.starts, self.battery)
