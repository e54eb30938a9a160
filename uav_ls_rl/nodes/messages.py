# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The wire of a mission: the ``uav/state`` message, the channel's answer, the waypoint.

``uav/state`` is ``[x_m, y_m, battery_wh, landed, ls_available, done, step]``: ``step``
numbers the mission's states (0 = the initial state, then one per step). Published by
``uav_sim_node`` (or by ``mavlink_bridge_node`` on a real flight) and read by
``policy_node`` and ``channel_node``. ``channel_node`` answers each state on
``step_sum_rate`` with ``[step, sum_rate, channel]``: the step it answers, the sum rate
there and which channel run sent it. One encoder and one validating decoder per message
serve every node; :mod:`uav_ls_rl.nodes.tally` sums the answers by step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from uav_ls_rl.grid import checked_point_index
from uav_ls_rl.mission import UavState
from uav_ls_rl.units import j_to_wh, wh_to_j

STATE_LABELS = ("x_m", "y_m", "battery_wh", "landed", "ls_available", "done", "step")
ANSWER_LABELS = ("step", "sum_rate", "channel")
#: Integers a float64 carries exactly: steps and channel numbers stay below.
EXACT_INTEGERS = 2 ** 52


def _labelled(labels: tuple[str, ...], values: list[float]) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(labels),
                                          stride=len(labels))]
    msg.data = [float(v) for v in values]
    return msg


def _values(msg: Float64MultiArray, labels: tuple[str, ...], topic: str) -> list[float]:
    """The values of a labelled array, checked: length, labels (if any), finite."""
    data = list(msg.data)
    if len(data) != len(labels):
        raise ValueError(f"{topic} must have {len(labels)} values {list(labels)}, "
                         f"got {len(data)}")
    if msg.layout.dim and msg.layout.dim[0].label != ",".join(labels):
        raise ValueError(f"{topic} layout is labelled {msg.layout.dim[0].label[:80]!r}, "
                         f"not {','.join(labels)!r}")
    for label, value in zip(labels, data):
        if not math.isfinite(value):
            raise ValueError(f"{topic} {label} is not finite ({value})")
    return data


def _count(topic: str, label: str, value: float) -> int:
    if not (0 <= value < EXACT_INTEGERS and value == int(value)):
        raise ValueError(f"{topic} {label} must be a whole number in [0, 2^52), got {value}")
    return int(value)


def state_to_msg(state: UavState) -> Float64MultiArray:
    """Encode a state, with its layout dimension labelled by the field names."""
    return _labelled(STATE_LABELS, [state.x_m, state.y_m, state.battery_wh, state.landed,
                                    state.ls_available, state.done, state.step])


def state_from_msg(msg: Float64MultiArray) -> UavState:
    """Decode and validate a state; ``ValueError`` names what is wrong with a bad message."""
    data = _values(msg, STATE_LABELS, "/uav/state")
    for label, value in zip(STATE_LABELS[3:6], data[3:6]):
        if value not in (0.0, 1.0):
            raise ValueError(f"/uav/state {label} must be 0 or 1, got {value}")
    x, y, battery, landed, ls_available, done, step = data
    return UavState(x, y, battery, bool(landed), bool(ls_available), bool(done),
                    _count("/uav/state", "step", step))


class Answer(NamedTuple):
    """One ``step_sum_rate`` message: the channel's answer to the state of ``step``."""

    step: int
    sum_rate: float
    channel: int    # drawn by each channel run at start: two runs never share it


def answer_to_msg(answer: Answer) -> Float64MultiArray:
    """Encode an answer, its layout dimension labelled by the field names."""
    return _labelled(ANSWER_LABELS, list(answer))


def answer_from_msg(msg: Float64MultiArray) -> Answer:
    """Decode and validate an answer; ``ValueError`` names what is wrong."""
    step, rate, channel = _values(msg, ANSWER_LABELS, "step_sum_rate")
    if rate < 0:
        raise ValueError(f"step_sum_rate sum_rate {rate} is negative")
    return Answer(_count("step_sum_rate", "step", step), rate,
                  _count("step_sum_rate", "channel", channel))


def grid_point(model, x_m: float, y_m: float, tolerance_m: float = 1e-3) -> int:
    """Flat grid index of a position; ``ValueError`` if it is not a grid point of ``model``.

    ``MissionModel.index_of`` rounds; a node must not silently move a UAV that reports
    a position between grid points or outside the area, so this checks both.
    """
    return checked_point_index((x_m, y_m), model.scenario.cell_m, model.n, tolerance_m)


def spent_of(model, state: UavState) -> int:
    """The core's integer battery count for a decoded state; ``ValueError`` if impossible."""
    full_wh = j_to_wh(model.energy.battery_j)
    if not -1e-9 <= state.battery_wh <= full_wh * (1 + 1e-9):
        raise ValueError(f"/uav/state battery_wh {state.battery_wh:g} is outside "
                         f"[0, {full_wh:g}]")
    return int(model.energy.spent_from_remaining_j(wh_to_j(state.battery_wh)))


def mission_state(model, point: int, spent: int, landed: bool, step: int) -> UavState:
    """The ``/uav/state`` content of a core state (``done`` once the battery is exhausted)."""
    x, y = model.points_m[point]
    return UavState(float(x), float(y), j_to_wh(float(model.energy.remaining_j(spent))),
                    bool(landed), bool(model.is_landing_spot[point]),
                    bool(model.energy.exhausted(spent)), int(step))


def waypoint_msg(model, point: int, action: int, frame_id: str, stamp) -> PoseStamped:
    """``/uav/waypoint``: where ``action`` leads (z = altitude, 0 for a landed stay)."""
    waypoint = PoseStamped()
    waypoint.header.frame_id, waypoint.header.stamp = frame_id, stamp
    target = int(model.next_point[point, action])
    waypoint.pose.position.x, waypoint.pose.position.y = map(float, model.points_m[target])
    waypoint.pose.position.z = (0.0 if model.lands[point, action]
                                else float(model.scenario.altitude_m))
    waypoint.pose.orientation.w = 1.0
    return waypoint
