# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Mission rules: actions, step energy, off-grid moves, the exact end of a mission, the shield."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import base_dict
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_ls_rl.mission import ACTION_OFFSETS, MissionModel, fly
from uav_ls_rl.scenario import scenario_from_dict


def model_of(**sections) -> MissionModel:
    return MissionModel(scenario_from_dict(base_dict(**sections)))


def test_action_order_is_model_md():
    assert ACTION_OFFSETS.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0],
                                       [-1, -1], [0, -1], [1, -1]]
    m = model_of(uav={"start_m": [500, 500]})
    here = m.start
    targets = [m.points_m[m.step(here, 0, a)[0]].tolist() for a in range(9)]
    assert targets == [[500 + 100 * dx, 500 + 100 * dy] for dx, dy in ACTION_OFFSETS.tolist()]


def test_step_energy_landed_hover_and_fly():
    m = model_of(landing_spots_m=[[0, 0]])
    e = m.energy
    fly_j, land_j = 440 * 8, 40 * 8
    assert e.flight_units * e.unit_j == fly_j and e.landed_units * e.unit_j == land_j
    _, spent, landed, _ = m.step(m.start, 0, 0)                 # stay on a spot: landed
    assert landed and spent * e.unit_j == land_j
    _, spent, landed, _ = m.step(m.start, 0, 1)                 # move
    assert not landed and spent * e.unit_j == fly_j
    hover = model_of(landing_spots_m=[])
    _, spent, landed, _ = hover.step(hover.start, 0, 0)         # stay elsewhere: hover
    assert not landed and spent * hover.energy.unit_j == fly_j


def test_off_grid_move_stays_and_costs_a_flying_step():
    m = model_of(landing_spots_m=[[0, 0]])
    for action in (4, 5, 6, 7, 8):   # every move with -x or -y leaves the grid at (0, 0)
        point, spent, landed, off = m.step(m.start, 0, action)
        assert point == m.start and off and not landed
        assert spent == m.energy.flight_units


@pytest.mark.parametrize("speed,battery_wh,flying_steps", [
    (12.5, 44, 45),          # 158400 J is exactly 45 flying steps of 3520 J: 45 steps
    (10.0, 11, 9),           # 39600 J is exactly 9 steps of 4400 J
    (10.0, 11 - 1e-9, 8),    # a hair less: 8
])
def test_mission_ends_exactly_when_battery_below_a_flying_step(speed, battery_wh, flying_steps):
    m = model_of(uav={"speed_mps": speed, "battery_wh": battery_wh, "final_m": [0, 0]},
                 landing_spots_m=[])
    result = fly(m, lambda point, spent: 0)
    assert result.steps == flying_steps and result.landed_steps == 0 and result.returned


def test_landed_steps_fill_the_battery_exactly():
    # 31 Wh = 348.75 landed steps of 320 J; with no flying, 338 landed steps leave 3440 J
    # (< 3520 J of a flying step), so the mission ends after exactly 338 landed steps.
    m = model_of(uav={"final_m": [0, 0]}, landing_spots_m=[[0, 0]])
    result = fly(m, lambda point, spent: 0)
    assert result.steps == result.landed_steps == 338


def test_spare_units_are_what_can_be_spent_before_a_flying_step_is_lost():
    e = model_of().energy
    spent = np.arange(e.last_spent + 1)
    spare = e.spare_units(spent)
    left = e.flying_steps_left(spent)
    assert (spare >= 0).all() and (spare < e.flight_units).all()
    assert np.array_equal(e.flying_steps_left(spent + spare), left)
    assert np.array_equal(e.flying_steps_left(spent + spare + 1), left - 1)
    assert e.spare_units(np.array([e.last_spent + 1]))[0] == 0


def test_battery_below_one_step_means_no_step():
    m = model_of(uav={"battery_wh": 0.5, "final_m": [0, 0]})
    result = fly(m, lambda point, spent: 1)
    assert result.steps == 0 and result.returned


@st.composite
def small_models(draw):
    n = draw(st.integers(2, 6))
    cell = 100
    pt = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).map(
        lambda p: [p[0] * cell, p[1] * cell])
    spots = draw(st.lists(pt, max_size=3))
    battery = draw(st.floats(0.5, 12))
    return MissionModel(scenario_from_dict(base_dict(
        grid={"size_m": (n - 1) * cell, "cell_m": cell},
        uav={"start_m": draw(pt), "final_m": draw(pt), "battery_wh": battery,
             "comm_power_w": draw(st.sampled_from([10, 40, 55.5]))},
        users_m=[[0, 0]], landing_spots_m=spots)))


@settings(max_examples=60, deadline=None)
@given(model=small_models(), seed=st.integers(0, 2 ** 32 - 1))
def test_shield_never_strands_the_uav(model, seed):
    """From any returnable state, shielded random actions always end the mission at final."""
    rng = np.random.default_rng(seed)
    point, spent = model.start, 0
    if not model.can_return(point, spent):
        return
    while not model.energy.exhausted(spent):
        mask = model.safe_actions(point, spent)
        assert mask.any(), "a returnable state must leave at least one safe action"
        action = rng.choice(np.flatnonzero(mask))
        point, spent, _, _ = model.step(point, spent, action)
        assert model.can_return(point, spent)
    assert point == model.final


@settings(max_examples=40, deadline=None)
@given(model=small_models())
def test_can_return_agrees_with_exhaustive_reachability(model):
    """``can_return`` equals reachability of final at the end, computed by brute force."""
    energy = model.energy
    top = energy.last_spent + energy.flight_units
    ok = np.zeros((max(top, 0) + 1, model.num_points), dtype=bool)
    points = np.arange(model.num_points)
    for spent in range(top, -1, -1):
        if energy.exhausted(spent):
            ok[spent] = points == model.final
        else:
            nxt, new, _, _ = model.step(points[:, None], spent, np.arange(9)[None, :])
            ok[spent] = ok[new, nxt].any(axis=1)
        assert (model.can_return(points, spent) == ok[spent]).all()
