# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Channel model: calibration, closed forms and quadrature, shadowing, sampling, rate maps."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from conftest import base_dict
from reference_model import user_rate

from uav_ls_rl.channel import (expected_rate, mean_snr, noise_scaled_power, sample_fading,
                               shadowed)
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import Obstacle, load_scenario, scenario_from_dict


@pytest.mark.parametrize("snr_db,alpha,altitude", [(10, 2, 40), (-15, 2, 40), (3, 3.5, 120)])
def test_cell_edge_snr_is_calibrated(snr_db, alpha, altitude):
    sc = scenario_from_dict(base_dict(channel={"cell_edge_snr_db": snr_db,
                                               "path_loss_exponent": alpha},
                                      uav={"altitude_m": altitude}, users_m=[[1000, 0]]))
    snr = mean_snr(sc, np.array([[500.0, 500.0]]))[0, 0]
    assert snr == pytest.approx(10 ** (snr_db / 10), rel=1e-12)
    d_edge = math.sqrt(500 ** 2 + 500 ** 2 + altitude ** 2)
    assert noise_scaled_power(sc) == pytest.approx(10 ** (snr_db / 10) * d_edge ** alpha)


SNRS = np.array([1e-6, 3e-4, 0.02, 0.7, 1.0, 9.0, 300.0, 5e4, 1e7])


def test_rayleigh_closed_form_against_mpmath():
    got = expected_rate(SNRS, "rayleigh")
    for s, value in zip(SNRS, got):
        z = 1 / mpmath.mpf(s)
        ref = mpmath.log(mpmath.e, 2) * mpmath.exp(z) * mpmath.e1(z)
        assert value == pytest.approx(float(ref), rel=1e-10)


@pytest.mark.parametrize("sigma", [0.5, 1.0, 2.0, 4.0])
def test_rayleigh_db_quadrature_against_mpmath(sigma):
    got = expected_rate(SNRS, "rayleigh_db", sigma)
    for s, value in zip(SNRS, got):
        ref = mpmath.quad(lambda x: mpmath.log(1 + s * mpmath.power(10, x / 10), 2)
                          * x / sigma ** 2 * mpmath.exp(-x * x / (2 * sigma ** 2)),
                          [0, sigma, 3 * sigma, 8 * sigma, mpmath.inf])
        assert value == pytest.approx(float(ref), rel=1e-9)


def test_no_fading_and_zero_snr():
    assert np.allclose(expected_rate(SNRS, "none"), np.log2(1 + SNRS), rtol=1e-15)
    for fading in ("none", "rayleigh", "rayleigh_db"):
        assert expected_rate(np.array([0.0]), fading)[0] == 0.0


@pytest.mark.parametrize("fading,sigma", [("rayleigh_db", 1.0), ("rayleigh", 1.0),
                                          ("rayleigh_db", 2.5)])
def test_sampled_fading_mean_matches_expectation(fading, sigma):
    rng = np.random.default_rng(7)
    gain = sample_fading(rng, 400_000, fading, sigma)
    samples = np.log2(1 + 2.0 * gain)
    mean, err = samples.mean(), samples.std() / math.sqrt(len(samples))
    assert abs(mean - expected_rate(np.array([2.0]), fading, sigma)[0]) < 5 * err
    assert (gain > 0).all()
    if fading == "rayleigh_db":
        assert (gain >= 1).all()  # 10^(X/10) with X >= 0


BOX = [Obstacle((600.0, 700.0), (400.0, 500.0), 100.0)]


@pytest.mark.parametrize("uav,altitude,user,expect", [
    ((500, 450), 40, (800, 450), True),     # straight through, low enough
    ((500, 450), 40, (550, 450), False),    # stops short of the box
    ((500, 300), 40, (800, 300), False),    # passes beside it
    ((650, 450), 200, (650, 480), True),    # above the roof, user inside the footprint
    ((650, 450), 200, (900, 450), False),   # above the roof, line clears the east face
    ((600, 0), 40, (600, 450), True),       # runs along the west face: touching counts
    ((500, 500), 40, (800, 500), True),     # grazes the north face
    ((600, 300), 40, (700, 400), True),     # meets the south-east corner edge only
])
def test_shadowing_by_segment_box_intersection(uav, altitude, user, expect):
    got = shadowed(np.array([uav], float), altitude, np.array([user], float), BOX)[0, 0]
    assert got == expect


def test_shadowing_matches_exact_reference_on_paper_grid():
    from reference_model import blocked
    sc = load_scenario("paper_fig4_beta0.01")
    model = MissionModel(sc)
    box = {"x_m": [612, 693], "y_m": [487, 583], "height_m": 200}
    expect = np.array([[blocked(p, u, sc.altitude_m, box) for u in sc.users_m]
                       for p in model.points_m.tolist()])
    assert (model.rates.blocked == expect).all()
    assert 0 < expect.sum() < expect.size


@pytest.mark.parametrize("name", ["paper_fig4_beta0.1", "paper_fig3_snr-15"])
def test_rate_map_matches_independent_reference(name):
    sc = load_scenario(name)
    model = MissionModel(sc)
    data = sc.to_dict()
    rng = np.random.default_rng(0)
    for idx in rng.choice(model.num_points, 6, replace=False):
        point = model.points_m[idx].tolist()
        ref = sum(user_rate(data, point, u) for u in data["users_m"])
        assert model.rates.expected_sum_rate[idx] == pytest.approx(ref, rel=1e-9)
