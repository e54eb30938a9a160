# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The air-to-ground channel of docs/model.md: path loss, shadowing by boxes, fading, rates.

Everything is vectorized over UAV positions and users. :class:`RateMaps` precomputes the
per-grid-point quantities once per scenario so that simulation steps are table look-ups.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.special import exp1

if TYPE_CHECKING:   # annotations only: the scenario module imports this one's users
    from uav_ls_rl.scenario import Scenario


_DB_TO_LN = math.log(10.0) / 10.0  # 10^(X/10) = exp(_DB_TO_LN * X)
_QUADRATURE_BLOCK = 4_000_000      # (SNR, node) pairs evaluated at once


def noise_scaled_power(scenario: Scenario) -> float:
    """``P/N`` calibrated so that the cell-edge SNR without fading is ``cell_edge_snr_db``.

    The cell edge is the UAV at the centre of the area and a user in a corner.
    """
    half = scenario.size_m / 2.0
    d_edge = math.sqrt(half * half + half * half + scenario.altitude_m ** 2)
    return 10.0 ** (scenario.cell_edge_snr_db / 10.0) * d_edge ** scenario.path_loss_exponent


def shadowed(uav_xy: np.ndarray, altitude_m: float, users_xy: np.ndarray,
             obstacles) -> np.ndarray:
    """Whether the segment UAV ``(x, y, H)`` -> user ``(a, b, 0)`` meets any box (touching counts).

    Slab test on closed intervals. Returns a bool array of shape ``(len(uav_xy), len(users_xy))``.
    """
    uav_xy = np.asarray(uav_xy, dtype=float).reshape(-1, 2)
    users_xy = np.asarray(users_xy, dtype=float).reshape(-1, 2)
    if not obstacles or len(uav_xy) * len(users_xy) == 0:
        return np.zeros((len(uav_xy), len(users_xy)), dtype=bool)
    lo = np.array([[o.x_m[0], o.y_m[0], 0.0] for o in obstacles])  # (M, 3)
    hi = np.array([[o.x_m[1], o.y_m[1], o.height_m] for o in obstacles])
    return shadowed_by_each(uav_xy, altitude_m, users_xy, lo, hi).any(axis=-1)


def shadowed_by_each(uav_xy: np.ndarray, altitude_m: float, users_xy: np.ndarray,
                     lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """:func:`shadowed` per box, boxes given by corners ``lo``/``hi`` ``(M, 3)``: ``(N, K, M)``."""
    uav_xy = np.asarray(uav_xy, dtype=float).reshape(-1, 2)
    users_xy = np.asarray(users_xy, dtype=float).reshape(-1, 2)
    p0 = np.concatenate([uav_xy, np.full((len(uav_xy), 1), altitude_m)], axis=1)
    p1 = np.concatenate([users_xy, np.zeros((len(users_xy), 1))], axis=1)
    start = p0[:, None, None, :]                      # (N, 1, 1, 3)
    delta = (p1[None, :, :] - p0[:, None, :])[:, :, None, :]  # (N, K, 1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo = (lo - start) / delta
        t_hi = (hi - start) / delta
    parallel = delta == 0.0
    inside = (start >= lo) & (start <= hi)
    t_near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t_lo, t_hi))
    t_far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t_lo, t_hi))
    enter = np.maximum(t_near.max(axis=-1), 0.0)   # (N, K, M)
    leave = np.minimum(t_far.min(axis=-1), 1.0)
    return enter <= leave


def mean_snr(scenario: Scenario, uav_xy: np.ndarray) -> np.ndarray:
    """``(P/N) d_k^-alpha beta_k`` for each UAV position and user: the SNR before fading."""
    uav_xy = np.asarray(uav_xy, dtype=float).reshape(-1, 2)
    users = np.asarray(scenario.users_m, dtype=float).reshape(-1, 2)
    diff = uav_xy[:, None, :] - users[None, :, :]
    dist_sq = (diff ** 2).sum(axis=-1) + scenario.altitude_m ** 2
    path_gain = dist_sq ** (-scenario.path_loss_exponent / 2.0)
    beta = np.where(shadowed(uav_xy, scenario.altitude_m, users, scenario.obstacles),
                    scenario.nlos_factor, 1.0)
    return noise_scaled_power(scenario) * path_gain * beta


def _scaled_exp1(z: np.ndarray) -> np.ndarray:
    """``e^z E1(z)`` without overflow (asymptotic series where ``e^z`` would overflow)."""
    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    small = z <= 500.0
    out[small] = np.exp(z[small]) * exp1(z[small])
    large = z[~small]
    term = 1.0 / large
    total = term.copy()
    for k in range(1, 10):
        term = -term * k / large
        total += term
    out[~small] = total
    return out


