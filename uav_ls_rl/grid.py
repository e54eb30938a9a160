# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Positions and grid points: the one home of "a position maps to grid point round(x / cell)".

The grid of a scenario has its points at multiples of ``cell_m`` along both axes, from 0 to
``size_m``. Scenario validation, the mission model and the ROS nodes map metres to grid
indices, and snap coordinates to exact multiples of ``cell_m``, only through this module,
so they cannot disagree about which grid point a position is.
"""

from __future__ import annotations

from typing import Sequence

#: A coordinate within this many cells of a grid line counts as on it (float noise).
ON_GRID_CELLS = 1e-9


def grid_steps(value_m: float, cell_m: float) -> int:
    """Index of the grid line nearest ``value_m``: ``round(value_m / cell_m)``."""
    return int(round(value_m / cell_m))


def offset_cells(value_m: float, cell_m: float) -> float:
    """How far ``value_m`` lies from its nearest grid line, in cells (0 on a grid line)."""
    steps = value_m / cell_m
    return abs(steps - round(steps))


def on_grid(value_m: float, cell_m: float) -> bool:
    """Whether ``value_m`` is a multiple of ``cell_m`` up to float noise."""
    return offset_cells(value_m, cell_m) <= ON_GRID_CELLS


def nearest_indices(point_m: Sequence[float], cell_m: float,
                    grid_points: int | None = None) -> tuple[int, int]:
    """Grid indices ``(ix, iy)`` nearest a position, clamped into the grid if its size is given."""
    ix, iy = grid_steps(point_m[0], cell_m), grid_steps(point_m[1], cell_m)
    if grid_points is not None:
        ix = min(max(ix, 0), grid_points - 1)
        iy = min(max(iy, 0), grid_points - 1)
    return ix, iy


def snap_m(point_m: Sequence[float], cell_m: float,
           grid_points: int | None = None) -> tuple[float, float]:
    """The nearest grid point in metres, as exact multiples of ``cell_m`` (so hashes agree)."""
    ix, iy = nearest_indices(point_m, cell_m, grid_points)
    return ix * cell_m, iy * cell_m


def point_index(point_m: Sequence[float], cell_m: float, grid_points: int) -> int:
    """Flat index ``iy * n + ix`` of the grid point nearest a position inside the area."""
    ix, iy = nearest_indices(point_m, cell_m)
    return iy * grid_points + ix


def checked_point_index(point_m: Sequence[float], cell_m: float, grid_points: int,
                        tolerance_m: float) -> int:
    """Flat index of a position that must be a grid point; ``ValueError`` otherwise.

    A position more than ``tolerance_m`` from every grid point, or outside the area, is
    refused rather than moved.
    """
    x_m, y_m = float(point_m[0]), float(point_m[1])
    ix, iy = nearest_indices((x_m, y_m), cell_m)
    if not (0 <= ix < grid_points and 0 <= iy < grid_points) or max(
            abs(x_m - ix * cell_m), abs(y_m - iy * cell_m)) > tolerance_m:
        size_m = (grid_points - 1) * cell_m
        raise ValueError(f"position ({x_m:g}, {y_m:g}) m is not a grid point of the "
                         f"{size_m:g} m grid with {cell_m:g} m cells")
    return iy * grid_points + ix
