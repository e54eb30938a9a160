# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Fly the policy's grid waypoints on an ArduPilot or PX4 autopilot over MAVLink.

No ROS in here: ``mavlink_bridge_node`` is a thin shell around :class:`FlightController`.

The controller owns one pymavlink connection and one worker thread. The thread does all
the MAVLink I/O (so the connection is never shared between threads) and runs the flight
as plain sequential code: wait for the vehicle's heartbeat, request telemetry, switch to
GUIDED (ArduPilot) or OFFBOARD (PX4), arm, take off, stream position targets, land. Every
wait pumps the link, sends our 1 Hz heartbeat and streams the current setpoint, and raises
:class:`LinkLost` when the vehicle's heartbeat stops; the thread then reconnects and
resumes holding without taking off again.

Frames: the grid has x east, y north, z up, and grid (0, 0) sits at the autopilot's local
origin plus ``(origin_north_m, origin_east_m)``; local NED is ``(north, east, -up)``.
"""

from __future__ import annotations

import errno
import logging
import math
import os
import select
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import UavState

# Speak MAVLink 2 from the first byte (ArduPilot and PX4 both do); set before the import.
os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

#: SET_POSITION_TARGET_LOCAL_NED type_mask: position only (ignore velocity,
#: acceleration, yaw and yaw rate).
POSITION_ONLY_MASK = 3576
ARDUPILOT_STABILIZE = 0
ARDUPILOT_GUIDED = 4
ARDUPILOT_LAND = 9
PX4_MAIN_AUTO = 4
PX4_MAIN_OFFBOARD = 6
PX4_SUB_AUTO_LAND = 6
AUTOPILOTS = ("auto", "ardupilot", "px4")

_FAILED_RESULTS = {mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED,
                   mavlink.MAV_RESULT_UNSUPPORTED}
_CANCELLED = getattr(mavlink, "MAV_RESULT_CANCELLED", 6)
_FAILED_RESULTS.add(_CANCELLED)

#: Telemetry the bridge asks for, message id -> rate in Hz (0 means the configured rate).
TELEMETRY_RATES_HZ = {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.0,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
}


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


# --------------------------------------------------------------------------- mapping


@dataclass(frozen=True)
class GridMapping:
    """Grid metres (x east, y north, z up) <-> the autopilot's local NED frame."""

    origin_north_m: float = 0.0
    origin_east_m: float = 0.0

    def to_ned(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """Local NED ``(north, east, down)`` of a grid point at height ``z``."""
        return (self.origin_north_m + y, self.origin_east_m + x, -z)

    def from_ned(self, north: float, east: float, down: float) -> tuple[float, float, float]:
        """Grid ``(x, y, z)`` of a local NED position."""
        return (east - self.origin_east_m, north - self.origin_north_m, -down)


def check_waypoint(size_m: float, cell_m: float, x: float, y: float,
                   z: float) -> tuple[float, float, float]:
    """Return the waypoint snapped to its grid point, or raise ``ValueError`` saying why not.

    A waypoint must be finite, inside the area, within 1 % of a cell of a grid point, and
    have ``z >= 0`` (``z == 0`` means land there, ``z > 0`` fly there).
    """
    for name, value in (("x", x), ("y", y), ("z", z)):
        if not math.isfinite(value):
            raise ValueError(f"{name} is not finite ({value})")
    if z < 0:
        raise ValueError(f"z must be >= 0 (0 lands), got {z}")
    tolerance = 0.01 * cell_m
    snapped = []
    for name, value in (("x", x), ("y", y)):
        if value < -tolerance or value > size_m + tolerance:
            raise ValueError(f"{name}={value} m is outside the area [0, {size_m}]")
        point = round(value / cell_m) * cell_m
        if abs(point - value) > tolerance:
            raise ValueError(f"{name}={value} m is not on the {cell_m} m grid")
        snapped.append(float(point))
    return snapped[0], snapped[1], float(z)


def snap_to_grid(x: float, y: float, cell_m: float, grid_points: int) -> tuple[float, float]:
    """Return the nearest grid point to a position, clamped to the grid."""
    ix = min(max(int(round(x / cell_m)), 0), grid_points - 1)
    iy = min(max(int(round(y / cell_m)), 0), grid_points - 1)
    return ix * cell_m, iy * cell_m


# --------------------------------------------------------------------------- fcu_url


@dataclass(frozen=True)
class FcuUrl:
    """A validated ``fcu_url``: ``tcp:``/``tcpin:``/``udpin:``/``udpout:``/``udp:`` or serial."""

    text: str
    kind: str          # tcp, tcpin, udpin, udpout, serial
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def is_tcp_client(self) -> bool:
        """A TCP client connection (the autopilot or SITL listens)."""
        return self.kind == "tcp"

    def open(self, source_system: int, source_component: int):
        """Open the pymavlink connection (one attempt; raises ``OSError`` on failure)."""
        common = dict(source_system=source_system, source_component=source_component)
        if self.kind == "serial":
            return mavutil.mavlink_connection(self.device, baud=self.baud, **common)
        address = f"{self.host}:{self.port}"
        if self.kind == "tcp":
            return mavutil.mavlink_connection("tcp:" + address, retries=0, **common)
        return mavutil.mavlink_connection(f"{self.kind}:{address}", **common)


_NET_KINDS = {"tcp": "tcp", "tcpin": "tcpin", "udpin": "udpin", "udpout": "udpout",
              "udp": "udpin"}
_URL_HELP = ("expected tcp:HOST:PORT, tcpin:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT "
             "or a serial device /dev/...[,BAUD]")


def parse_fcu_url(text: str) -> FcuUrl:
    """Validate an ``fcu_url``; a :class:`UserError` says what is wrong in one line."""
    text = str(text).strip()

    def bad(reason: str) -> UserError:
        return UserError(f"fcu_url {text!r}: {reason}; {_URL_HELP}")

    if not text:
        raise bad("empty")
    scheme, sep, rest = text.partition(":")
    if sep and scheme in _NET_KINDS:
        host, sep2, port_text = rest.rpartition(":")
        if not sep2 or not host:
            raise bad("missing HOST:PORT")
        try:
            port = int(port_text)
        except ValueError:
            raise bad(f"port {port_text!r} is not a number") from None
        if not 1 <= port <= 65535:
            raise bad(f"port {port} is outside 1..65535")
        try:
            socket.getaddrinfo(host, port, socket.AF_INET)
        except (socket.gaierror, UnicodeError):
            raise bad(f"unknown host {host!r}") from None
        return FcuUrl(text, _NET_KINDS[scheme], host=host, port=port)
    if text.startswith("/dev/") or text.upper().startswith("COM"):
        device, _, baud_text = text.partition(",")
        baud = 115200
        if baud_text:
            try:
                baud = int(baud_text)
            except ValueError:
                raise bad(f"baud {baud_text!r} is not a number") from None
            if baud <= 0:
                raise bad(f"baud {baud} must be positive")
        return FcuUrl(text, "serial", device=device, baud=baud)
    raise bad(f"unknown scheme {scheme!r}" if sep else "not a URL")


# --------------------------------------------------------------------------- autopilots


class Autopilot:
    """What differs between ArduPilot and PX4: mode numbers and the take-off sequence."""

    name = "unknown"
    #: PX4 needs setpoints streaming before OFFBOARD and takes off from them.
    takeoff_by_setpoint = False

    def is_guided(self, custom_mode: int) -> bool:
        """Whether the vehicle is in the mode that follows our position targets."""
        raise NotImplementedError

    def is_landing(self, custom_mode: int) -> bool:
        """Whether the vehicle is in its land mode."""
        raise NotImplementedError

    def guided_params(self) -> tuple[float, float, float]:
        """MAV_CMD_DO_SET_MODE params 1..3 for the guided mode."""
        raise NotImplementedError

    def guided_name(self) -> str:
        """Name the guided mode as a pilot calls it."""
        raise NotImplementedError


class ArduPilot(Autopilot):
    """ArduCopter: custom_mode is the flight mode number (GUIDED 4, LAND 9)."""

    name = "ardupilot"

    def is_guided(self, custom_mode: int) -> bool:  # noqa: D102
        return custom_mode == ARDUPILOT_GUIDED

    def is_landing(self, custom_mode: int) -> bool:  # noqa: D102
        return custom_mode == ARDUPILOT_LAND

    def guided_params(self) -> tuple[float, float, float]:  # noqa: D102
        return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(ARDUPILOT_GUIDED), 0.0)

    def guided_name(self) -> str:  # noqa: D102
        return "GUIDED"


