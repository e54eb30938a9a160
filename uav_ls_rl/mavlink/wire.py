# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""pymavlink, imported once so that the bridge speaks MAVLink 2 from its first byte."""

from __future__ import annotations

import os

# ArduPilot and PX4 both speak MAVLink 2; pymavlink reads this before its first import.
os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

__all__ = ["mavlink", "mavutil"]
