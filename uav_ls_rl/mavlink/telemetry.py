# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What the vehicle tells the bridge: message intake and the :class:`Telemetry` snapshot."""

from __future__ import annotations

import math
from dataclasses import dataclass

from uav_ls_rl.mavlink.autopilots import autopilot_for
from uav_ls_rl.mavlink.link import now
from uav_ls_rl.mavlink.wire import mavlink

#: Telemetry the bridge asks for, message id -> rate in Hz (0 means the configured rate).
TELEMETRY_RATES_HZ = {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.0,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
}

#: Messages of the mission protocol the intake queues for the mission protocol's code.
MISSION_MESSAGES = ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK",
                    "MISSION_COUNT", "MISSION_ITEM_INT")


@dataclass(frozen=True)
class Telemetry:
    """A snapshot of what the bridge knows about the vehicle."""

    link_up: bool = False
    autopilot: str = ""
    mode: str = ""
    custom_mode: int = -1
    armed: bool = False
    on_ground: bool = True
    phase: str = "starting"
    suspended: str = ""
    last_error: str = ""
    error_active: bool = False
    position_ned: tuple[float, float, float] | None = None
    battery_fraction: float | None = None
    voltage_v: float | None = None
    current_a: float | None = None
    statustext: str = ""
    target_ned: tuple[float, float, float] | None = None
    #: For ``on_step``: ``initial`` (after the first take-off), ``flying`` or ``landed``.
    step: str = ""
    heartbeats: int = 0
    #: ``not run``, ``passed``, ``warned``, ``failed`` or ``off``; the violations, one a line.
    preflight: str = "not run"
    preflight_problems: tuple[str, ...] = ()
    #: The failsafe the autopilot took the vehicle for (``battery``, ``GCS``, ``fence``,
    #: ``policy quiet``), empty when none.
    failsafe: str = ""
    #: Once down after a failsafe: where it landed, against the nearest rally point.
    failsafe_landing: str = ""


class IntakeMixin:
    """Message intake of :class:`~uav_ls_rl.mavlink.FlightController`."""

    def _on_ground_locked(self) -> bool:
        if not self._armed:
            return True
        if self._landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:
            return True
        if self._landed_state == mavlink.MAV_LANDED_STATE_UNDEFINED and self._position:
            return -self._position[2] < min(1.0, 0.2 * self.config.altitude_m)
        return False

    def _mode_name(self, custom_mode: int, base_mode: int) -> str:
        if self._autopilot is None:
            return str(custom_mode)
        return self._autopilot.mode_name(custom_mode, base_mode)

    def _snapshot_locked(self, step: str = "") -> Telemetry:
        return Telemetry(
            link_up=self._link_up_locked(),
            autopilot=self._autopilot.name if self._autopilot else "",
            mode=self._mode_name(self._custom_mode, self._base_mode)
            if self._custom_mode >= 0 else "",
            custom_mode=self._custom_mode, armed=self._armed,
            on_ground=self._on_ground_locked(), phase=self._phase.value,
            suspended=self._suspended, last_error=self._last_error,
            error_active=self._error_active, position_ned=self._position,
            battery_fraction=self._battery_fraction, voltage_v=self._voltage,
            current_a=self._current, statustext=self._statustext, target_ned=self._stream,
            step=step, heartbeats=self._hb_count, preflight=self._preflight_state,
            preflight_problems=self._preflight_problems, failsafe=self._failsafe,
            failsafe_landing=self._failsafe_landing)

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            self._on_heartbeat(msg, src)
            return
        if self._autopilot is None or src[0] != self._target_sys:
            return
        if kind == "COMMAND_ACK":
            with self._lock:
                self._acks[msg.command] = msg.result
        elif kind == "LOCAL_POSITION_NED":
            with self._lock:
                self._position = (msg.x, msg.y, msg.z)
            self._call(self.on_position, *self.config.mapping.from_ned(msg.x, msg.y, msg.z))
        elif kind == "BATTERY_STATUS":
            if msg.id != 0:
                return
            with self._lock:
                if msg.battery_remaining >= 0:
                    self._battery_fraction = msg.battery_remaining / 100.0
                if msg.voltages and msg.voltages[0] != 0xFFFF:
                    self._voltage = msg.voltages[0] / 1000.0
                if msg.current_battery >= 0:
                    self._current = msg.current_battery / 100.0
                self._battery_from_status = True
            self._call(self.on_battery, self.telemetry())
        elif kind == "SYS_STATUS":
            if self._battery_from_status:
                return
            with self._lock:
                if msg.battery_remaining >= 0:
                    self._battery_fraction = msg.battery_remaining / 100.0
                if msg.voltage_battery not in (0, 0xFFFF):
                    self._voltage = msg.voltage_battery / 1000.0
                if msg.current_battery >= 0:
                    self._current = msg.current_battery / 100.0
            self._call(self.on_battery, self.telemetry())
        elif kind == "EXTENDED_SYS_STATE":
            with self._lock:
                self._landed_state = msg.landed_state
        elif kind == "STATUSTEXT":
            self._on_statustext(msg)
        elif kind == "PARAM_VALUE":
            value = (self._autopilot.param_value(msg.param_value, msg.param_type)
                     if self._autopilot else float(msg.param_value))
            with self._lock:
                self._params[str(msg.param_id).rstrip("\x00")] = value
        elif kind == "GPS_GLOBAL_ORIGIN":
            with self._lock:
                self._origin = (int(msg.latitude), int(msg.longitude))
        elif kind == "HOME_POSITION":
            with self._lock:
                self._home = (int(msg.latitude), int(msg.longitude), int(msg.altitude))
        elif kind in MISSION_MESSAGES:
            self._mission_inbox.append(msg)

    def _on_statustext(self, msg) -> None:
        text = str(msg.text).rstrip("\x00").strip()
        t = now()
        with self._lock:
            self._statustext = text
            self._statustext_time = t
        if t - self._statustext_seen.get(text, -math.inf) > 5.0:
            self._log("warn" if msg.severity <= mavlink.MAV_SEVERITY_WARNING else "info",
                      f"autopilot: {text}")
        self._statustext_seen[text] = t
        self._statustext_after_mode_change(text)

    def _on_heartbeat(self, msg, src) -> None:
        if (msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID
                or msg.type in (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER)):
            return
        if self._autopilot is None or self._target_sys == 0:
            autopilot = autopilot_for(self.config.autopilot, msg.autopilot)
            if autopilot is None:
                if not self._last_error.startswith("unsupported autopilot"):
                    self._error(f"unsupported autopilot {msg.autopilot} in HEARTBEAT "
                                "(set autopilot:=ardupilot or px4)")
                return
            with self._lock:
                self._autopilot = autopilot
                self._target_sys, self._target_comp = src
            self._log("info", f"vehicle {src[0]}/{src[1]} is {autopilot.name}")
        elif src != (self._target_sys, self._target_comp):
            return
        was_armed = self._armed
        with self._lock:
            self._last_hb = now()
            self._hb_count += 1
            self._custom_mode = msg.custom_mode
            self._base_mode = msg.base_mode
            self._armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self._watch_vehicle(was_armed)
        self._emit_status()
