# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The vehicle as the bridge knows it: message intake through one dispatch table.

:class:`Vehicle` owns what the autopilot said (identity, mode, armed, position, battery,
landed state, parameters, origin, home, STATUSTEXT, mission messages). Its intake only
records: what the flight must judge or pass on (a HEARTBEAT, a STATUSTEXT, a position, a
battery report, a COMMAND_ACK) becomes an event in a queue that the flight drains between
pump steps; the intake never calls the flight.
"""

from __future__ import annotations

import math
import threading
from collections import deque

from uav_ls_rl.mavlink.autopilots import Autopilot, autopilot_for
from uav_ls_rl.mavlink.link import now
from uav_ls_rl.mavlink.telemetry import battery_reading, MISSION_MESSAGES
from uav_ls_rl.mavlink.wire import mavlink

#: What the autopilot's STATUSTEXT says when a failsafe of its own fires (lower case;
#: ArduCopter: "Battery Failsafe", "Battery 1 is low ...", "Max Alt fence breached",
#: "GCS Failsafe"); a text that says "cleared" names none.
FAILSAFE_TEXTS = (("battery", ("battery failsafe", "is low", "battery critical")),
                  ("GCS", ("gcs failsafe",)), ("fence", ("fence breach",)),
                  ("radio", ("radio failsafe",)), ("EKF", ("ekf failsafe", "ekf variance")))


class Vehicle:
    """What the autopilot said, and the events the flight judges; thread-safe to read."""

    def __init__(self, config, log):
        """``log(level, text)`` gets the autopilot's STATUSTEXT (each text once per 5 s)."""
        self._config = config
        self._log = log
        self._lock = threading.Lock()
        self._autopilot: Autopilot | None = None
        self._target = (0, 0)
        self._last_hb = -math.inf
        self._hb_count = 0
        self._custom_mode = -1
        self._base_mode = 0
        self._armed = False
        self._landed_state = mavlink.MAV_LANDED_STATE_UNDEFINED
        self._position: tuple[float, float, float] | None = None
        self._battery_fraction: float | None = None
        self._battery_from_status = False
        self._voltage: float | None = None
        self._current: float | None = None
        self._statustext = ""
        self._statustext_time = -math.inf
        self._statustext_seen: dict[str, float] = {}
        self._unsupported_told = False
        self._params: dict[str, float] = {}
        self._origin: tuple[int, int] | None = None
        self._home: tuple[int, int, int] | None = None   # lat, lon (1e-7), mm AMSL
        self._mission_inbox: deque = deque(maxlen=256)
        #: ``(kind, value)``: ("heartbeat", was_armed), ("statustext", text), ("position",
        #: ned), ("battery", None), ("ack", (command, result)), ("error", text).
        self._events: deque[tuple[str, object]] = deque()

    # ------------------------------------------------------------------ what it said

    @property
    def autopilot(self) -> Autopilot | None:
        """The autopilot found in the HEARTBEAT; ``None`` before it (or after a link loss)."""
        return self._autopilot

    @property
    def target(self) -> tuple[int, int]:
        """The vehicle's (system, component), the address of every message to it."""
        return self._target

    @property
    def armed(self) -> bool:
        """Armed, as the last HEARTBEAT says."""
        return self._armed

    @property
    def custom_mode(self) -> int:
        """The autopilot's custom mode (-1 before any HEARTBEAT)."""
        return self._custom_mode

    @property
    def heartbeats(self) -> int:
        """How many HEARTBEATs came."""
        return self._hb_count

    @property
    def position(self) -> tuple[float, float, float] | None:
        """The last LOCAL_POSITION_NED; ``None`` before one (or after a reconnect)."""
        return self._position

    @property
    def landed_state(self) -> int:
        """EXTENDED_SYS_STATE's landed state (UNDEFINED before one)."""
        return self._landed_state

    @property
    def origin(self) -> tuple[int, int] | None:
        """GPS_GLOBAL_ORIGIN latitude, longitude (1e-7 deg); ``None`` before one."""
        return self._origin

    @property
    def home(self) -> tuple[int, int, int] | None:
        """The last HOME_POSITION since :meth:`forget_home`; ``None`` before one."""
        return self._home

    @property
    def mode(self) -> str:
        """The mode's name (its number before the autopilot is known)."""
        return self._mode_name()

    def _mode_name(self) -> str:
        if self._autopilot is None:
            return str(self._custom_mode)
        return self._autopilot.mode_name(self._custom_mode, self._base_mode)

    def heartbeat_fresh(self) -> bool:
        """Whether the autopilot is known and its HEARTBEAT not older than the timeout."""
        return (self._autopilot is not None
                and now() - self._last_hb <= self._config.heartbeat_timeout_s)

    def in_guided(self) -> bool:
        """Whether the vehicle is in the mode the bridge flies in (GUIDED, OFFBOARD)."""
        return self._autopilot is not None and self._autopilot.is_guided(self._custom_mode)

    def on_ground(self) -> bool:
        """Disarmed, landed by EXTENDED_SYS_STATE, or (without it) below 1 m."""
        if not self._armed:
            return True
        if self._landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:
            return True
        if self._landed_state == mavlink.MAV_LANDED_STATE_UNDEFINED and self._position:
            return -self._position[2] < min(1.0, 0.2 * self._config.altitude_m)
        return False

    def recent_statustext(self) -> str:
        """The autopilot's STATUSTEXT of the last 3 s; empty when none."""
        return self._statustext if now() - self._statustext_time < 3.0 else ""

    def failsafe_named(self, window_s: float = 3.0) -> str:
        """The failsafe named by a STATUSTEXT of the last ``window_s``; empty when none."""
        t = now()
        for text, seen in list(self._statustext_seen.items()):
            lower = text.lower()
            if t - seen <= window_s and "cleared" not in lower:
                for name, phrases in FAILSAFE_TEXTS:
                    if any(phrase in lower for phrase in phrases):
                        return name
        return ""

    def has_params(self, names) -> bool:
        """Whether every one of ``names`` has come in a PARAM_VALUE."""
        with self._lock:
            return all(n in self._params for n in names)

    def param(self, name: str) -> float | None:
        """A parameter's value as read; ``None`` when it did not come."""
        with self._lock:
            return self._params.get(name)

    def telemetry_fields(self) -> dict:
        """The :class:`~uav_ls_rl.mavlink.telemetry.Telemetry` fields the vehicle knows."""
        with self._lock:
            return dict(autopilot=self._autopilot.name if self._autopilot else "",
                        mode=self._mode_name() if self._custom_mode >= 0 else "",
                        custom_mode=self._custom_mode, armed=self._armed,
                        on_ground=self.on_ground(), position_ned=self._position,
                        battery_fraction=self._battery_fraction, voltage_v=self._voltage,
                        current_a=self._current, statustext=self._statustext,
                        heartbeats=self._hb_count)

    # ------------------------------------------------------------------ what the flight resets

    def forget_link(self) -> None:
        """The link closed: the next HEARTBEAT names the vehicle again."""
        with self._lock:
            self._autopilot = None
            self._target = (0, 0)
            self._last_hb = -math.inf

    def forget_position(self) -> None:
        """After a reconnect: position and landed state are unknown until they come again."""
        with self._lock:
            self._position = None
            self._landed_state = mavlink.MAV_LANDED_STATE_UNDEFINED

    def forget_params(self) -> None:
        """Before a parameter read: forget the values read before."""
        with self._lock:
            self._params.clear()

    def forget_home(self) -> None:
        """Before a HOME_POSITION request: forget the one before."""
        with self._lock:
            self._home = None

    def next_event(self) -> tuple[str, object] | None:
        """The oldest event not yet judged; ``None`` when there is none."""
        return self._events.popleft() if self._events else None

    def clear_mission_inbox(self) -> None:
        """Drop the mission messages that came before a new transfer."""
        self._mission_inbox.clear()

    def take_mission_msg(self, kinds: tuple[str, ...], mission_type: int):
        """The next queued mission message of ``kinds`` for ``mission_type`` (``None``: none)."""
        while self._mission_inbox:
            msg = self._mission_inbox.popleft()
            if msg.get_type() in kinds and getattr(msg, "mission_type", 0) == mission_type:
                return msg
        return None

    # ------------------------------------------------------------------ intake

    def handle(self, msg) -> None:
        """Take one message in: update the vehicle's state, queue what the flight judges."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            self._on_heartbeat(msg, src)
            return
        if self._autopilot is None or src[0] != self._target[0]:
            return
        if kind in MISSION_MESSAGES:
            self._mission_inbox.append(msg)
            return
        handler = _INTAKE.get(kind)
        if handler is not None:
            handler(self, msg)

    def _on_ack(self, msg) -> None:
        self._events.append(("ack", (msg.command, msg.result)))

    def _on_position(self, msg) -> None:
        with self._lock:
            self._position = (msg.x, msg.y, msg.z)
        self._events.append(("position", self._position))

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
        self._events.append(("battery", None))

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
        self._events.append(("statustext", text))

    def _on_heartbeat(self, msg, src) -> None:
        if (msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID
                or msg.type in (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER)):
            return
        if self._autopilot is None or self._target[0] == 0:
            autopilot = autopilot_for(self._config.autopilot, msg.autopilot)
            if autopilot is None:
                if not self._unsupported_told:
                    self._unsupported_told = True
                    self._events.append(("error", f"unsupported autopilot {msg.autopilot} in "
                                         "HEARTBEAT (set autopilot:=ardupilot or px4)"))
                return
            with self._lock:
                self._autopilot = autopilot
                self._target = src
            self._log("info", f"vehicle {src[0]}/{src[1]} is {autopilot.name}")
        elif src != self._target:
            return
        was_armed = self._armed
        with self._lock:
            self._last_hb = now()
            self._hb_count += 1
            self._custom_mode = msg.custom_mode
            self._base_mode = msg.base_mode
            self._armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self._events.append(("heartbeat", was_armed))


#: The intake's dispatch table: message type -> the handler that takes it in.
_INTAKE = {
    "COMMAND_ACK": Vehicle._on_ack,
    "LOCAL_POSITION_NED": Vehicle._on_position,
    "BATTERY_STATUS": Vehicle._on_battery,
    "SYS_STATUS": Vehicle._on_battery,
    "EXTENDED_SYS_STATE": Vehicle._on_landed_state,
    "STATUSTEXT": Vehicle._on_statustext,
    "PARAM_VALUE": Vehicle._on_param,
    "GPS_GLOBAL_ORIGIN": Vehicle._on_origin,
    "HOME_POSITION": Vehicle._on_home,
}
