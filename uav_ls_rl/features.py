# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The ``fourier`` observation encoding: an input that generalises across neighbouring cells.

The one-hot grid position gives every cell its own weights, so nothing learned in one cell
helps the next, and the input grows with the square of the grid. This encoding describes a
state by quantities that are the same on a coarse and a fine grid of one area:

- the position as fractions of the area side, and their Fourier features
  ``sin(pi k u), cos(pi k u)`` for ``k = 1 .. FOURIER_FREQUENCIES`` on each axis;
- the offset to ``final_m`` and to the nearest landing spot (Chebyshev) and the Chebyshev
  distances to both, in area sides, so that "fly to the spot, rest there" reads the same
  on every grid;
- the battery left as a fraction of the full battery, the flying steps left in area sides
  and the *slack* (flying steps left minus steps to ``final_m``, in area sides: the margin
  the battery shield works with);
- the landing-spot flag.

Because nothing in it counts cells, a network trained on a coarse grid of a scenario can be
flown, and trained further, on the fine grid of the same scenario (:mod:`uav_ls_rl.curriculum`).
The trainer's torch form is :class:`uav_ls_rl.torch_encoding.TorchFeatures`.
"""

from __future__ import annotations

import weakref

import numpy as np

from uav_ls_rl.mission import MissionModel

#: Frequencies per axis of the position's Fourier features.
FOURIER_FREQUENCIES = 8
#: Columns that depend on the grid point only (the per-point table).
STATIC_SIZE = 2 + 4 * FOURIER_FREQUENCIES + 7
#: Columns that depend on the battery as well.
DYNAMIC_SIZE = 3
SIZE = STATIC_SIZE + DYNAMIC_SIZE


_TABLES: "weakref.WeakKeyDictionary[MissionModel, np.ndarray]" = weakref.WeakKeyDictionary()


def static_table(model: MissionModel) -> np.ndarray:
    """Per-grid-point columns ``(num_points, STATIC_SIZE)``: position, Fourier, offsets, flag.

    Built once per model (greedy missions encode one state at a time).
    """
    table = _TABLES.get(model)
    if table is None:
        table = _TABLES[model] = _build_table(model)
        table.setflags(write=False)
    return table


def _build_table(model: MissionModel) -> np.ndarray:
    cells = max(model.n - 1, 1)
    grid = model.grid_xy()
    u = grid / cells                                                        # (P, 2) in [0, 1]
    k = np.arange(1, FOURIER_FREQUENCIES + 1)
    angle = np.pi * u[:, :, None] * k[None, None, :]                       # (P, 2, K)
    fourier = np.concatenate([np.sin(angle), np.cos(angle)], axis=2).reshape(len(u), -1)
    to_final = (grid[model.final] - grid) / cells
    spots = np.flatnonzero(model.is_landing_spot)
    if len(spots):
        offsets = grid[spots][None, :, :] - grid[:, None, :]               # (P, S, 2)
        chebyshev = np.abs(offsets).max(axis=2)
        nearest = chebyshev.argmin(axis=1)
        to_spot = offsets[np.arange(len(grid)), nearest] / cells
        spot_distance = chebyshev.min(axis=1) / cells
    else:
        to_spot = np.zeros_like(to_final)
        spot_distance = np.full(len(grid), 2.0)
    flag = model.is_landing_spot.astype(float)
    return np.column_stack([u, fourier, to_final, np.abs(to_final).max(axis=1), to_spot,
                            spot_distance, flag]).astype(np.float32)


def dynamic_columns(model: MissionModel, point: np.ndarray, spent: np.ndarray) -> np.ndarray:
    """Battery columns ``(N, DYNAMIC_SIZE)``: fraction left, flying steps left, slack."""
    cells = max(model.n - 1, 1)
    spent = np.asarray(spent)
    energy = model.energy
    battery = np.clip(energy.remaining_j(spent) / energy.battery_j, 0.0, 1.0)
    flying = energy.flying_steps_left(spent)
    slack = flying - model.steps_to_final[np.asarray(point)]
    return np.column_stack([battery, flying / cells, slack / cells]).astype(np.float32)


def encode(model: MissionModel, point: np.ndarray, spent: np.ndarray) -> np.ndarray:
    """The ``fourier`` observations ``(N, SIZE)`` of missions at ``point`` with ``spent``."""
    point = np.atleast_1d(np.asarray(point))
    spent = np.atleast_1d(np.asarray(spent))
    return np.concatenate([static_table(model)[point], dynamic_columns(model, point, spent)],
                          axis=1)
