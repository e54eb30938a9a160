# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The autopilot link: one pymavlink connection, our heartbeat, and the I/O pump.

Only the bridge's worker thread touches the connection. :meth:`Link.pump` reads what came and
hands each message to a handler (the vehicle's intake), sends our heartbeat
(``heartbeat_rate_hz``), and raises :class:`LinkLost` when the connection closes; every wait
of the flight runs it, then judges the vehicle's events and streams the setpoint.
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


class Link:
    """The connection to the autopilot, our heartbeat and the wake-up pipe; owns them."""

    def __init__(self, url, config):
        """``url`` is the parsed ``fcu_url``; ``config`` the :class:`BridgeConfig`."""
        self._url = url
        self._config = config
        self._conn = None
        self._eof = False
        self._sent_hb = -math.inf
        self._start_time = now()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)

    @property
    def url(self):
        """The parsed ``fcu_url``."""
        return self._url

    @property
    def connected(self) -> bool:
        """Whether a connection is open and not closed by the other end."""
        return self._conn is not None and not self._eof

    @property
    def is_open(self) -> bool:
        """Whether a connection object exists (it may have seen its end)."""
        return self._conn is not None

    @property
    def eof(self) -> bool:
        """Whether the other end closed the connection."""
        return self._eof

    def wake(self) -> None:
        """Wake the worker thread out of its ``select``."""
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def open(self) -> None:
        """Open the connection (``OSError``, ``ValueError`` ... when it cannot)."""
        conn = self._url.open(self._config.source_system, self._config.source_component)
        # pymavlink prints and retries by itself on EOF; we reconnect ourselves instead.
        conn.handle_eof = self._mark_eof
        conn.handle_disconnect = self._mark_eof
        self._conn = conn
        self._eof = False

    def _mark_eof(self) -> None:
        self._eof = True

    def close(self) -> None:
        """Close the connection (if any)."""
        conn, self._conn = self._conn, None
        if conn is not None:
            try:
                conn.close()
            except OSError:
                pass

    def close_wake(self) -> None:
        """Close the wake-up pipe (at shutdown, once the thread is gone)."""
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_r = self._wake_w = -1

    def send(self, fn_name: str, *args) -> None:
        """Call ``conn.mav.<fn_name>(*args)``; :class:`LinkLost` when that fails."""
        conn = self._conn
        if conn is None:
            raise LinkLost("not connected")
        try:
            getattr(conn.mav, fn_name)(*args)
        except OSError as exc:
            if exc.errno in (errno.ECONNREFUSED,) and not self._url.is_tcp_client:
                return  # UDP peer not up yet: nothing to do but try again later
            raise LinkLost(f"send failed: {exc}") from None

    def send_heartbeat(self) -> None:
        """Our HEARTBEAT, as an onboard controller."""
        self.send("heartbeat_send", mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                  mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
        self._sent_hb = now()

    def send_setpoint(self, target: tuple[int, int], ned: tuple[float, float, float]) -> None:
        """One SET_POSITION_TARGET_LOCAL_NED (position only) to ``target`` (system, comp)."""
        boot_ms = int((now() - self._start_time) * 1000) & 0xFFFFFFFF
        self.send("set_position_target_local_ned_send", boot_ms, *target,
                  mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY_MASK,
                  ned[0], ned[1], ned[2], 0, 0, 0, 0, 0, 0, 0, 0)

    def pump(self, timeout: float, handle: Callable[[object], None]) -> None:
        """Wait ``timeout`` at most, hand each message to ``handle``, send our heartbeat."""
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
                if self._url.is_tcp_client or self._url.kind == "tcpin":
                    raise LinkLost(f"receive failed: {exc}") from None
                break  # UDP: an ICMP "port unreachable" from a peer not up yet
            if msg is None:
                break
            handle(msg)
        if self._eof:
            raise LinkLost("connection closed by the autopilot")
        if now() - self._sent_hb >= 1.0 / self._config.heartbeat_rate_hz:
            self.send_heartbeat()

    def sleep(self, seconds: float, stopping: Callable[[], bool]) -> bool:
        """Wait without a link; return True as soon as ``stopping()`` holds."""
        end = now() + seconds
        while now() < end:
            if stopping():
                return True
            try:
                select.select([self._wake_r], [], [], min(end - now(), 0.1))
                os.read(self._wake_r, 4096)
            except (OSError, ValueError):
                time.sleep(0.01)
        return stopping()
