# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What the vehicle tells the bridge: message intake and the :class:`Telemetry` snapshot.

The intake only records: it updates the vehicle's state through one dispatch table and
queues the events the flight judges (a HEARTBEAT, a STATUSTEXT); it never calls the flight's
decisions itself.
"""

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
            on_ground=self._on_ground_locked(), phase=self._phases.phase.value,
            suspended=self._authority.suspended, last_error=self._last_error,
            error_active=self._error_active, position_ned=self._position,
            battery_fraction=self._battery_fraction, voltage_v=self._voltage,
            current_a=self._current, statustext=self._statustext,
            target_ned=self._setpoints.target,
            step=step, heartbeats=self._hb_count, preflight=self._preflight_state,
            preflight_problems=self._preflight_problems, failsafe=self._failsafe,
            failsafe_landing=self._failsafe_landing)

    def _handle(self, msg) -> None:
        """Take one message in: update the vehicle's state, queue what the flight judges."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            self._on_heartbeat(msg, src)
            return
        if self._autopilot is None or src[0] != self._target_sys:
            return
        if kind in MISSION_MESSAGES:
            self._mission_inbox.append(msg)
            return
        handler = _INTAKE.get(kind)
        if handler is not None:
            handler(self, msg)

    def _on_ack(self, msg) -> None:
        self._commander.on_ack(msg.command, msg.result)

    def _on_position(self, msg) -> None:
        with self._lock:
            self._position = (msg.x, msg.y, msg.z)
        self._call(self.on_position, *self.config.mapping.from_ned(msg.x, msg.y, msg.z))

    def _on_battery(self, msg) -> None:
        """BATTERY_STATUS (battery 0) or, while none comes, SYS_STATUS."""
        from_status = msg.get_type() == "BATTERY_STATUS"
        if (msg.id != 0) if from_status else self._battery_from_status:
            return
        fraction, voltage, current = battery_reading(msg)
        with self._lock:
            if fraction is not None:
                self._battery_fraction = fraction
            if voltage is not None:
                self._voltage = voltage
            if current is not None:
                self._current = current
            self._battery_from_status |= from_status
        self._call(self.on_battery, self.telemetry())

    def _on_landed_state(self, msg) -> None:
        with self._lock:
            self._landed_state = msg.landed_state

    def _on_param(self, msg) -> None:
        value = (self._autopilot.param_value(msg.param_value, msg.param_type)
                 if self._autopilot else float(msg.param_value))
        with self._lock:
            self._params[str(msg.param_id).rstrip("\x00")] = value

    def _on_origin(self, msg) -> None:
        with self._lock:
            self._origin = (int(msg.latitude), int(msg.longitude))

    def _on_home(self, msg) -> None:
        with self._lock:
            self._home = (int(msg.latitude), int(msg.longitude), int(msg.altitude))

    def _recent_statustext(self) -> str:
        """The autopilot's STATUSTEXT of the last 3 s; empty when none."""
        return self._statustext if now() - self._statustext_time < 3.0 else ""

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
        self._vehicle_events.append(("statustext", text))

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
        self._vehicle_events.append(("heartbeat", was_armed))


def battery_reading(msg) -> tuple[float | None, float | None, float | None]:
    """``(fraction, volts, amps)`` of a BATTERY_STATUS or SYS_STATUS; ``None``: not sent."""
    if msg.get_type() == "BATTERY_STATUS":
        millivolts = msg.voltages[0] if msg.voltages and msg.voltages[0] != 0xFFFF else None
    else:
        millivolts = msg.voltage_battery if msg.voltage_battery not in (0, 0xFFFF) else None
    return (msg.battery_remaining / 100.0 if msg.battery_remaining >= 0 else None,
            millivolts / 1000.0 if millivolts is not None else None,
            msg.current_battery / 100.0 if msg.current_battery >= 0 else None)


#: The intake's dispatch table: message type -> the handler that takes it in.
_INTAKE = {
    "COMMAND_ACK": IntakeMixin._on_ack,
    "LOCAL_POSITION_NED": IntakeMixin._on_position,
    "BATTERY_STATUS": IntakeMixin._on_battery,
    "SYS_STATUS": IntakeMixin._on_battery,
    "EXTENDED_SYS_STATE": IntakeMixin._on_landed_state,
    "STATUSTEXT": IntakeMixin._on_statustext,
    "PARAM_VALUE": IntakeMixin._on_param,
    "GPS_GLOBAL_ORIGIN": IntakeMixin._on_origin,
    "HOME_POSITION": IntakeMixin._on_home,
}
