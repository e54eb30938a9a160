# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Tests of the two small homes: grid points and snapping, joules and watt-hours."""

from fractions import Fraction

import numpy as np
import pytest
from conftest import base_dict

from uav_ls_rl.grid import checked_point_index, nearest_indices, on_grid, point_index, snap_m
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import scenario_from_dict
from uav_ls_rl.units import J_PER_WH, j_to_wh, wh_to_j


def test_positions_map_to_the_nearest_grid_point():
    assert nearest_indices((149.0, 51.0), 100.0) == (1, 1)
    assert nearest_indices((-120.0, 1290.0), 100.0, grid_points=11) == (0, 10)
    assert snap_m((0.3, 0.1 * 3), 0.1) == (3 * 0.1, 3 * 0.1)     # multiples of the cell
    assert snap_m((299.9999999, 100.0000001), 100.0) == (300.0, 100.0)
    assert point_index((300.0, 200.0), 100.0, 11) == 2 * 11 + 3
    assert on_grid(0.3, 0.1) and not on_grid(0.35, 0.1)


def test_a_checked_position_must_be_a_grid_point_inside_the_area():
    assert checked_point_index((300.0005, 200.0), 100.0, 11, 1e-3) == 25
    with pytest.raises(ValueError, match=r"\(350, 200\) m is not a grid point of the 1000 m"):
        checked_point_index((350.0, 200.0), 100.0, 11, 1e-3)
    with pytest.raises(ValueError, match="not a grid point"):
        checked_point_index((1100.0, 0.0), 100.0, 11, 1e-3)


def test_the_model_the_scenario_and_the_nodes_agree_on_grid_points():
    model = MissionModel(scenario_from_dict(base_dict(landing_spots_m=[[100, 600]])))
    points = np.arange(model.num_points)
    for p in points[::7]:
        x, y = model.points_m[p]
        assert model.index_of((x + 20.0, y - 20.0)) == p == point_index((x, y), 100.0, model.n)
    assert model.is_landing_spot[point_index((100, 600), 100.0, model.n)]


def test_watt_hours_and_joules():
    assert J_PER_WH == 3600
    assert wh_to_j(Fraction(31)) == Fraction(111600)          # exact stays exact
    assert isinstance(wh_to_j(Fraction(1, 10)), Fraction)
    assert j_to_wh(wh_to_j(2.5)) == 2.5
    np.testing.assert_allclose(j_to_wh(np.array([3600.0, 7200.0])), [1.0, 2.0])
    model = MissionModel(scenario_from_dict(base_dict()))
    assert j_to_wh(model.energy.battery_j) == pytest.approx(31.0, rel=1e-15)
