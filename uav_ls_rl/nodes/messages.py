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
    """Collected data from ``/sum_rate``, each rate paired with the state it answers.

    ``channel_node`` answers every state with one ``/sum_rate``, in order, and a step
    collects ``dt * sum_rate`` of the state it ends in: the initial state's rate is not
    collected. The rates of one ``channel_node`` form a *stream*, numbered one by one by
    their publication sequence number (where the numbers start depends on the
    middleware: only their differences count). A new
    stream (a new publisher, or a number that does not follow: the node was restarted, or
    answers were lost) may answer the latched history of states once more, so pairing by
    order alone would count steps twice. Pairing:

    * One stream of unknown start: rates published before this subscriber matched are
      missed at the *start* of the stream (reliable delivery loses nothing later), so the
      tally is ``dt`` times the sum of the last ``min(rates received, steps)`` rates.
    * When it is known which state the first stream's first rate answers
      (``first_stream_start``: the caller can tell in a fresh mission), each of its rates
      is paired by its number, whatever was missed at the end.
    * Several streams: the newest stream's rates answer the last states, once rates have
      stopped coming (the caller waits for that). Each state counts once; a state that no
      stream answers for sure makes the tally :attr:`incomplete`, and the figure covers
      :attr:`paired_steps` only: it never counts a step twice.
    """

    def __init__(self, step_s: float):
        self.step_s = step_s
        self.rates: list[float] = []
        self.states = 0            # states received, the initial one included
        self.collecting_states = 0  # states that end a step (battery below full)
        self.streams: list[list[tuple[int, float, int]]] = []   # [(number, rate, source)]
        self.first_stream_start: int | None = None   # state its first rate answers

    def add_state(self, collecting: bool) -> None:
        """Count a received state; ``collecting`` is false for the initial (full) state."""
        self.states += 1
        self.collecting_states += bool(collecting)

    def add_rate(self, sum_rate: float, sequence: int | None = None, source: int = 0) -> None:
        """Count a received ``/sum_rate``.

        ``sequence`` is its publication sequence number, ``source`` a number that changes
        whenever a new ``/sum_rate`` publisher appeared. A new source, or a number that
        does not follow the last one, starts a new stream.
        """
        self.rates.append(float(sum_rate))
        last = self.streams[-1][-1] if self.streams else None
        if sequence is None:   # the middleware does not number messages
            sequence = last[0] + 1 if last is not None and last[2] == source else 1
        if last is None or source != last[2] or sequence != last[0] + 1:
            self.streams.append([])
        self.streams[-1].append((int(sequence), float(sum_rate), source))

    @property
    def restarted(self) -> bool:
        """Whether rates came from more than one ``channel_node`` run."""
        return len(self.streams) > 1

    @property
    def complete(self) -> bool:
        """Whether a rate has arrived for every state received.

        After a restart no count tells; the caller waits until rates stop coming.
        """
        return not self.restarted and len(self.rates) >= self.states

    def _paired(self) -> dict[int, float]:
        """State index -> its rate, for the states whose rate is known for sure."""
        first = self.states - self.collecting_states   # index of the first collecting state
        if not self.restarted and self.first_stream_start is None:
            count = min(len(self.rates), self.collecting_states)
            return dict(zip(range(self.states - count, self.states),
                            self.rates[len(self.rates) - count:]))
        paired: dict[int, float] = {}
        if self.first_stream_start is not None:
            start = self.first_stream_start - self.streams[0][0][0]
            for sequence, rate, _ in self.streams[0]:
                paired.setdefault(start + sequence, rate)
            if not self.restarted:
                return {i: r for i, r in paired.items() if first <= i < self.states}
        newest = self.streams[-1]
        for index, (_, rate, _) in zip(range(self.states - len(newest), self.states), newest):
            paired.setdefault(index, rate)
        return {i: r for i, r in paired.items() if first <= i < self.states}

    def rates_by_state(self) -> dict[int, float]:
        """State index (0 = the initial state) -> its rate, where that is known for sure."""
        return dict(self._paired())

    @property
    def paired_steps(self) -> int:
        """How many steps the tally covers."""
        return len(self._paired())

    @property
    def incomplete(self) -> bool:
        """Whether some step's rate is missing from the tally."""
        return self.paired_steps < self.collecting_states

    @property
    def collected(self) -> float:
        """Collected data so far, bit/Hz."""
        paired = self._paired()
        return self.step_s * float(sum(paired[i] for i in sorted(paired))) if paired else 0.0
