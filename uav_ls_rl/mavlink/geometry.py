# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The mission's geometry as the autopilot keeps it: an inclusion fence and rally points.

The fence is the scenario's square plus ``fence_margin_m``; the rally points are every
landing spot and the final point, at the flying altitude, so that every return the
autopilot makes by itself ends where the mission may land. Local NED offsets become
latitude and longitude as ArduPilot computes them (``Location::offset``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uav_ls_rl.mavlink.mapping import GridMapping
from uav_ls_rl.scenario import Point, Scenario

#: Metres per 1e-7 degree of latitude (ArduPilot's LOCATION_SCALING_FACTOR).
METRES_PER_E7 = 0.011131884502145034


@dataclass(frozen=True)
class MissionGeometry:
    """What the autopilot must know of the scenario: area, cell, step, landing places."""

    size_m: float
    cell_m: float
    step_s: float
    landing_spots_m: tuple[Point, ...]
    final_m: Point

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "MissionGeometry":
        """The geometry of a loaded :class:`~uav_ls_rl.scenario.Scenario`."""
        return cls(float(scenario.size_m), float(scenario.cell_m), float(scenario.step_s),
                   tuple((float(x), float(y)) for x, y in scenario.landing_spots_m),
                   (float(scenario.final_m[0]), float(scenario.final_m[1])))

    @property
    def speed_mps(self) -> float:
        """One cell per step."""
        return self.cell_m / self.step_s

    @property
    def rally_points_m(self) -> list[Point]:
        """Every landing spot and the final point (grid metres), each once."""
        return list(dict.fromkeys([*self.landing_spots_m, self.final_m]))

    def fence_m(self, margin_m: float) -> list[Point]:
        """The inclusion fence's corners (grid metres), counter-clockwise."""
        low, high = -margin_m, self.size_m + margin_m
        return [(low, low), (high, low), (high, high), (low, high)]


def _lon_scale(lat_e7: int) -> float:
    return max(math.cos(math.radians(lat_e7 * 1e-7)), 0.01)


def ned_to_latlon(origin: tuple[int, int], north: float, east: float) -> tuple[int, int]:
    """Latitude, longitude (1e-7 degrees) of a local NED offset from the EKF origin."""
    lat0, lon0 = origin
    lat = lat0 + north / METRES_PER_E7
    lon = lon0 + east / (METRES_PER_E7 * _lon_scale(int((lat0 + lat) / 2)))
    return round(lat), round(lon)


def latlon_to_ned(origin: tuple[int, int], lat: int, lon: int) -> tuple[float, float]:
    """Local NED (north, east) of a latitude, longitude (1e-7 degrees)."""
    lat0, lon0 = origin
    return ((lat - lat0) * METRES_PER_E7,
            (lon - lon0) * METRES_PER_E7 * _lon_scale(int((lat0 + lat) / 2)))


def grid_to_latlon(mapping: GridMapping, origin: tuple[int, int],
                   point: Point) -> tuple[int, int]:
    """Latitude, longitude of a grid point."""
    north, east, _ = mapping.to_ned(point[0], point[1], 0.0)
    return ned_to_latlon(origin, north, east)


def latlon_to_grid(mapping: GridMapping, origin: tuple[int, int], lat: int,
                   lon: int) -> Point:
    """Grid point of a latitude, longitude."""
    north, east = latlon_to_ned(origin, lat, lon)
    x, y, _ = mapping.from_ned(north, east, 0.0)
    return x, y
