# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Commands to the autopilot: COMMAND_LONG with its COMMAND_ACK, retries and back-off."""

from __future__ import annotations

import threading
from typing import Callable

from uav_ls_rl.mavlink.link import LinkLost, now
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


class Commander:
    """COMMAND_LONG and its COMMAND_ACK: the one owner of the acks still pending.

    The flight hands it each COMMAND_ACK the intake took in (:meth:`on_ack`); :meth:`command`
    sends, waits for the ack of its own command while pumping I/O, and retries with back-off.
    """

    def __init__(self, config, send: Callable[[int, int, list[float]], None],
                 io_once: Callable[[float], None], pump: Callable[[float], None],
                 link_up: Callable[[], bool], recent_text: Callable[[], str],
                 log: Callable[[str, str], None]):
        """``send(command, attempt, params)`` puts one COMMAND_LONG on the link.

        ``recent_text()`` is the autopilot's STATUSTEXT of the last seconds (empty: none),
        quoted when a command is refused.
        """
        self._config = config
        self._send = send
        self._io_once = io_once
        self._pump = pump
        self._link_up = link_up
        self._recent_text = recent_text
        self._log = log
        self._lock = threading.Lock()
        self._acks: dict[int, int] = {}

    def on_ack(self, command: int, result: int) -> None:
        """A COMMAND_ACK came."""
        with self._lock:
            self._acks[command] = result

    def command(self, command: int, *params: float, retries: int | None = None) -> None:
        """Send COMMAND_LONG, wait for its COMMAND_ACK, retry with back-off.

        ACCEPTED returns; TEMPORARILY_REJECTED or no ack retries (waits 0.2, 0.4, 0.8 s
        ...); DENIED, FAILED, UNSUPPORTED or CANCELLED raise :class:`CommandFailed`.
        """
        name = command_name(command)
        attempts = retries if retries is not None else self._config.command_retries
        padded = (list(params) + [0.0] * 7)[:7]
        backoff = 0.2
        result = None
        for attempt in range(max(attempts, 1)):
            if not self._link_up():
                raise LinkLost("no live HEARTBEAT")
            with self._lock:
                self._acks.pop(command, None)
            self._send(command, min(attempt, 255), padded)
            result = self._wait_ack(command)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                return
            if result in _FAILED_RESULTS:
                text = self._recent_text()
                reason = f" ({text})" if text else ""
                raise CommandFailed(f"{name} refused: {result_name(result)}{reason}", result)
            self._log("warn", f"{name}: {result_name(result)}, retrying in {backoff:.1f} s")
            self._pump(backoff)
            backoff = min(backoff * 2, 5.0)
        raise CommandFailed(f"{name} failed after {attempts} tries: {result_name(result)}",
                            result)

    def request_telemetry(self, fallback: Callable[[], None]) -> None:
        """Ask for LOCAL_POSITION_NED, BATTERY_STATUS, SYS_STATUS, EXTENDED_SYS_STATE.

        ``fallback()`` asks for all data streams the old way, when a request was refused.
        """
        refused = False
        for msg_id, hz in TELEMETRY_RATES_HZ.items():
            rate = hz or self._config.telemetry_rate_hz
            try:
                self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), 1e6 / rate,
                             retries=2)
            except CommandFailed as exc:
                self._log("warn", f"telemetry request for message {msg_id}: {exc}")
                refused = True
        if refused:
            fallback()

    def _wait_ack(self, command: int) -> int | None:
        end = now() + self._config.ack_timeout_s
        while now() < end:
            self._io_once(min(end - now(), 0.02))
            with self._lock:
                result = self._acks.pop(command, None)
            if result == mavlink.MAV_RESULT_IN_PROGRESS:
                end = now() + self._config.ack_timeout_s * 5
            elif result is not None:
                return result
        return None
