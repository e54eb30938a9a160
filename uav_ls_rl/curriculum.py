# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Coarse-to-fine training: the same scenario on coarser grids seeds the fine one.

A fine grid of an area is the coarse grid with every cell split into ``2^k``; the optimal
missions of the two collect nearly the same data (within 0.5% on our scale scenarios), and
with the grid-independent ``fourier`` encoding (:mod:`uav_ls_rl.features`) a Q-network of
the coarse grid is a Q-network of the fine one. Training the coarse grid first costs a few
seconds and leaves the fine grid only the last per cent to learn.
"""

from __future__ import annotations

import dataclasses

from uav_ls_rl.scenario import Scenario, scenario_from_dict

#: The coarsest grid of a curriculum (points per axis): the paper's grid.
COARSEST_GRID = 11


def coarse_grids(grid: int, coarsest: int = COARSEST_GRID) -> list[int]:
    """The grids of the curriculum of a ``grid``-point grid, coarse first, ``grid`` last.

    Each halves the cells of the next while the cell count stays whole and the grid has at
    least ``coarsest`` points per axis; a grid that cannot be halved has no curriculum.
    """
    grids = [grid]
    cells = grid - 1
    while cells % 2 == 0 and cells // 2 + 1 >= coarsest:
        cells //= 2
        grids.insert(0, cells + 1)
    return grids


def coarse_scenario(scenario: Scenario, grid: int) -> Scenario:
    """``scenario`` on a ``grid``-point grid: positions snapped to its points, all else same."""
    cell_m = scenario.size_m / (grid - 1)
    factor = round(cell_m / scenario.cell_m)
    cell_m = scenario.cell_m * factor

    def snap(point):
        return [round(point[0] / cell_m) * cell_m, round(point[1] / cell_m) * cell_m]

    data = scenario.to_dict()
    data["name"] = f"{scenario.name} on {grid} x {grid}"
    data["grid"]["cell_m"] = cell_m
    data["uav"]["start_m"] = snap(scenario.start_m)
    data["uav"]["final_m"] = snap(scenario.final_m)
    data["landing_spots_m"] = [snap(p) for p in scenario.landing_spots_m]
    return scenario_from_dict(data)


def stage_config(cfg, grid: int):
    """Placeholder for per-stage changes of the configuration (none yet)."""
    return dataclasses.replace(cfg)
