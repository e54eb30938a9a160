# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's flight phases as an explicit state machine: the one table of transitions.

:func:`check_transition` is the only judge of which phase may follow which, and
:class:`PhaseMachine` the only holder of the phase: the flight changes it through
:meth:`PhaseMachine.go`, so a phase the table does not allow is a bug found at once.
"""

from __future__ import annotations

import threading
from enum import Enum


class Phase(Enum):
    """Where the bridge is in a flight (the value is what diagnostics show)."""

    STARTING = "starting"
    CONNECTING = "connecting"
    WAITING_HEARTBEAT = "waiting for heartbeat"
    PREFLIGHT = "preflight"
    LINK_LOST = "link lost"
    SETTING_MODE = "setting mode"
    ARMING = "arming"
    TAKING_OFF = "taking off"
    HOLDING = "holding"
    FLYING = "flying"
    LANDING = "landing"
    LANDED = "landed"
    SUSPENDED = "suspended"
    DONE = "done"
    STOPPED = "stopped"


_P = Phase
#: Phases every phase may go to: the link can drop, shutdown can come at any time, and the
#: pilot or a failsafe can take the vehicle at any time.
_ANYWHERE = {_P.LINK_LOST, _P.STOPPED, _P.SUSPENDED, _P.CONNECTING}
_GETTING_READY = {_P.PREFLIGHT, _P.SETTING_MODE, _P.ARMING, _P.TAKING_OFF}
#: Where a take-off that failed (not ready to fly, arming refused, altitude not reached)
#: goes on: the vehicle is still on the ground, so the next goal may be a rest there, the
#: mission may end, or the take-off is tried again.
_TAKE_OFF_FAILED = _GETTING_READY | {_P.LANDED, _P.DONE}
TRANSITIONS: dict[Phase, set[Phase]] = {
    _P.STARTING: {_P.WAITING_HEARTBEAT},
    _P.CONNECTING: {_P.WAITING_HEARTBEAT},
    _P.LINK_LOST: {_P.WAITING_HEARTBEAT},
    _P.WAITING_HEARTBEAT: _GETTING_READY | {_P.HOLDING, _P.FLYING, _P.LANDED, _P.LANDING,
                                            _P.DONE},
    _P.PREFLIGHT: _TAKE_OFF_FAILED,
    _P.SETTING_MODE: _TAKE_OFF_FAILED,
    _P.ARMING: _TAKE_OFF_FAILED,
    _P.TAKING_OFF: _TAKE_OFF_FAILED | {_P.HOLDING, _P.FLYING},
    _P.HOLDING: {_P.FLYING, _P.LANDING, _P.HOLDING},
    _P.FLYING: {_P.FLYING, _P.HOLDING, _P.LANDING, _P.LANDED},
    # A landing not confirmed or not finished in time: the vehicle is flown on from there.
    _P.LANDING: _GETTING_READY | {_P.LANDED, _P.DONE, _P.FLYING, _P.HOLDING},
    _P.LANDED: _GETTING_READY | {_P.LANDED, _P.LANDING, _P.DONE},
    _P.SUSPENDED: _GETTING_READY | {_P.HOLDING, _P.FLYING, _P.LANDED, _P.LANDING, _P.DONE},
    _P.DONE: {_P.DONE},
    _P.STOPPED: {_P.STOPPED},
}
for _targets in TRANSITIONS.values():
    _targets |= _ANYWHERE
TRANSITIONS[_P.STOPPED] = {_P.STOPPED}
TRANSITIONS[_P.DONE] = {_P.DONE, _P.STOPPED, _P.LINK_LOST, _P.CONNECTING}


class PhaseError(RuntimeError):
    """A phase change the table does not allow (a bug in the flight code)."""


def check_transition(old: Phase, new: Phase) -> None:
    """Raise :class:`PhaseError` unless ``old -> new`` is in :data:`TRANSITIONS`."""
    if new not in TRANSITIONS[old]:
        raise PhaseError(f"phase {old.value!r} cannot go to {new.value!r}")


class PhaseMachine:
    """The bridge's current phase; it changes only along :data:`TRANSITIONS`."""

    def __init__(self, phase: Phase = Phase.STARTING):
        """Start in ``phase``."""
        self._lock = threading.Lock()
        self._phase = phase

    @property
    def phase(self) -> Phase:
        """The current phase."""
        return self._phase

    def go(self, new: Phase) -> bool:
        """Change to ``new`` (:class:`PhaseError` if the table forbids); ``True`` if changed."""
        with self._lock:
            if new == self._phase:
                return False
            check_transition(self._phase, new)
            self._phase = new
            return True
