# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Commands to the autopilot: COMMAND_LONG with its COMMAND_ACK, retries and back-off."""

from __future__ import annotations

from uav_ls_rl.mavlink.link import LinkLost, now
from uav_ls_rl.mavlink.phases import Phase
from uav_ls_rl.mavlink.telemetry import TELEMETRY_RATES_HZ
from uav_ls_rl.mavlink.wire import mavlink

_FAILED_RESULTS = {mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED,
                   mavlink.MAV_RESULT_UNSUPPORTED, getattr(mavlink, "MAV_RESULT_CANCELLED", 6)}


class CommandFailed(Exception):
    """A command was refused or never acknowledged; the message says which and why."""

    def __init__(self, message: str, result: int | None = None):
        """Keep the MAV_RESULT (``None``: no ack) next to the message."""
        super().__init__(message)
        self.result = result


def command_name(command: int) -> str:
    """Name a command id (MAV_CMD_...), for messages a pilot can read."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD {command}"


def result_name(result: int | None) -> str:
    """Name an ack result (MAV_RESULT_...; ``None``: no ack came)."""
    if result is None:
        return "no COMMAND_ACK"
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry is not None else str(result)


class CommandsMixin:
    """Command sending of :class:`~uav_ls_rl.mavlink.FlightController`."""

    def _require_link(self) -> None:
        with self._lock:
            alive = self._link_up_locked()
        if not alive:
            raise LinkLost("no live HEARTBEAT")

    def _command(self, command: int, *params: float, retries: int | None = None) -> None:
        """Send COMMAND_LONG, wait for its COMMAND_ACK, retry with back-off.

        ACCEPTED returns; TEMPORARILY_REJECTED or no ack retries (waits 0.2, 0.4, 0.8 s
        ...); DENIED, FAILED, UNSUPPORTED or CANCELLED raise :class:`CommandFailed`.
        """
        name = command_name(command)
        attempts = retries if retries is not None else self.config.command_retries
        padded = (list(params) + [0.0] * 7)[:7]
        backoff = 0.2
        result = None
        for attempt in range(max(attempts, 1)):
            self._require_link()
            with self._lock:
                self._acks.pop(command, None)
            self._send("command_long_send", self._target_sys, self._target_comp, command,
                       min(attempt, 255), *padded)
            result = self._wait_ack(command)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                return
            if result in _FAILED_RESULTS:
                recent = now() - self._statustext_time < 3.0
                reason = f" ({self._statustext})" if recent and self._statustext else ""
                raise CommandFailed(f"{name} refused: {result_name(result)}{reason}", result)
            self._log("warn", f"{name}: {result_name(result)}, retrying in {backoff:.1f} s")
            self._pump(backoff)
            backoff = min(backoff * 2, 5.0)
        raise CommandFailed(f"{name} failed after {attempts} tries: {result_name(result)}",
                            result)

    def _wait_ack(self, command: int) -> int | None:
        end = now() + self.config.ack_timeout_s
        while now() < end:
            self._io_once(min(end - now(), 0.02))
            with self._lock:
                result = self._acks.pop(command, None)
            if result == mavlink.MAV_RESULT_IN_PROGRESS:
                end = now() + self.config.ack_timeout_s * 5
            elif result is not None:
                return result
        return None

    def _request_telemetry(self) -> None:
        """Ask for LOCAL_POSITION_NED, BATTERY_STATUS, SYS_STATUS, EXTENDED_SYS_STATE."""
        fallback = False
        for msg_id, hz in TELEMETRY_RATES_HZ.items():
            rate = hz or self.config.telemetry_rate_hz
            try:
                self._command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id),
                              1e6 / rate, retries=2)
            except CommandFailed as exc:
                self._log("warn", f"telemetry request for message {msg_id}: {exc}")
                fallback = True
        if fallback:
            self._send("request_data_stream_send", self._target_sys, self._target_comp,
                       mavlink.MAV_DATA_STREAM_ALL, int(self.config.telemetry_rate_hz), 1)

    def _in_guided(self) -> bool:
        return self._autopilot is not None and self._autopilot.is_guided(self._custom_mode)

    def _ensure_guided(self) -> None:
        """Request the guided mode until a fresh HEARTBEAT confirms it."""
        ap = self._autopilot
        for _ in range(5):
            if self._in_guided():
                return
            self._set_phase(Phase.SETTING_MODE)
            self._command(mavlink.MAV_CMD_DO_SET_MODE, *ap.guided_params())
            seen = self._hb_count
            # Confirm from a HEARTBEAT sent after the ack, not from an older one.
            if self._wait(lambda: self._hb_count >= seen + 1 and self._in_guided(),
                          max(2.5, 2.5 * self.config.heartbeat_timeout_s)):
                return
            self._log("warn", f"{ap.guided_name} acknowledged but HEARTBEAT shows "
                      f"{self.telemetry().mode}; requesting again")
        raise CommandFailed(f"{ap.guided_name} not confirmed by HEARTBEAT")
