# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Fine-grid scenarios the trainer was not tuned on, for the scale benchmark.

Each layout is a mission over a square area (users, landing spots, buildings, start and
final, fading model) given in fractions of the area; :func:`scale_scenario` places it on a
grid of ``grid`` points per axis with the battery scaled so that the optimal mission is
about ``20 * (grid - 1)`` steps (800 on 41 x 41), as the paper's 11 x 11 is 198.
"""

from __future__ import annotations

from uav_ls_rl.scenario import Scenario, scenario_from_dict

#: Layouts in fractions of the area side. ``side_m`` is the side on 41 x 41 grids
#: (25-40 m cells); ``battery`` is the battery in Wh per 1000 m of side.
LAYOUTS = {
    "city": {   # two user clusters behind buildings, two spots, rayleigh_db fading
        "side_m": 1000, "battery": 31.0, "start": (0, 0), "final": (1, 1),
        "snr_db": 10, "fading": "rayleigh_db", "nlos": 0.05,
        "users": [(0.8, 0.1), (0.9, 0.2), (0.7, 0.05), (0.85, 0.3), (0.2, 0.85),
                  (0.3, 0.9), (0.15, 0.7), (0.5, 0.55)],
        "spots": [(0.1, 0.6), (0.7, 0.3)],
        "buildings": [((0.72, 0.78), (0.12, 0.2), 120), ((0.2, 0.28), (0.72, 0.8), 90),
                      ((0.45, 0.5), (0.3, 0.4), 60)],
    },
    "spread": {   # users spread over the area, one spot, rayleigh fading, start mid-edge
        "side_m": 1200, "battery": 30.0, "start": (0.5, 0), "final": (0, 1),
        "snr_db": 0, "fading": "rayleigh", "nlos": 0.1,
        "users": [(0.1, 0.2), (0.9, 0.9), (0.5, 0.5), (0.3, 0.8), (0.75, 0.25),
                  (0.6, 0.95)],
        "spots": [(0.6, 0.6)],
        "buildings": [((0.4, 0.45), (0.55, 0.62), 100), ((0.8, 0.86), (0.8, 0.85), 70)],
    },
    "corridor": {   # no fading, three spots, final back at the start
        "side_m": 1600, "battery": 30.0, "start": (0, 0.5), "final": (0, 0.5),
        "snr_db": 5, "fading": "none", "nlos": 0.02,
        "users": [(0.95, 0.5), (0.9, 0.45), (0.9, 0.6), (0.6, 0.1), (0.5, 0.9),
                  (0.55, 0.85)],
        "spots": [(0.75, 0.5), (0.5, 0.2), (0.4, 0.8)],
        "buildings": [((0.82, 0.86), (0.4, 0.47), 150), ((0.55, 0.6), (0.15, 0.22), 80),
                      ((0.3, 0.35), (0.3, 0.7), 40), ((0.45, 0.5), (0.86, 0.92), 110)],
    },
    "hover": {   # no landing spot near the users: hover by them, rayleigh_db, -5 dB
        "side_m": 1400, "battery": 30.0, "start": (1, 0), "final": (0, 0),
        "snr_db": -5, "fading": "rayleigh_db", "nlos": 0.02,
        "users": [(0.7, 0.8), (0.8, 0.9), (0.75, 0.7), (0.2, 0.3)],
        "spots": [(0.1, 0.9)],
        "buildings": [((0.55, 0.62), (0.6, 0.68), 90)],
    },
}


def _on_grid(frac: float, side_m: float, cell_m: float) -> float:
    return round(frac * side_m / cell_m) * cell_m


def scale_scenario(layout: str, grid: int) -> Scenario:
    """The layout on a ``grid x grid`` grid (its 41 x 41 side, whatever the grid)."""
    spec = LAYOUTS[layout]
    side = float(spec["side_m"])
    cell = side / (grid - 1)

    def point(p):
        return [_on_grid(p[0], side, cell), _on_grid(p[1], side, cell)]

    data = {
        "name": f"scale_{layout}_{grid}",
        "grid": {"size_m": side, "cell_m": cell},
        "uav": {"start_m": point(spec["start"]), "final_m": point(spec["final"]),
                "altitude_m": 40, "speed_mps": 12.5,
                "battery_wh": spec["battery"] * side / 1000.0,
                "flight_power_w": 400, "comm_power_w": 40},
        "channel": {"cell_edge_snr_db": spec["snr_db"], "fading": spec["fading"],
                    "nlos_factor": spec["nlos"]},
        "users_m": [[u[0] * side, u[1] * side] for u in spec["users"]],
        "landing_spots_m": [point(s) for s in spec["spots"]],
        "obstacles": [{"x_m": [x[0] * side, x[1] * side], "y_m": [y[0] * side, y[1] * side],
                       "height_m": h} for x, y, h in spec["buildings"]],
    }
    return scenario_from_dict(data)
