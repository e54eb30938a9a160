# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The ``/uav/state`` message: ``[x_m, y_m, battery_wh, landed, ls_available, done]``.

Published by ``uav_sim_node`` (or by ``mavlink_bridge_node`` on a real flight) and read
by ``policy_node`` and ``channel_node``; one encoder and one validating decoder serve all.
"""

from __future__ import annotations

import math

from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from uav_ls_rl.grid import checked_point_index
from uav_ls_rl.mission import UavState
from uav_ls_rl.units import j_to_wh, wh_to_j

STATE_LABELS = ("x_m", "y_m", "battery_wh", "landed", "ls_available", "done")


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


def mission_state(model, point: int, spent: int, landed: bool) -> UavState:
    """The ``/uav/state`` content of a core state (``done`` once the battery is exhausted)."""
    x, y = model.points_m[point]
    return UavState(float(x), float(y), j_to_wh(float(model.energy.remaining_j(spent))),
                    bool(landed), bool(model.is_landing_spot[point]),
                    bool(model.energy.exhausted(spent)))


class DataTally:
    """Collected data from ``/sum_rate``, paired with ``/uav/state`` by order.

    ``channel_node`` answers every state with one ``/sum_rate``, in order, and a step
    collects ``dt * sum_rate`` of the state it ends in: the initial state's rate is not
    collected. Rates published before this subscriber matched are missed at the *start*
    of the stream (reliable delivery loses nothing later), so the tally is ``dt`` times the
    sum of the last ``min(rates received, states after the initial one)`` rates: the
    initial state's rate is dropped exactly when it was received.
    """

    def __init__(self, step_s: float):
        self.step_s = step_s
        self.rates: list[float] = []
        self.states = 0            # states received, the initial one included
        self.collecting_states = 0  # states that end a step (battery below full)

    def add_state(self, collecting: bool) -> None:
        """Count a received state; ``collecting`` is false for the initial (full) state."""
        self.states += 1
        self.collecting_states += bool(collecting)

    def add_rate(self, sum_rate: float) -> None:
        """Count a received ``/sum_rate``."""
        self.rates.append(float(sum_rate))

    @property
    def complete(self) -> bool:
        """Whether a rate has arrived for every state received."""
        return len(self.rates) >= self.states

    @property
    def paired_steps(self) -> int:
        """How many steps the tally covers."""
        return min(len(self.rates), self.collecting_states)

    @property
    def collected(self) -> float:
        """Collected data so far, bit/Hz."""
        count = self.paired_steps
        return self.step_s * float(sum(self.rates[len(self.rates) - count:])) if count else 0.0
