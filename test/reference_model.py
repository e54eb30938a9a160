# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""An independent, deliberately naive implementation of docs/model.md for the tests.

Scalar Python with exact fractions for the battery and mpmath for the expectations: no
code is shared with the package, so agreement means both read docs/model.md the same way.
"""

from __future__ import annotations

import functools
import itertools
import math
from fractions import Fraction

import mpmath

MOVES = [(0, 0), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]


def _frac(value) -> Fraction:
    return Fraction(repr(float(value)))


def blocked(uav, user, altitude, box) -> bool:
    """Whether the UAV-user segment meets the closed box, by exact slab clipping in fractions."""
    (x0, x1), (y0, y1), h = box["x_m"], box["y_m"], box["height_m"]
    p = (uav[0], uav[1], altitude)
    q = (user[0], user[1], 0.0)
    lo_t, hi_t = Fraction(0), Fraction(1)
    for a, b, lo, hi in ((p[0], q[0], x0, x1), (p[1], q[1], y0, y1), (p[2], q[2], 0.0, h)):
        a, b, lo, hi = _frac(a), _frac(b), _frac(lo), _frac(hi)
        d = b - a
        if d == 0:
            if a < lo or a > hi:
                return False
            continue
        t0, t1 = (lo - a) / d, (hi - a) / d
        if t0 > t1:
            t0, t1 = t1, t0
        lo_t, hi_t = max(lo_t, t0), min(hi_t, t1)
    return lo_t <= hi_t


def user_rate(sc: dict, uav, user) -> float:
    """E[R_k] for the UAV at grid point ``uav`` (metres)."""
    ch = sc["channel"]
    alpha = ch.get("path_loss_exponent", 2)
    g, height = sc["grid"]["size_m"], sc["uav"]["altitude_m"]
    d_edge = mpmath.sqrt((g / 2) ** 2 + (g / 2) ** 2 + height ** 2)
    pn = mpmath.power(10, mpmath.mpf(ch["cell_edge_snr_db"]) / 10) * d_edge ** alpha
    d = mpmath.sqrt((uav[0] - user[0]) ** 2 + (uav[1] - user[1]) ** 2 + height ** 2)
    beta = 1.0
    for box in sc.get("obstacles", []) or []:
        if blocked(uav, user, height, box):
            beta = ch.get("nlos_factor", 0.01)
    s = pn * d ** (-alpha) * beta
    fading = ch.get("fading", "rayleigh_db")
    if fading == "none":
        return float(mpmath.log(1 + s, 2))
    if fading == "rayleigh":
        return float(mpmath.quad(lambda f: mpmath.log(1 + s * f, 2) * mpmath.exp(-f),
                                 [0, 1, 10, mpmath.inf]))
    sigma = mpmath.mpf(ch.get("rayleigh_sigma", 1))
    return float(mpmath.quad(
        lambda x: mpmath.log(1 + s * mpmath.power(10, x / 10), 2) * x / sigma ** 2
        * mpmath.exp(-x * x / (2 * sigma ** 2)), [0, sigma, 3 * sigma, 8 * sigma, mpmath.inf]))


class Reference:
    """The mission of docs/model.md on a small grid, by memoized search over every mission."""

    def __init__(self, sc: dict):
        self.sc = sc
        u = sc["uav"]
        self.cell = sc["grid"]["cell_m"]
        self.n = int(round(sc["grid"]["size_m"] / self.cell)) + 1
        dt = _frac(self.cell) / _frac(u["speed_mps"])
        self.dt = float(dt)
        self.e_fly = (_frac(u["flight_power_w"]) + _frac(u["comm_power_w"])) * dt
        self.e_land = _frac(u["comm_power_w"]) * dt
        self.battery = _frac(u["battery_wh"]) * 3600
        self.start = tuple(int(round(v / self.cell)) for v in u["start_m"])
        self.final = tuple(int(round(v / self.cell)) for v in u["final_m"])
        self.spots = {tuple(int(round(v / self.cell)) for v in p)
                      for p in sc.get("landing_spots_m", []) or []}
        self.rate = {}
        for i, j in itertools.product(range(self.n), repeat=2):
            self.rate[(i, j)] = sum(user_rate(sc, (i * self.cell, j * self.cell), user)
                                    for user in sc["users_m"])

    def step(self, pos, battery, action):
        """One step of docs/model.md; returns (new position, new battery)."""
        dx, dy = MOVES[action]
        nxt = (pos[0] + dx, pos[1] + dy)
        if not (0 <= nxt[0] < self.n and 0 <= nxt[1] < self.n):
            nxt = pos
        cost = self.e_land if action == 0 and pos in self.spots else self.e_fly
        return nxt, battery - cost

    def best(self) -> float:
        """The optimum over missions ending at final (``-inf`` if none)."""
        @functools.lru_cache(maxsize=None)
        def value(pos, battery):
            if battery < self.e_fly:
                return 0.0 if pos == self.final else -math.inf
            best = -math.inf
            for action in range(9):
                dx, dy = MOVES[action]
                if not (0 <= pos[0] + dx < self.n and 0 <= pos[1] + dy < self.n):
                    continue
                nxt, left = self.step(pos, battery, action)
                best = max(best, self.dt * self.rate[nxt] + value(nxt, left))
            return best
        return value(self.start, self.battery)

    def exhaustive(self) -> float:
        """The optimum by enumerating every action sequence (tiny missions only)."""
        best = -math.inf
        stack = [(self.start, self.battery, 0.0)]
        while stack:
            pos, battery, total = stack.pop()
            if battery < self.e_fly:
                if pos == self.final:
                    best = max(best, total)
                continue
            for action in range(9):
                nxt, left = self.step(pos, battery, action)
                stack.append((nxt, left, total + self.dt * self.rate[nxt]))
        return best
