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

:class:`CoarseMissionModel` cures that in two ways, alone or together:

- *true spots*: the coarse point nearest a spot stands for the spot. The dynamics are the
  coarse grid's (one coarse step to reach it, a landed step to rest on it), but the
  expected and sampled rates of a step that ends there are those of the true spot, and its
  position in the network's input (:mod:`uav_ls_rl.features`: the position, its Fourier
  features and the offsets to the nearest spot of every point) is the true one;
- a *shifted* grid (:func:`spot_offset`): the coarse grid's origin moves by a multiple of
  the fine cell so that the landing spots are its points (all of them where they allow,
  else the most, then the least total snapping distance). Every point of it is then a
  point of the fine grid (or half a coarse cell beyond its edge), its rates and input are
  those of that position, and "land here" is a real spot with no stand-in whose input
  and moves disagree.

Either is a training aid only: the fine scenario, its optimum and every reported number
are the scenario's own (``MODEL.md``).
"""

from __future__ import annotations

import itertools

import numpy as np

from uav_ls_rl.channel import RateMaps
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import Scenario, scenario_from_dict


def coarse_cell_m(scenario: Scenario, grid: int) -> float:
    """The cell of the ``grid``-point grid of ``scenario``'s area, a multiple of its own."""
    return scenario.cell_m * round(scenario.size_m / (grid - 1) / scenario.cell_m)


def snap(point_m, cell_m: float, offset_m=(0.0, 0.0), size_m: float | None = None) -> list[float]:
    """The point of the grid of cell ``cell_m`` shifted by ``offset_m`` nearest ``point_m``.

    Returned in the grid's own frame (its first point at 0), within ``[0, size_m]``.
    """
    out = []
    for coord, offset in zip(point_m, offset_m):
        value = round((coord - offset) / cell_m) * cell_m
        out.append(value if size_m is None else min(max(value, 0.0), size_m))
    return out


def spot_offset(scenario: Scenario, grid: int) -> tuple[float, float]:
    """The origin of the ``grid``-point grid that puts the most landing spots on its points.

    Each axis's offset is the residue of a spot's coordinate modulo the coarse cell, in
    ``[-cell / 2, cell / 2)``, so the shifted grid's points are points of the fine grid.
    Among the candidates (every combination of the spots' residues, and no shift), the most
    spots exactly on points wins; then the spots placed collect the most (the expected sum
    rate of a rest on them: the spot a plan rests on is the one where a rest collects
    most); then the least total distance of the others to their nearest point; then the
    smallest shift.
    """
    cell = coarse_cell_m(scenario, grid)
    spots = np.asarray(scenario.landing_spots_m, dtype=float).reshape(-1, 2)
    if not len(spots):
        return (0.0, 0.0)
    rest_rate = RateMaps.build(scenario, spots).expected_sum_rate

    def residue(values):
        return (np.asarray(values) + cell / 2) % cell - cell / 2

    candidates = {(0.0, 0.0)} | set(itertools.product(
        {float(x) for x in residue(spots[:, 0])}, {float(y) for y in residue(spots[:, 1])}))

    def rank(offset):
        miss = np.hypot(*residue(spots - np.asarray(offset)).T)
        placed = miss < 1e-9
        return (-int(placed.sum()), -round(float(rest_rate[placed].sum()), 9),
                round(float(miss.sum()), 9), abs(offset[0]) + abs(offset[1]), offset)

    return min(candidates, key=rank)


def coarse_scenario(scenario: Scenario, grid: int, offset_m=(0.0, 0.0)) -> Scenario:
    """``scenario`` on a ``grid``-point grid (shifted by ``offset_m``): positions snapped to it.

    The start, final point and landing spots are given in the grid's own frame; users and
    obstacles stay where they are (a shifted grid's rates are built at its true positions
    by :class:`CoarseMissionModel`).
    """
    cell_m = coarse_cell_m(scenario, grid)
    size_m = cell_m * (grid - 1)
    data = scenario.to_dict()
    data["name"] = f"{scenario.name} on {grid} x {grid}"
    data["grid"]["cell_m"] = cell_m
    data["uav"]["start_m"] = snap(scenario.start_m, cell_m, offset_m, size_m)
    data["uav"]["final_m"] = snap(scenario.final_m, cell_m, offset_m, size_m)
    data["landing_spots_m"] = [snap(p, cell_m, offset_m, size_m)
                               for p in scenario.landing_spots_m]
    return scenario_from_dict(data)


class CoarseMissionModel(MissionModel):
    """``scenario`` on a ``grid``-point grid, shifted by ``offset_m``, with true spots or not.

    The dynamics are those of :func:`coarse_scenario` (``points_m`` in the grid's own
    frame). ``position_m`` is each point where it really is (``points_m + offset_m``; with
    ``true_spots``, each spot's stand-in at the spot); the rates and :meth:`grid_xy` (the
    network's input) are those of ``position_m``. ``true_spots_m`` maps each stand-in
    (flat index) to its spot's position in metres (where several spots snap to one point,
    the nearest one); it is empty without ``true_spots``.
    """

    def __init__(self, scenario: Scenario, grid: int, offset_m=(0.0, 0.0),
                 true_spots: bool = True):
        """Build the coarse grid, then place its points (and spots) where they really are."""
        self.offset_m = (float(offset_m[0]), float(offset_m[1]))
        super().__init__(coarse_scenario(scenario, grid, self.offset_m))
        self.fine_scenario = scenario
        self.true_spots_m: dict[int, tuple[float, float]] = {}
        position = self.points_m + np.asarray(self.offset_m)
        for spot in scenario.landing_spots_m if true_spots else ():
            point = self.index_of(snap(spot, self.scenario.cell_m, self.offset_m,
                                       self.scenario.size_m))
            kept = self.true_spots_m.get(point)
            here = position[point]
            if kept is None or np.hypot(*(np.asarray(spot) - here)) < np.hypot(
                    *(np.asarray(kept) - here)):
                self.true_spots_m[point] = (float(spot[0]), float(spot[1]))
        for point, spot in self.true_spots_m.items():
            position[point] = spot
        self.position_m = position
        self.position_m.setflags(write=False)
        self.rates = RateMaps.build(scenario, position)

    def grid_xy(self) -> np.ndarray:
        """Each point's true position in coarse cells (the stand-ins at their spots)."""
        return self.position_m / self.scenario.cell_m
