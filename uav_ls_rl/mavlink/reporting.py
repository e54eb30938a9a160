# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What the bridge says: the log, status changes, errors, phases and completed steps."""

from __future__ import annotations

import logging
from typing import Callable

from uav_ls_rl.mavlink.phases import Phase


class Reporter:
    """The log, the user's callbacks, and the last error; owns what it has said.

    ``snapshot(step)`` is the bridge's :class:`~uav_ls_rl.mavlink.telemetry.Telemetry`;
    ``callback(kind)`` the user's ``on_<kind>`` callback (``None``: none set).
    """

    def __init__(self, log: Callable[[str, str], None] | None, snapshot, callback):
        """``log(level, text)`` gets the log (default: the ``uav_ls_rl.mavlink`` logger)."""
        self._log_fn = log
        self._snapshot = snapshot
        self._callback = callback
        self._last_status_key = None
        self._logged_phase = Phase.STARTING
        self._last_error = ""
        self._error_active = False

    @property
    def last_error(self) -> str:
        """The last error said; it stays after it is cleared."""
        return self._last_error

    @property
    def error_active(self) -> bool:
        """Whether the last error still holds (no success since)."""
        return self._error_active

    def log(self, level: str, text: str) -> None:
        """Log ``text`` at ``level`` (``debug``, ``info``, ``warn``, ``error``)."""
        if self._log_fn is not None:
            self._log_fn(level, text)
        else:
            logging.getLogger("uav_ls_rl.mavlink").log(
                {"debug": 10, "info": 20, "warn": 30, "error": 40}.get(level, 20), text)

    def call(self, kind: str, *args) -> None:
        """Call the user's ``on_<kind>`` callback, if any; its failure is logged."""
        callback = self._callback(kind)
        if callback is None:
            return
        try:
            callback(*args)
        except Exception as exc:  # a callback must never kill the flight thread
            self.log("error", f"callback failed: {exc!r}")

    def tell(self, kind: str) -> None:
        """Call ``on_<kind>`` with the bridge's snapshot."""
        self.call(kind, self._snapshot(""))

    def status(self) -> None:
        """Call ``on_status`` when link, mode, armed, phase, error ... changed."""
        snap = self._snapshot("")
        key = (snap.link_up, snap.mode, snap.armed, snap.phase, snap.suspended,
               snap.last_error, snap.error_active, snap.preflight, snap.failsafe,
               snap.failsafe_landing)
        if key != self._last_status_key:
            self._last_status_key = key
            self.call("status", snap)

    def phase(self, phase: Phase) -> None:
        """The phase changed to ``phase``: log it (a reconnect loop once) and tell."""
        if phase != self._logged_phase and phase != Phase.CONNECTING:
            self._logged_phase = phase
            self.log("info", f"phase: {phase.value}")
        self.status()

    def error(self, text: str) -> None:
        """An error: log and tell it, once while the same error holds."""
        if text == self._last_error and self._error_active:
            return   # the same failure again (a retry loop): said once is enough
        self._last_error = text
        self._error_active = True
        self.log("error", text)
        self.status()

    def note_error(self, text: str) -> None:
        """Keep ``text`` as the last error without raising it (a retry that may succeed)."""
        self._last_error = text

    def clear_error(self) -> None:
        """Something succeeded: the last error no longer holds."""
        if self._error_active:
            self._error_active = False
            self.status()

    def step(self, kind: str) -> None:
        """A step is complete (``initial``, ``flying`` or ``landed``): call ``on_step``."""
        self.clear_error()
        self.call("step", self._snapshot(kind))
