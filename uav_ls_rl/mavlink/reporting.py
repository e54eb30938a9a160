# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What the bridge says: the log, status changes, errors, phases and completed steps."""

from __future__ import annotations

import logging

from uav_ls_rl.mavlink.link import now
from uav_ls_rl.mavlink.phases import Phase, check_transition


class ReportingMixin:
    """Reporting of :class:`~uav_ls_rl.mavlink.FlightController` (callbacks and the log)."""

    def _log(self, level: str, text: str) -> None:
        if self._log_fn is not None:
            self._log_fn(level, text)
        else:
            logging.getLogger("uav_ls_rl.mavlink").log(
                {"debug": 10, "info": 20, "warn": 30, "error": 40}.get(level, 20), text)

    def _emit_status(self) -> None:
        snap = self.telemetry()
        key = (snap.link_up, snap.mode, snap.armed, snap.phase, snap.suspended,
               snap.last_error, snap.error_active, snap.preflight, snap.failsafe,
               snap.failsafe_landing)
        if key != self._last_status_key:
            self._last_status_key = key
            self._call(self.on_status, snap)

    def _call(self, callback, *args) -> None:
        if callback is None:
            return
        try:
            callback(*args)
        except Exception as exc:  # a callback must never kill the flight thread
            self._log("error", f"callback failed: {exc!r}")

    def _set_phase(self, phase: Phase) -> None:
        if phase == self._phase:
            return
        check_transition(self._phase, phase)
        with self._lock:
            self._phase = phase
        if phase != self._logged_phase and phase != Phase.CONNECTING:
            self._logged_phase = phase   # a reconnect loop logs "link lost" once
            self._log("info", f"phase: {phase.value}")
        self._emit_status()

    def _error(self, text: str) -> None:
        if text == self._last_error and self._error_active:
            return   # the same failure again (a retry loop): said once is enough
        with self._lock:
            self._last_error = text
            self._error_active = True
        self._log("error", text)
        self._emit_status()

    def _clear_error(self) -> None:
        if self._error_active:
            with self._lock:
                self._error_active = False
            self._emit_status()

    def _report_step(self, kind: str) -> None:
        self._clear_error()
        with self._lock:
            self._last_step_time = now()
        with self._lock:
            snap = self._snapshot_locked(step=kind)
        self._call(self.on_step, snap)