class Px4(Autopilot):
    """PX4: custom_mode carries the main mode in bits 16..23, the sub mode in 24..31."""

    name = "px4"
    takeoff_by_setpoint = True

    def is_guided(self, custom_mode: int) -> bool:  # noqa: D102
        return (custom_mode >> 16) & 0xFF == PX4_MAIN_OFFBOARD

    def is_landing(self, custom_mode: int) -> bool:  # noqa: D102
        return ((custom_mode >> 16) & 0xFF == PX4_MAIN_AUTO
                and (custom_mode >> 24) & 0xFF == PX4_SUB_AUTO_LAND)

    def guided_params(self) -> tuple[float, float, float]:  # noqa: D102
        return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(PX4_MAIN_OFFBOARD), 0.0)

    def guided_name(self) -> str:  # noqa: D102
        return "OFFBOARD"


def autopilot_from_heartbeat(autopilot_field: int) -> Autopilot | None:
    """Pick the autopilot from a HEARTBEAT's ``autopilot`` field (``None``: unsupported)."""
    if autopilot_field == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ArduPilot()
    if autopilot_field == mavlink.MAV_AUTOPILOT_PX4:
        return Px4()
    return None


def mode_name(autopilot: Autopilot | None, custom_mode: int, base_mode: int) -> str:
    """Name a flight mode readably (pymavlink's tables), for diagnostics."""
    if autopilot is None:
        return str(custom_mode)
    ap_field = (mavlink.MAV_AUTOPILOT_PX4 if isinstance(autopilot, Px4)
                else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    msg = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, ap_field, base_mode,
                                            custom_mode, 0, 3)
    try:
        return mavutil.mode_string_v10(msg)
    except Exception:  # pragma: no cover - pymavlink table gaps
        return str(custom_mode)


