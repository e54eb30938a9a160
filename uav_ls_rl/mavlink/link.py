# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The autopilot link: one pymavlink connection, our heartbeat, and the I/O pump.

Only the bridge's worker thread touches the connection. Every wait of the flight code runs
:meth:`LinkMixin._io_once`, which reads and dispatches messages, sends our heartbeat
(``heartbeat_rate_hz``), streams the current setpoint, and raises :class:`LinkLost` when
the vehicle falls silent.
"""

from __future__ import annotations

import errno
import math
import os
import select
import time
from typing import Callable

from uav_ls_rl.mavlink.wire import mavlink

#: SET_POSITION_TARGET_LOCAL_NED type_mask: position only (ignore velocity, acceleration,
#: yaw and yaw rate).
POSITION_ONLY_MASK = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


class LinkLost(Exception):
    """The vehicle's heartbeat stopped or the connection closed."""


class Stopping(Exception):
    """Shutdown was requested; unwinds the flight code to the exit sequence."""


def now() -> float:
    """The bridge's clock (monotonic seconds)."""
    return time.monotonic()


class LinkMixin:
    """Connection, sending and the pump of :class:`~uav_ls_rl.mavlink.FlightController`."""

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def _link_up_locked(self) -> bool:
        return (self._conn is not None and not self._eof and self._autopilot is not None
                and now() - self._last_hb <= self.config.heartbeat_timeout_s)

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
        self._sent_hb = now()

    def _send_setpoint(self, ned: tuple[float, float, float]) -> None:
        boot_ms = int((now() - self._start_time) * 1000) & 0xFFFFFFFF
        self._send("set_position_target_local_ned_send", boot_ms, self._target_sys,
                   self._target_comp, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY_MASK,
                   ned[0], ned[1], ned[2], 0, 0, 0, 0, 0, 0, 0, 0)
        if self._stream_sent < self._stream_set:
            self.setpoint_latency_s.append(now() - self._stream_set)
        self._stream_sent = now()
        self.setpoints_sent += 1

    def _pump(self, duration: float) -> None:
        """Do I/O for ``duration`` seconds (at least once)."""
        end = now() + duration
        while True:
            self._io_once(min(max(end - now(), 0.0), 0.02))
            if now() >= end:
                return

    def _wait(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Pump until ``predicate()`` holds or ``timeout`` passes; return whether it held."""
        end = now() + timeout
        while not predicate():
            if now() >= end:
                return False
            self._io_once(min(end - now(), 0.02))
        return True

    def _io_once(self, timeout: float) -> None:
        if self._stop_requested and not self._exiting:
            raise Stopping()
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
        t = now()
        if t - self._sent_hb >= 1.0 / self.config.heartbeat_rate_hz:
            self._send_heartbeat()
        if self._autopilot is not None and t - self._last_hb > self.config.heartbeat_timeout_s:
            raise LinkLost(f"no HEARTBEAT for {self.config.heartbeat_timeout_s:g} s")
        self._stream_tick(t)

    def _sleep(self, seconds: float) -> bool:
        """Wait without a link; return True if shutdown was requested."""
        end = now() + seconds
        while now() < end:
            if self._stop_requested:
                return True
            try:
                select.select([self._wake_r], [], [], min(end - now(), 0.1))
                os.read(self._wake_r, 4096)
            except (OSError, ValueError):
                time.sleep(0.01)
        return self._stop_requested
