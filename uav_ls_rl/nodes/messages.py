# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The ``/uav/state`` message: ``[x_m, y_m, battery_wh, landed, ls_available, done]``.

Published by ``uav_sim_node`` (or by ``mavlink_bridge_node`` on a real flight) and read
by ``policy_node`` and ``channel_node``; one encoder and one validating decoder serve all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from std_msgs.msg import Float64MultiArray, MultiArrayDimension

STATE_LABELS = ("x_m", "y_m", "battery_wh", "landed", "ls_available", "done")


@dataclass(frozen=True)
class UavState:
    """One UAV state as carried on ``/uav/state``."""

    x_m: float
    y_m: float
    battery_wh: float
    landed: bool
    ls_available: bool
    done: bool


def state_to_msg(state: UavState) -> Float64MultiArray:
    """Encode a state, with its layout dimension labelled by the field names."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(STATE_LABELS),
                                          size=len(STATE_LABELS), stride=len(STATE_LABELS))]
    msg.data = [float(state.x_m), float(state.y_m), float(state.battery_wh),
                float(state.landed), float(state.ls_available), float(state.done)]
    return msg


def state_from_msg(msg: Float64MultiArray) -> UavState:
    """Decode and validate a state; ``ValueError`` names what is wrong with a bad message."""
    data = list(msg.data)
    if len(data) != len(STATE_LABELS):
        raise ValueError(f"/uav/state must have {len(STATE_LABELS)} values "
                         f"{list(STATE_LABELS)}, got {len(data)}")
    for label, value in zip(STATE_LABELS, data):
        if not math.isfinite(value):
            raise ValueError(f"/uav/state {label} is not finite ({value})")
    for label, value in zip(STATE_LABELS[3:], data[3:]):
        if value not in (0.0, 1.0):
            raise ValueError(f"/uav/state {label} must be 0 or 1, got {value}")
    x, y, battery, landed, ls_available, done = data
    return UavState(x, y, battery, bool(landed), bool(ls_available), bool(done))
