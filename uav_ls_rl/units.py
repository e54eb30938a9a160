# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Energy units: the one home of the joule <-> watt-hour conversion.

Scenarios and ``/uav/state`` give the battery in watt-hours (as autopilots and datasheets
do); the mission model counts joules. ``J_PER_WH`` is an integer so that exact rationals
(:class:`fractions.Fraction`) stay exact through :func:`wh_to_j`.
"""

from __future__ import annotations

#: Joules in one watt-hour.
J_PER_WH = 3600


def wh_to_j(energy_wh):
    """Watt-hours to joules (floats, numpy arrays or exact Fractions)."""
    return energy_wh * J_PER_WH


def j_to_wh(energy_j):
    """Joules to watt-hours (floats, numpy arrays or exact Fractions)."""
    return energy_j / J_PER_WH
