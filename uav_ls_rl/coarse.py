# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A scenario on a coarser grid of its area, for the coarse stages of the curriculum.

The coarse grid's points are a subset of the fine grid's, but a landing spot, the start or
the final point of the fine scenario need not be one of them. :func:`coarse_scenario`
snaps each to the nearest coarse point. For the start and final point that is harmless;
for a landing spot it is not: the coarse stages then learn to rest up to half a coarse
cell (25-35 m on a 41 x 41 grid) from where the fine grid's spot is, and on the fine grid
their seed flies to the snapped point, which is no spot there, and hovers at eleven times
the power of a rest (``docs/training.md``, "Stalls in the last stage").

:class:`CoarseMissionModel` is the coarse grid with each landing spot kept at its *true*
position: the coarse point nearest a spot stands for the spot. The dynamics are the coarse
grid's (one coarse step to reach it, a landed step to rest on it), but the expected and
sampled rates of a step that ends there are those of the true spot, and its position in
the network's input (:mod:`uav_ls_rl.features`: the position, its Fourier features and the
offsets to the nearest spot of every point) is the true one. What the coarse stages learn
about "fly to the spot and rest" is then about the spot that the fine grid has, so the
seed lands there. It is a training aid only: the fine scenario, its optimum and every
reported number are the scenario's own (``MODEL.md``).
"""

from __future__ import annotations

import numpy as np

from uav_ls_rl.channel import RateMaps
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import Scenario, scenario_from_dict


def coarse_cell_m(scenario: Scenario, grid: int) -> float:
    """The cell of the ``grid``-point grid of ``scenario``'s area, a multiple of its own."""
    return scenario.cell_m * round(scenario.size_m / (grid - 1) / scenario.cell_m)


def snap(point_m, cell_m: float) -> list[float]:
    """The grid point of cell ``cell_m`` nearest ``point_m``."""
    return [round(point_m[0] / cell_m) * cell_m, round(point_m[1] / cell_m) * cell_m]


def coarse_scenario(scenario: Scenario, grid: int) -> Scenario:
    """``scenario`` on a ``grid``-point grid: positions snapped to its points, all else same."""
    cell_m = coarse_cell_m(scenario, grid)
    data = scenario.to_dict()
    data["name"] = f"{scenario.name} on {grid} x {grid}"
    data["grid"]["cell_m"] = cell_m
    data["uav"]["start_m"] = snap(scenario.start_m, cell_m)
    data["uav"]["final_m"] = snap(scenario.final_m, cell_m)
    data["landing_spots_m"] = [snap(p, cell_m) for p in scenario.landing_spots_m]
    return scenario_from_dict(data)


class CoarseMissionModel(MissionModel):
    """``scenario`` on a ``grid``-point grid whose landing spots keep their true positions.

    ``true_spots_m`` maps each coarse point that stands for a landing spot (flat index) to
    the spot's position in metres; where several spots snap to one point, the nearest one.
    ``points_m`` stays the coarse grid's (the dynamics); the rates and :meth:`grid_xy` (the
    network's input) see the true spots in place of their stand-ins.
    """

    def __init__(self, scenario: Scenario, grid: int):
        """Build the snapped coarse grid, then give its spots' points the true positions."""
        super().__init__(coarse_scenario(scenario, grid))
        self.fine_scenario = scenario
        self.true_spots_m: dict[int, tuple[float, float]] = {}
        for spot in scenario.landing_spots_m:
            point = self.index_of(snap(spot, self.scenario.cell_m))
            kept = self.true_spots_m.get(point)
            here = self.points_m[point]
            if kept is None or np.hypot(*(np.asarray(spot) - here)) < np.hypot(
                    *(np.asarray(kept) - here)):
                self.true_spots_m[point] = (float(spot[0]), float(spot[1]))
        position = self.points_m.astype(float)
        for point, spot in self.true_spots_m.items():
            position[point] = spot
        self.rates = RateMaps.build(self.scenario, position)

    def grid_xy(self) -> np.ndarray:
        """Each point's position in cells, the spots' stand-ins at the true spots."""
        grid = super().grid_xy()
        for point, spot in self.true_spots_m.items():
            grid[point] = np.asarray(spot) / self.scenario.cell_m
        return grid