# --------------------------------------------------------------------------- controller


class LinkLost(Exception):
    """The vehicle's heartbeat stopped or the connection closed."""


class CommandFailed(Exception):
    """A command was refused or never acknowledged; the message says which and why."""

    def __init__(self, message: str, result: int | None = None):
        """Keep the MAV_RESULT (``None``: no ack) next to the message."""
        super().__init__(message)
        self.result = result


class _Stopping(Exception):
    """Shutdown was requested; unwinds the flight code to the exit sequence."""


@dataclass
class BridgeConfig:
    """Everything the controller needs; the node fills it from ROS parameters."""

    fcu_url: str = "udpin:0.0.0.0:14550"
    autopilot: str = "auto"
    altitude_m: float = 40.0
    mapping: GridMapping = field(default_factory=GridMapping)
    acceptance_radius_m: float = 2.0
    heartbeat_timeout_s: float = 3.0
    setpoint_rate_hz: float = 10.0
    land_on_exit: bool = True
    #: A step (a waypoint, or a stay) is complete once reached and this long after it came.
    min_step_s: float = 0.0
    arm_retry_s: float = 3.0
    arm_timeout_s: float = 120.0
    ack_timeout_s: float = 1.0
    command_retries: int = 4
    connect_timeout_s: float = 10.0
    reconnect_max_s: float = 5.0
    takeoff_timeout_s: float = 90.0
    land_timeout_s: float = 180.0
    telemetry_rate_hz: float = 10.0
    source_system: int = 255
    source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER

    def validate(self) -> FcuUrl:
        """Check the values a user sets; return the parsed URL (``UserError`` if bad)."""
        url = parse_fcu_url(self.fcu_url)
        if self.autopilot not in AUTOPILOTS:
            raise UserError(f"autopilot {self.autopilot!r}: expected one of {AUTOPILOTS}")
        if self.setpoint_rate_hz < 2:
            raise UserError(f"setpoint_rate_hz {self.setpoint_rate_hz}: must be >= 2")
        for name in ("altitude_m", "acceptance_radius_m", "heartbeat_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise UserError(f"{name} {value}: must be a positive number")
        return url


@dataclass(frozen=True)
class Goal:
    """A waypoint in local NED, numbered so the flight code sees when it changes."""

    seq: int
    north: float
    east: float
    down: float
    land: bool
    received: float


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


def _now() -> float:
    return time.monotonic()


class FlightController:
    """The flight, as a plain object with a worker thread; thread-safe public methods.

    Callbacks (called from the worker thread; keep them short): ``on_position(x, y, z)`` in
    grid metres at each LOCAL_POSITION_NED, ``on_battery(Telemetry)`` at each battery
    report, ``on_status(Telemetry)`` when link, mode, armed, phase or error change, and
    ``on_step(Telemetry)`` when a step is complete (a waypoint reached, a landing done, or a
    stay held for ``min_step_s``; also once after the first take-off).
    """

    def __init__(self, config: BridgeConfig, log: Callable[[str, str], None] | None = None):
        """Validate the config (``UserError`` if bad); ``log(level, text)`` gets the log."""
        self.config = config
        self.url = config.validate()
        self._log_fn = log
        self.on_position: Callable[[float, float, float], None] | None = None
        self.on_battery: Callable[[Telemetry], None] | None = None
        self.on_status: Callable[[Telemetry], None] | None = None
        self.on_step: Callable[[Telemetry], None] | None = None

        self._lock = threading.Lock()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._thread: threading.Thread | None = None
        self._stop_requested = False
        self._land_on_stop = config.land_on_exit
        self._exiting = False

        self._conn = None
        self._eof = False
        self._autopilot: Autopilot | None = None
        self._target_sys = 0
        self._target_comp = 0
        self._last_hb = -math.inf
        self._hb_count = 0
        self._sent_hb = -math.inf
        self._custom_mode = -1
        self._base_mode = 0
        self._armed = False
        self._landed_state = mavlink.MAV_LANDED_STATE_UNDEFINED
        self._position: tuple[float, float, float] | None = None
        self._battery_fraction: float | None = None
        self._battery_from_status = False
        self._voltage: float | None = None
        self._current: float | None = None
        self._acks: dict[int, int] = {}
        self._statustext = ""
        self._statustext_time = -math.inf
        self._statustext_seen: dict[str, float] = {}
        self._phase = "starting"
        self._logged_phase = ""
        self._suspended = ""
        self._controlling = False
        self._last_error = ""
        self._error_active = False
        self._goal: Goal | None = None
        self._goal_seq = 0
        self._stream: tuple[float, float, float] | None = None
        self._stream_sent = -math.inf
        self._hold: tuple[float, float, float] | None = None
        self._last_status_key = None
        self._start_time = _now()
        self.setpoints_sent = 0

    # ------------------------------------------------------------------ public API

    def start(self) -> None:
        """Open the link (listening or serial URLs fail here, as ``UserError``) and fly."""
        if not self.url.is_tcp_client:
            try:
                self._open()
            except ImportError as exc:   # pyserial is only needed for serial links
                raise UserError(f"fcu_url {self.url.text!r}: serial links need pyserial "
                                f"(pip install pyserial): {exc}") from None
            except OSError as exc:
                raise UserError(f"fcu_url {self.url.text!r}: cannot open "
                                f"({exc.strerror or exc})") from None
        self._thread = threading.Thread(target=self._run, name="mavlink_bridge", daemon=True)
        self._thread.start()

    def set_goal(self, x: float, y: float, z: float) -> bool:
        """Fly to grid point ``(x, y)`` (``z > 0``) or land there (``z == 0``).

        Returns ``False`` (the waypoint is dropped) while there is no live heartbeat: the
        bridge takes no new targets on a dead link.
        """
        with self._lock:
            if not self._link_up_locked():
                return False
            north, east, _ = self.config.mapping.to_ned(x, y, 0.0)
            self._goal_seq += 1
            self._goal = Goal(self._goal_seq, north, east, -self.config.altitude_m,
                              z <= 0.0, _now())
        self._wake()
        return True

    def telemetry(self) -> Telemetry:
        """Return a consistent snapshot of the vehicle and the bridge."""
        with self._lock:
            return self._snapshot_locked()

    def shutdown(self, land: bool | None = None, timeout_s: float = 30.0) -> None:
        """Stop the bridge; land first if flying (``land`` defaults to ``land_on_exit``)."""
        with self._lock:
            self._stop_requested = True
            if land is not None:
                self._land_on_stop = land
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                self._log("error", "bridge thread did not stop in time")
        else:
            self._close()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_r = self._wake_w = -1

    @property
    def running(self) -> bool:
        """Whether the worker thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    # ------------------------------------------------------------------ helpers

    def _log(self, level: str, text: str) -> None:
        if self._log_fn is not None:
            self._log_fn(level, text)
        else:
            logging.getLogger("uav_ls_rl.mavlink_bridge").log(
                {"debug": 10, "info": 20, "warn": 30, "error": 40}.get(level, 20), text)

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def _link_up_locked(self) -> bool:
        return (self._conn is not None and not self._eof and self._autopilot is not None
                and _now() - self._last_hb <= self.config.heartbeat_timeout_s)

    def _on_ground_locked(self) -> bool:
        if not self._armed:
            return True
        if self._landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:
            return True
        if self._landed_state == mavlink.MAV_LANDED_STATE_UNDEFINED and self._position:
            return -self._position[2] < min(1.0, 0.2 * self.config.altitude_m)
        return False

    def _snapshot_locked(self) -> Telemetry:
        return Telemetry(
            link_up=self._link_up_locked(),
            autopilot=self._autopilot.name if self._autopilot else "",
            mode=mode_name(self._autopilot, self._custom_mode, self._base_mode)
            if self._custom_mode >= 0 else "",
            custom_mode=self._custom_mode, armed=self._armed,
            on_ground=self._on_ground_locked(), phase=self._phase,
            suspended=self._suspended, last_error=self._last_error,
            error_active=self._error_active, position_ned=self._position,
            battery_fraction=self._battery_fraction, voltage_v=self._voltage,
            current_a=self._current, statustext=self._statustext, target_ned=self._stream)

    def _emit_status(self) -> None:
        snap = self.telemetry()
        key = (snap.link_up, snap.mode, snap.armed, snap.phase, snap.suspended,
               snap.last_error, snap.error_active)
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

    def _set_phase(self, phase: str) -> None:
        if phase != self._phase:
            with self._lock:
                self._phase = phase
            if phase != self._logged_phase and phase != "connecting":
                self._logged_phase = phase   # a reconnect loop logs "link lost" once
                self._log("info", f"phase: {phase}")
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

    # ------------------------------------------------------------------ connection

    def _open(self) -> None:
        conn = self.url.open(self.config.source_system, self.config.source_component)
        # pymavlink prints and retries by itself on EOF; we reconnect ourselves instead.
        conn.handle_eof = self._mark_eof
        conn.handle_disconnect = self._mark_eof
        with self._lock:
            self._conn = conn
            self._eof = False

    def _mark_eof(self) -> None:
        self._eof = True

    def _close(self) -> None:
        with self._lock:
            conn, self._conn = self._conn, None
            self._autopilot = None
            self._target_sys = self._target_comp = 0
            self._last_hb = -math.inf
        if conn is not None:
            try:
                conn.close()
            except OSError:
                pass

    def _send(self, fn_name: str, *args) -> None:
        conn = self._conn
        if conn is None:
            raise LinkLost("not connected")
        try:
            getattr(conn.mav, fn_name)(*args)
        except OSError as exc:
            if exc.errno in (errno.ECONNREFUSED,) and not self.url.is_tcp_client:
                return  # UDP peer not up yet: nothing to do but try again later
            raise LinkLost(f"send failed: {exc}") from None

    def _send_heartbeat(self) -> None:
        self._send("heartbeat_send", mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                   mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
        self._sent_hb = _now()

    def _send_setpoint(self, ned: tuple[float, float, float]) -> None:
        boot_ms = int((_now() - self._start_time) * 1000) & 0xFFFFFFFF
        self._send("set_position_target_local_ned_send", boot_ms, self._target_sys,
                   self._target_comp, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY_MASK,
                   ned[0], ned[1], ned[2], 0, 0, 0, 0, 0, 0, 0, 0)
        self._stream_sent = _now()
        self.setpoints_sent += 1

    # ------------------------------------------------------------------ message intake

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
            with self._lock:
                if not self._battery_from_status and msg.battery_remaining >= 0:
                    self._battery_fraction = msg.battery_remaining / 100.0
                if not self._battery_from_status:
                    if msg.voltage_battery not in (0, 0xFFFF):
                        self._voltage = msg.voltage_battery / 1000.0
                    if msg.current_battery >= 0:
                        self._current = msg.current_battery / 100.0
            if not self._battery_from_status:
                self._call(self.on_battery, self.telemetry())
        elif kind == "EXTENDED_SYS_STATE":
            with self._lock:
                self._landed_state = msg.landed_state
        elif kind == "STATUSTEXT":
            text = str(msg.text).rstrip("\x00").strip()
            now = _now()
            with self._lock:
                self._statustext = text
                self._statustext_time = now
            if now - self._statustext_seen.get(text, -math.inf) > 5.0:
                self._log("warn" if msg.severity <= mavlink.MAV_SEVERITY_WARNING else "info",
                          f"autopilot: {text}")
            self._statustext_seen[text] = now

    def _on_heartbeat(self, msg, src) -> None:
        if (msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID
                or msg.type in (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER)):
            return
        if self._autopilot is None or self._target_sys == 0:
            if self.config.autopilot == "ardupilot":
                autopilot = ArduPilot()
            elif self.config.autopilot == "px4":
                autopilot = Px4()
            else:
                autopilot = autopilot_from_heartbeat(msg.autopilot)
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
        was_guided = self._autopilot.is_guided(self._custom_mode)
        with self._lock:
            self._last_hb = _now()
            self._hb_count += 1
            self._custom_mode = msg.custom_mode
            self._base_mode = msg.base_mode
            self._armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        guided = self._autopilot.is_guided(msg.custom_mode)
        if self._controlling and was_guided and not guided and not self._suspended:
            mode = mode_name(self._autopilot, msg.custom_mode, msg.base_mode)
            self._suspend(f"mode changed to {mode} by the pilot or a failsafe")
        elif self._suspended and guided:
            self._log("info", f"{self._autopilot.guided_name()} selected again: resuming")
            with self._lock:
                self._suspended = ""
        self._emit_status()

    # ------------------------------------------------------------------ the pump

    def _pump(self, duration: float) -> None:
        """Do I/O for ``duration`` seconds (at least once)."""
        end = _now() + duration
        while True:
            self._io_once(min(max(end - _now(), 0.0), 0.02))
            if _now() >= end:
                return

    def _wait(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Pump until ``predicate()`` holds or ``timeout`` passes; return whether it held."""
        end = _now() + timeout
        while not predicate():
            if _now() >= end:
                return False
            self._io_once(min(end - _now(), 0.02))
        return True

    def _io_once(self, timeout: float) -> None:
        if self._stop_requested and not self._exiting:
            raise _Stopping()
        conn = self._conn
        if conn is None:
            raise LinkLost("not connected")
        fds = [self._wake_r]
        fd = getattr(conn, "fd", None)
        if isinstance(fd, int) and fd >= 0:
            fds.append(fd)
        try:
            ready, _, _ = select.select(fds, [], [], max(timeout, 0.0))
        except (OSError, ValueError):
            ready = []
        if self._wake_r in ready:
            try:
                os.read(self._wake_r, 4096)
            except OSError:
                pass
        for _ in range(200):
            try:
                msg = conn.recv_msg()
            except OSError as exc:
                if self.url.is_tcp_client or self.url.kind == "tcpin":
                    raise LinkLost(f"receive failed: {exc}") from None
                break  # UDP: an ICMP "port unreachable" from a peer not up yet
            if msg is None:
                break
            self._handle(msg)
        if self._eof:
            raise LinkLost("connection closed by the autopilot")
        now = _now()
        if now - self._sent_hb >= 1.0:
            self._send_heartbeat()
        if self._autopilot is not None and now - self._last_hb > self.config.heartbeat_timeout_s:
            raise LinkLost(f"no HEARTBEAT for {self.config.heartbeat_timeout_s:g} s")
        self._stream_tick(now)

    def _stream_tick(self, now: float) -> None:
        with self._lock:
            target = self._stream
            goal = self._goal
        if target is None:
            return
        reached = self._distance(target) <= self.config.acceptance_radius_m
        rate = self.config.setpoint_rate_hz
        if reached and not (self._autopilot and self._autopilot.takeoff_by_setpoint):
            rate = 1.0  # ArduPilot holds the last target by itself; PX4 needs the stream
        if now - self._stream_sent >= 1.0 / rate:
            self._send_setpoint(target)
        self._check_step(goal, target, reached, now)

    def _distance(self, ned: tuple[float, float, float]) -> float:
        position = self._position
        if position is None:
            return math.inf
        return math.dist(position, ned)

    # ------------------------------------------------------------------ steps

    def _check_step(self, goal: Goal | None, target, reached: bool, now: float) -> None:
        key = goal.seq if goal is not None else 0
        if key == self._step_done or not reached or self._phase not in ("flying", "holding"):
            return
        if goal is not None and goal.land:
            return
        received = goal.received if goal is not None else 0.0
        if now - received < self.config.min_step_s:
            return
        self._step_done = key
        self._clear_error()
        self._call(self.on_step, self.telemetry())

    _step_done = -1

    # ------------------------------------------------------------------ commands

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
                recent = _now() - self._statustext_time < 3.0
                reason = f" ({self._statustext})" if recent and self._statustext else ""
                raise CommandFailed(f"{name} refused: {result_name(result)}{reason}", result)
            self._log("warn", f"{name}: {result_name(result)}, retrying in {backoff:.1f} s")
            self._pump(backoff)
            backoff = min(backoff * 2, 5.0)
        raise CommandFailed(f"{name} failed after {attempts} tries: {result_name(result)}",
                            result)

    def _wait_ack(self, command: int) -> int | None:
        end = _now() + self.config.ack_timeout_s
        while _now() < end:
            self._io_once(min(end - _now(), 0.02))
            with self._lock:
                result = self._acks.pop(command, None)
            if result == mavlink.MAV_RESULT_IN_PROGRESS:
                end = _now() + self.config.ack_timeout_s * 5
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

    # ------------------------------------------------------------------ flight steps

    def _in_guided(self) -> bool:
        return self._autopilot is not None and self._autopilot.is_guided(self._custom_mode)

    def _ensure_guided(self) -> None:
        """Request the guided mode until a fresh HEARTBEAT confirms it."""
        ap = self._autopilot
        for _ in range(5):
            if self._in_guided():
                return
            self._set_phase(f"setting {ap.guided_name()}")
            self._command(mavlink.MAV_CMD_DO_SET_MODE, *ap.guided_params())
            seen = self._hb_count
            # Confirm from a HEARTBEAT sent after the ack, not from an older one.
            if self._wait(lambda: self._hb_count >= seen + 1 and self._in_guided(),
                          max(2.5, 2.5 * self.config.heartbeat_timeout_s)):
                return
            self._log("warn", f"{ap.guided_name()} acknowledged but HEARTBEAT shows "
                      f"{self.telemetry().mode}; requesting again")
        raise CommandFailed(f"{ap.guided_name()} not confirmed by HEARTBEAT")

    def _airborne(self) -> bool:
        with self._lock:
            return not self._on_ground_locked()

    def _wait_position(self) -> tuple[float, float, float]:
        if not self._wait(lambda: self._position is not None, 5.0):
            raise CommandFailed("no LOCAL_POSITION_NED from the autopilot")
        return self._position

    def _ensure_airborne(self) -> None:
        """On the ground: guided mode, arm (retrying while not ready) and take off."""
        if self._airborne():
            if self._in_guided():
                self._controlling = True
            elif not self._suspended:
                # Flying in another mode (after a reconnect): the pilot or a failsafe has it.
                self._suspend(f"flying in {self.telemetry().mode}")
            return
        ap = self._autopilot
        with self._lock:
            self._controlling = False
        hold = None
        # A SITL needs half a minute after boot (no position estimate, GUIDED refused or
        # lost, arming refused): every step of getting ready is retried until arm_timeout_s.
        deadline = _now() + self.config.arm_timeout_s
        while True:
            try:
                if hold is None:
                    north, east, _ = self._wait_position()
                    hold = (north, east, -self.config.altitude_m)
                    with self._lock:
                        self._hold = hold
                        self._stream = hold if ap.takeoff_by_setpoint else None
                    if ap.takeoff_by_setpoint:   # PX4 refuses OFFBOARD without a stream
                        self._pump(0.5)
                self._ensure_guided()
                if not self._armed:
                    self._set_phase("arming")
                    self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, retries=1)
                    self._wait(lambda: self._armed,
                               max(2.5, 2 * self.config.heartbeat_timeout_s))
            except CommandFailed as exc:
                if _now() > deadline:
                    raise CommandFailed(f"not ready to fly after "
                                        f"{self.config.arm_timeout_s:g} s: {exc}") from None
                with self._lock:
                    self._last_error = f"arming: {exc}"
                self._log("warn", f"not ready to arm: {exc}; retrying in "
                          f"{self.config.arm_retry_s:g} s")
                self._pump(self.config.arm_retry_s)
                continue
            if self._armed and self._in_guided():
                break
            if _now() > deadline:
                raise CommandFailed("could not arm in the guided mode")
        self._set_phase("taking off")
        if not ap.takeoff_by_setpoint:
            for attempt in range(3):
                try:
                    self._command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0,
                                  self.config.altitude_m)
                    break
                except CommandFailed:
                    if attempt == 2 or self._in_guided() or not self._armed:
                        raise
                    self._ensure_guided()   # the mode fell back after arming
        ok = self._wait(lambda: self._position is not None
                        and -self._position[2] >= self.config.altitude_m
                        - self.config.acceptance_radius_m, self.config.takeoff_timeout_s)
        if not ok:
            raise CommandFailed(f"take-off did not reach {self.config.altitude_m:g} m")
        if not self._in_guided():
            self._suspend(f"mode changed to {self.telemetry().mode} during take-off")
            return
        with self._lock:
            self._stream = hold
            self._controlling = True
        self._log("info", f"airborne at {self.config.altitude_m:g} m")

    def _suspend(self, reason: str) -> None:
        """Stop commanding: the pilot or a failsafe has the vehicle; never take it back."""
        with self._lock:
            self._suspended = reason
            self._stream = None
            self._controlling = False
        self._log("warn", f"suspended: {reason}; no targets until "
                  f"{self._autopilot.guided_name()} is selected again")
        self._emit_status()

    def _fly(self) -> None:
        """Follow the goals until shutdown or link loss."""
        while True:
            try:
                self._fly_once()
            except CommandFailed as exc:
                with self._lock:
                    self._stream = self._stream if self._controlling else None
                self._error(str(exc))
                self._pump(max(self.config.arm_retry_s, 1.0))

    def _fly_once(self) -> None:
        if self._suspended:
            self._set_phase("suspended")
            self._pump(0.1)
            return
        goal = self._goal
        if goal is not None and goal.land:
            self._land_at(goal)
            return
        self._ensure_airborne()   # on the first start: take off and hold where we are
        if self._suspended:
            return
        target = (goal.north, goal.east, goal.down) if goal is not None else self._hold
        if target is None:
            north, east, _ = self._wait_position()
            target = (north, east, -self.config.altitude_m)
        with self._lock:
            self._stream = target
            self._hold = target
        self._send_setpoint(target)
        self._set_phase("flying" if goal is not None else "holding")
        seq = goal.seq if goal is not None else 0
        while not self._suspended:
            current = self._goal
            if (current.seq if current is not None else 0) != seq:
                return
            if not self._armed:
                return   # disarmed under us: take off again for this goal
            self._io_once(0.02)

    def _land_at(self, goal: Goal) -> None:
        """Fly to the goal at altitude, land there, wait on the ground."""
        target = (goal.north, goal.east, -self.config.altitude_m)
        horizontal = self._position is not None and math.dist(
            self._position[:2], target[:2]) <= self.config.acceptance_radius_m
        if not self._airborne() and horizontal:
            self._set_phase("landed")
            self._wait_landed_stay(goal)
            return
        self._ensure_airborne()   # takes off if needed; suspends if the mode is not ours
        if self._suspended:
            return
        with self._lock:
            self._stream = target
            self._hold = target
        self._send_setpoint(target)
        self._set_phase("flying")
        while self._distance(target) > self.config.acceptance_radius_m:
            if self._goal is not goal or self._suspended:
                return
            self._io_once(0.02)
        if self._land_here():
            self._set_phase("landed")
            self._wait_landed_stay(goal)

    def _start_landing(self) -> None:
        """Stop streaming setpoints and command MAV_CMD_NAV_LAND where the vehicle is."""
        with self._lock:
            self._controlling = False
            self._stream = None
        self._set_phase("landing")
        self._command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0)

    def _land_here(self) -> bool:
        """Land where we are; ``False`` if the pilot or a failsafe took over meanwhile."""
        self._start_landing()
        ap = self._autopilot
        confirm = max(2.5, 2 * self.config.heartbeat_timeout_s)
        if not self._wait(lambda: ap.is_landing(self._custom_mode) or self._on_ground_locked(),
                          confirm):
            raise CommandFailed("MAV_CMD_NAV_LAND acknowledged but not confirmed by HEARTBEAT")
        if not self._wait(lambda: self._on_ground_locked()
                          or not ap.is_landing(self._custom_mode), self.config.land_timeout_s):
            raise CommandFailed("landing not finished in time")
        if not self._on_ground_locked():
            self._suspend(f"mode changed to {self.telemetry().mode} during the landing")
            return False
        with self._lock:
            self._hold = None
        return True

    def _wait_landed_stay(self, goal: Goal) -> None:
        """Sit on the ground; the step is complete after ``min_step_s``."""
        while self._goal is goal:
            if (self._step_done != goal.seq
                    and _now() - goal.received >= self.config.min_step_s):
                self._step_done = goal.seq
                self._clear_error()
                self._call(self.on_step, self.telemetry())
            self._io_once(0.05)

    # ------------------------------------------------------------------ the thread

    def _await_heartbeat(self) -> None:
        self._set_phase("waiting for heartbeat")
        self._log("info", f"waiting for the vehicle's HEARTBEAT on {self.url.text}")
        end = _now() + self.config.connect_timeout_s
        while self._autopilot is None or _now() - self._last_hb > self.config.heartbeat_timeout_s:
            if _now() > end:
                raise LinkLost(f"no HEARTBEAT within {self.config.connect_timeout_s:g} s")
            try:
                self._io_once(0.05)
            except LinkLost:
                if self._eof:
                    raise

    def _run(self) -> None:
        delay = 0.25
        while True:
            try:
                if self._conn is None:
                    self._set_phase("connecting")
                    self._open()
                self._await_heartbeat()
                with self._lock:
                    self._position = None
                    self._landed_state = mavlink.MAV_LANDED_STATE_UNDEFINED
                self._log("info", f"link up: {self._autopilot.name}, mode "
                          f"{self.telemetry().mode}, {'armed' if self._armed else 'disarmed'}")
                self._clear_error()
                delay = 0.25
                self._request_telemetry()
                self._wait(lambda: self._position is not None, 3.0)
                self._emit_status()
                self._fly()
            except _Stopping:
                break
            except (LinkLost, OSError) as exc:
                if self._stop_requested:
                    break
                with self._lock:
                    was_up = self._autopilot is not None
                    self._controlling = False
                self._error(f"link lost: {exc}" if was_up else f"no link: {exc}")
                self._set_phase("link lost")
                self._close()
                if self._sleep(delay):
                    break
                delay = min(delay * 2, self.config.reconnect_max_s)
            except Exception as exc:  # keep flying code bugs from silently killing the link
                self._error(f"internal error: {exc!r}")
                if self._sleep(1.0):
                    break
        self._exit_sequence()

    def _sleep(self, seconds: float) -> bool:
        """Wait without a link; return True if shutdown was requested."""
        end = _now() + seconds
        while _now() < end:
            if self._stop_requested:
                return True
            try:
                select.select([self._wake_r], [], [], min(end - _now(), 0.1))
                os.read(self._wake_r, 4096)
            except (OSError, ValueError):
                time.sleep(0.01)
        return self._stop_requested

    def _exit_sequence(self) -> None:
        self._exiting = True
        try:
            with self._lock:
                alive = self._link_up_locked()
            if self._land_on_stop and alive and self._airborne():
                self._log("warn", "shutting down while flying: landing")
                self._land_on_exit()
            elif alive and self._airborne():
                self._log("warn", "shutting down while flying, land_on_exit is false: "
                          "the vehicle keeps its last target")
            elif self._land_on_stop and not alive and self._hold is not None:
                self._log("error", "shutting down without a live link: cannot land; the "
                          "autopilot's own link-loss failsafe applies")
        except (LinkLost, CommandFailed, OSError) as exc:
            self._error(f"landing on exit failed: {exc}")
        finally:
            self._set_phase("stopped")
            self._close()

    def _land_on_exit(self) -> None:
        self._start_landing()
        if self._wait(lambda: self._autopilot.is_landing(self._custom_mode),
                      max(2.5, 2 * self.config.heartbeat_timeout_s)):
            self._log("info", "land mode confirmed; the autopilot finishes the landing")
        else:
            self._log("warn", "land acknowledged but not confirmed by HEARTBEAT")


def grid_state(model, telemetry: Telemetry, mapping: GridMapping) -> UavState | None:
    """Snap the vehicle to the grid and read its battery as MODEL.md's state.

    ``model`` is a :class:`uav_ls_rl.mission.MissionModel`. The battery is the autopilot's
    remaining fraction times the scenario's ``battery_wh``; ``done`` when that is below one
    flying step. ``None`` until position and battery are known.
    """
    if telemetry.position_ned is None or telemetry.battery_fraction is None:
        return None
    scenario = model.scenario
    x, y, _ = mapping.from_ned(*telemetry.position_ned)
    gx, gy = snap_to_grid(x, y, scenario.cell_m, scenario.grid_points)
    at_spot = bool(model.is_landing_spot[model.index_of((gx, gy))])
    battery_wh = max(telemetry.battery_fraction, 0.0) * scenario.battery_wh
    spent = model.energy.spent_from_remaining_j(battery_wh * 3600.0)
    done = bool(model.energy.exhausted(spent))
    return UavState(float(gx), float(gy), battery_wh, bool(telemetry.on_ground and at_spot),
                    at_spot, done)
