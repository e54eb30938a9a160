# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Grid metres (x east, y north, z up) <-> the autopilot's local NED frame, and waypoints.

Grid (0, 0) sits at the autopilot's local origin plus ``(origin_north_m, origin_east_m)``;
local NED is ``(north, east, -up)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uav_ls_rl.grid import grid_steps


@dataclass(frozen=True)
class GridMapping:
    """Grid metres (x east, y north, z up) <-> the autopilot's local NED frame."""

    origin_north_m: float = 0.0
    origin_east_m: float = 0.0

    def to_ned(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """Local NED ``(north, east, down)`` of a grid point at height ``z``."""
        return (self.origin_north_m + y, self.origin_east_m + x, -z)

    def from_ned(self, north: float, east: float, down: float) -> tuple[float, float, float]:
        """Grid ``(x, y, z)`` of a local NED position."""
        return (east - self.origin_east_m, north - self.origin_north_m, -down)


def check_waypoint(size_m: float, cell_m: float, x: float, y: float,
                   z: float) -> tuple[float, float, float]:
    """Return the waypoint snapped to its grid point, or raise ``ValueError`` saying why not.

    A waypoint must be finite, inside the area, within 1 % of a cell of a grid point, and
    have ``z >= 0`` (``z == 0`` means land there, ``z > 0`` fly there).
    """
    for name, value in (("x", x), ("y", y), ("z", z)):
        if not math.isfinite(value):
            raise ValueError(f"{name} is not finite ({value})")
    if z < 0:
        raise ValueError(f"z must be >= 0 (0 lands), got {z}")
    tolerance = 0.01 * cell_m
    snapped = []
    for name, value in (("x", x), ("y", y)):
        if value < -tolerance or value > size_m + tolerance:
            raise ValueError(f"{name}={value} m is outside the area [0, {size_m}]")
        point = grid_steps(value, cell_m) * cell_m
        if abs(point - value) > tolerance:
            raise ValueError(f"{name}={value} m is not on the {cell_m} m grid")
        snapped.append(float(point))
    return snapped[0], snapped[1], float(z)
