# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What ArduCopter SITL and PX4 SITL share as child processes of the tests: one base.

:class:`ChildAutopilot` claims an instance number with a ``flock`` (so parallel test runs,
on one machine, never share one) whose ports are free, runs the autopilot as its own
process group in a temporary directory, and stops it, frees the instance and removes the
directory. :class:`AutopilotMonitor` is a second MAVLink client watching the vehicle (mode,
arming, position), that sets and reads parameters and sends commands.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable

#: Where the instance claims live: one lock file per autopilot kind and instance number.
LOCK_ROOT = Path(tempfile.gettempdir())
#: MAV_PARAM_TYPE_REAL32.
REAL32 = 9


def launcher(env: str) -> Path | None:
    """The launcher named by the environment variable ``env``, or ``None`` (tests skip)."""
    value = os.environ.get(env, "")
    return Path(value) if value and Path(value).is_file() else None


def port_free(port: int, kind: int = socket.SOCK_STREAM, host: str = "127.0.0.1") -> bool:
    """Whether ``port`` (TCP, or UDP with ``socket.SOCK_DGRAM``) can be bound now."""
    with socket.socket(socket.AF_INET, kind) as sock:
        try:
            sock.bind((host, port))
        except OSError:
            return False
    return True


def claim_instance(kind: str, instances, ports_free: Callable[[int], bool]) -> tuple[int, int]:
    """An instance number of ``instances`` whose ports are free, and its held lock's fd."""
    lock_dir = LOCK_ROOT / f"uav_ls_rl-{kind}"
    lock_dir.mkdir(parents=True, exist_ok=True)
    for number in instances:
        fd = os.open(lock_dir / f"{number}.lock", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        if ports_free(number):
            return number, fd
        os.close(fd)
    raise RuntimeError(f"no free {kind} instance ({instances.start}..{instances.stop - 1}): "
                       "all are claimed or their ports used")


class ChildAutopilot:
    """An autopilot's process group on a claimed instance, in its own temporary directory."""

    def __init__(self, kind: str, instances, ports_free: Callable[[int], bool],
                 log_name: str):
        """Claim an instance (``RuntimeError`` if none is free); make the directory."""
        self.instance, self._lock = claim_instance(kind, instances, ports_free)
        self.workdir = Path(tempfile.mkdtemp(prefix=f"uav_ls_rl_{kind}_{self.instance}_"))
        self.log_path = self.workdir / log_name
        self.log = open(self.log_path, "ab")
        self.process: subprocess.Popen | None = None

    def _spawn(self, args: list[str]) -> None:
        self.process = subprocess.Popen(args, cwd=self.workdir, stdin=subprocess.DEVNULL,
                                        stdout=self.log, stderr=subprocess.STDOUT,
                                        start_new_session=True)

    def stop(self) -> None:
        """Stop the autopilot (its process group), remove its directory, free the instance."""
        self._kill()
        self.log.close()
        shutil.rmtree(self.workdir, ignore_errors=True)
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def _kill(self) -> None:
        if self.process is None:
            return
        try:
            os.killpg(self.process.pid, signal.SIGTERM)
            self.process.wait(timeout=10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(self.process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.process.wait()


class AutopilotMonitor:
    """A second MAVLink client: an independent witness of the vehicle.

    It keeps ``armed``, ``custom_mode``, ``ned`` (LOCAL_POSITION_NED), ``heartbeats`` and
    every mode or arming change it saw (``changes``), from the autopilot's own messages.
    """

    #: Who the monitor watches, for messages.
    NAME = "the autopilot"

    def _watch(self, conn, position_interval_us: float) -> None:
        """Start watching on ``conn``, which has heard the vehicle's HEARTBEAT."""
        from pymavlink import mavutil
        self.mavlink = mavutil.mavlink
        self.conn = conn
        self.armed = False
        self.custom_mode = -1
        self.ned: tuple[float, float, float] | None = None
        self.heartbeats = 0
        self.changes: list[tuple[bool, int]] = []
        conn.mav.command_long_send(conn.target_system, conn.target_component,
                                   self.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                   self.mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                   position_interval_us, 0, 0, 0, 0, 0)

    def _is_vehicle(self, msg) -> bool:
        """Whether a HEARTBEAT is the autopilot's own."""
        return msg.get_srcComponent() == 1

    def _before_poll(self) -> None:
        """What the monitor does at each poll before reading (nothing here)."""

    def poll(self):
        """Read everything pending (no backlog: the newest values win)."""
        self._before_poll()
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return self
            kind = msg.get_type()
            if kind == "HEARTBEAT" and self._is_vehicle(msg):
                self.heartbeats += 1
                armed = bool(msg.base_mode & self.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if (armed, msg.custom_mode) != (self.armed, self.custom_mode):
                    self.changes.append((armed, msg.custom_mode))
                self.armed, self.custom_mode = armed, msg.custom_mode
            elif kind == "LOCAL_POSITION_NED":
                self.ned = (msg.x, msg.y, msg.z)
            else:
                self._other(msg)

    def _other(self, msg) -> None:
        """Any other message (nothing here)."""

    def wait(self, condition, timeout: float, what: str) -> None:
        """Poll until ``condition(self)`` holds; ``AssertionError`` after ``timeout``."""
        deadline = time.monotonic() + timeout
        while not condition(self.poll()):
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout:g} s waiting for {what} "
                                     f"(armed {self.armed}, mode {self.custom_mode:#x}, "
                                     f"ned {self.ned})")
            time.sleep(0.02)

    def _reply(self, send: Callable[[], None], kind: str, accept, timeout: float):
        """Send until a ``kind`` message that ``accept``s comes (sent again each second)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            send()
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                msg = self.conn.recv_match(type=kind, blocking=True, timeout=0.2)
                if msg is not None and accept(msg):
                    return msg
        return None

    def command(self, command: int, *params: float, timeout: float = 10.0) -> int:
        """COMMAND_LONG until the autopilot acknowledges it; the MAV_RESULT."""
        args = (list(params) + [0.0] * 7)[:7]
        conn = self.conn
        msg = self._reply(lambda: conn.mav.command_long_send(
            conn.target_system, conn.target_component, command, 0, *args),
            "COMMAND_ACK", lambda m: m.command == command, timeout)
        if msg is None:
            raise AssertionError(f"{self.NAME} did not acknowledge command {command}")
        return msg.result

    def _param_wire(self, value: float, kind: int) -> float:
        """A parameter's value as PARAM_SET carries it."""
        return float(value)

    def _param_value(self, msg) -> float:
        """A PARAM_VALUE's value."""
        return msg.param_value

    def get_param(self, name: str, timeout: float = 10.0) -> float | None:
        """A parameter's value; ``None`` if the autopilot has no such parameter."""
        conn = self.conn
        msg = self._reply(lambda: conn.mav.param_request_read_send(
            conn.target_system, conn.target_component, name.encode(), -1),
            "PARAM_VALUE", lambda m: m.param_id == name, timeout)
        return None if msg is None else self._param_value(msg)

    def set_param(self, name: str, value: float, kind: int = REAL32,
                  timeout: float = 10.0) -> None:
        """PARAM_SET, confirmed by the autopilot's PARAM_VALUE echo."""
        conn, wire = self.conn, self._param_wire(value, kind)
        msg = self._reply(lambda: conn.mav.param_set_send(
            conn.target_system, conn.target_component, name.encode(), wire, kind),
            "PARAM_VALUE",
            lambda m: m.param_id == name and abs(self._param_value(m) - value) < 1e-3, timeout)
        if msg is None:
            raise AssertionError(f"{self.NAME} did not confirm {name} = {value}")

    def landed_near(self, points, radius_m: float) -> tuple[float, float] | None:
        """The point of ``points`` (grid metres) the vehicle is landed and disarmed at."""
        return next((p for p in points if self.landed_at(*p, radius_m=radius_m)), None)

    def landed_at(self, x: float, y: float, radius_m: float = 3.0) -> bool:
        """Disarmed on the ground within ``radius_m`` of grid ``(x, y)`` (origin at home)."""
        if self.ned is None or self.armed:
            return False
        north, east, down = self.ned
        return abs(down) < 1.0 and ((east - x) ** 2 + (north - y) ** 2) ** 0.5 <= radius_m

    def close(self) -> None:
        """Close the connection."""
        self.conn.close()