def _rayleigh_db_panels(sigma: float) -> tuple[float, int]:
    """Cut-off ``T`` and panel count of the ``rayleigh_db`` quadrature (12 nodes a panel)."""
    growth = _DB_TO_LN * sigma
    t_max = growth + 12.0
    width = min(0.5, 0.5 * math.pi / growth)
    return t_max, int(math.ceil(t_max / width))


def rayleigh_db_node_count(sigma: float) -> int:
    """How many nodes :func:`_rayleigh_db_nodes` uses, without building them."""
    return 12 * _rayleigh_db_panels(sigma)[1]


def _rayleigh_db_nodes(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature nodes ``x`` and weights for ``E[h(X)]``, ``X ~ Rayleigh(sigma)``.

    Composite Gauss-Legendre in ``t = X / sigma`` on ``[0, T]``; the cut-off lies past the
    peak of ``t e^{-t^2/2} e^{c sigma t}`` so the tail is below 1e-20 of the integral,
    and panels stay short against the nearest complex singularity of ``log2(1 + S 10^{x/10})``.
    """
    t_max, panels = _rayleigh_db_panels(sigma)
    gx, gw = np.polynomial.legendre.leggauss(12)
    edges = np.linspace(0.0, t_max, panels + 1)
    half = (edges[1:] - edges[:-1])[:, None] / 2.0
    mid = (edges[1:] + edges[:-1])[:, None] / 2.0
    t = (mid + half * gx).ravel()
    w = (half * gw).ravel() * t * np.exp(-t * t / 2.0)
    return sigma * t, w


def expected_rate(snr: np.ndarray, fading: str, rayleigh_sigma: float = 1.0) -> np.ndarray:
    """Exact ``E[log2(1 + snr * F)]`` over the fading ``F`` (relative error below 1e-9)."""
    snr = np.asarray(snr, dtype=float)
    if fading == "none":
        return np.log2(1.0 + snr)
    out = np.zeros_like(snr)
    positive = snr > 0.0
    s = snr[positive]
    if fading == "rayleigh":
        out[positive] = math.log2(math.e) * _scaled_exp1(1.0 / s)
    elif fading == "rayleigh_db":
        x, w = _rayleigh_db_nodes(rayleigh_sigma)
        gain = np.exp(_DB_TO_LN * x)
        rows = max(1, _QUADRATURE_BLOCK // len(gain))   # bounded memory per block
        values = np.empty_like(s)
        for i in range(0, len(s), rows):
            values[i:i + rows] = np.log2(1.0 + s[i:i + rows, None] * gain[None, :]) @ w
        out[positive] = values
    else:
        raise ValueError(f"unknown fading model {fading!r}")
    return out


def sample_fading(rng: np.random.Generator, shape, fading: str,
                  rayleigh_sigma: float = 1.0) -> np.ndarray:
    """Draw the power gain ``F`` of docs/model.md for each entry of ``shape``."""
    if fading == "rayleigh_db":
        return np.exp(_DB_TO_LN * rng.rayleigh(rayleigh_sigma, size=shape))
    if fading == "rayleigh":
        return rng.exponential(1.0, size=shape)
    if fading == "none":
        return np.ones(shape)
    raise ValueError(f"unknown fading model {fading!r}")


@dataclass(frozen=True)
class RateMaps:
    """Per-grid-point channel tables for one scenario (flat index ``iy * n + ix``).

    ``snr``: mean SNR per point and user, ``(n*n, K)``; ``blocked``: NLOS per point and user;
    ``expected_rates``: ``E[R_k]``; ``expected_sum_rate``: their sum, ``(n*n,)``.
    """

    snr: np.ndarray
    blocked: np.ndarray
    expected_rates: np.ndarray
    expected_sum_rate: np.ndarray
    fading: str
    rayleigh_sigma: float

    @classmethod
    def build(cls, scenario: Scenario, points_xy: np.ndarray) -> "RateMaps":
        """Compute the tables for the given grid points."""
        snr = mean_snr(scenario, points_xy)
        users = np.asarray(scenario.users_m, dtype=float).reshape(-1, 2)
        blocked = shadowed(points_xy, scenario.altitude_m, users, scenario.obstacles)
        rates = expected_rate(snr, scenario.fading, scenario.rayleigh_sigma)
        for array in (snr, blocked, rates):
            array.setflags(write=False)
        total = rates.sum(axis=1)
        total.setflags(write=False)
        return cls(snr, blocked, rates, total, scenario.fading, scenario.rayleigh_sigma)

    def sample_rates(self, rng: np.random.Generator, point_idx: np.ndarray) -> np.ndarray:
        """Per-user rates under freshly drawn fading at the given points, ``(len, K)``."""
        snr = self.snr[np.asarray(point_idx)]
        gain = sample_fading(rng, snr.shape, self.fading, self.rayleigh_sigma)
        return np.log2(1.0 + snr * gain)
