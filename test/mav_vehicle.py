# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A test vehicle that speaks real MAVLink 2 over loopback TCP or UDP, like a SITL.

It behaves the way ArduCopter SITL does for the bridge, only faster: it
starts when the first TCP client connects, refuses to arm for a while with STATUSTEXT
reasons, can acknowledge GUIDED and then fall back to STABILIZE, sends telemetry only
after ``MAV_CMD_SET_MESSAGE_INTERVAL`` or REQUEST_DATA_STREAM, takes off only in GUIDED
and armed, flies SET_POSITION_TARGET_LOCAL_NED targets at a set speed, lands and
disarms. With ``autopilot="px4"`` it is PX4-like (OFFBOARD, and arming in OFFBOARD, need
a setpoint stream; take-off from setpoints; back in OFFBOARD after a landing's disarm).
Everything it receives is recorded for the tests to check.
"""

from __future__ import annotations

import math
import select
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mav2

GUIDED, STABILIZE, LAND, LOITER, RTL = 4, 0, 9, 5, 6
PX4_OFFBOARD = 6 << 16
PX4_LAND = (4 << 16) | (6 << 24)
PX4_POSCTL = 3 << 16
PX4_HOLD = (4 << 16) | (3 << 24)


@dataclass
class Received:
    """One message the vehicle got, with its arrival time (``time.monotonic``)."""

    time: float
    msg: object
    mode: int = -1      # the vehicle's mode when it arrived
    armed: bool = False

    @property
    def type(self) -> str:
        """The MAVLink message name."""
        return self.msg.get_type()


class _Writer:
    """File-like sink for pymavlink's encoder: sends to the current peer."""

    def __init__(self, vehicle: "MavVehicle"):
        self.vehicle = vehicle

    def write(self, buf: bytes) -> None:
        self.vehicle._write(buf)


class MavVehicle:
    """An ArduCopter-like (or PX4-like) vehicle on a loopback socket.

    ``transport="tcp"``: listens on 127.0.0.1 (``port``), one client at a time.
    ``transport="udp"``: bound to 127.0.0.1 (``port``); sends to ``udp_peer`` if given
    (like PX4 SITL sending to a ``udpin`` bridge), else to whoever sent last.
    """

    def __init__(self, transport: str = "tcp", autopilot: str = "ardupilot",
                 arm_refusal_s: float = 1.0, guided_quirk: bool = False,
                 quirk_revert_s: float = 0.4, speed_mps: float = 150.0,
                 climb_mps: float = 60.0, heartbeat_hz: float = 10.0,
                 udp_peer: tuple[str, int] | None = None, land_disarm_s: float = 0.2,
                 battery_drain_pct_s: float = 0.5, start_position=(0.0, 0.0),
                 position_after_s: float = 0.0, land_mps: float | None = None):
        """Bind the socket now (so ``port`` is known); :meth:`start` runs the vehicle.

        ``position_after_s``: no position estimate for this long after boot (no
        LOCAL_POSITION_NED, GUIDED refused), as a SITL whose EKF is still settling.
        """
        self.position_after_s = position_after_s
        self.land_mps = land_mps if land_mps is not None else climb_mps
        self.transport = transport
        self.autopilot = autopilot
        self.arm_refusal_s = arm_refusal_s
        self.guided_quirk = guided_quirk
        self.quirk_revert_s = quirk_revert_s
        self.speed_mps = speed_mps
        self.climb_mps = climb_mps
        self.heartbeat_hz = heartbeat_hz
        self.land_disarm_s = land_disarm_s
        self.battery_drain_pct_s = battery_drain_pct_s
        #: command id -> results to answer (one per command, then normal behaviour).
        self.reject: dict[int, deque] = {}
        #: command id -> result answered every time (a permanent rejection).
        self.reject_always: dict[int, int] = {}

        self.lock = threading.RLock()
        self.received: list[Received] = []
        self.events: list[tuple[float, str]] = []
        self.mode = PX4_POSCTL if autopilot == "px4" else STABILIZE
        self.armed = False
        self.position = [float(start_position[1]), float(start_position[0]), 0.0]  # NED
        self.target: list[float] | None = None
        self.on_ground = True
        self.battery_pct = 100.0
        self.intervals: dict[int, float] = {}
        self._next_send: dict[int, float] = {}
        self.boot_time: float | None = None
        self._quirk_used = False
        self._revert_at: float | None = None
        self._touchdown_at: float | None = None
        self._last_setpoint = -math.inf
        self.link_up = True
        self.heartbeat_on = True

        self._mav = mav2.MAVLink(_Writer(self), srcSystem=1, srcComponent=1)
        self._parser = mav2.MAVLink(None)
        self._parser.robust_parsing = True
        self._client: socket.socket | None = None
        self._peer = udp_peer
        if transport == "tcp":
            self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._server.bind(("127.0.0.1", 0))
            self._server.listen(1)
        else:
            self._server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._server.bind(("127.0.0.1", 0))
            self.boot_time = time.monotonic()
        self._server.setblocking(False)
        self.port = self._server.getsockname()[1]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="mav_vehicle", daemon=True)

    # ------------------------------------------------------------------ control

    @property
    def url(self) -> str:
        """The ``fcu_url`` a bridge uses to reach this vehicle (TCP or ``udpout``)."""
        return f"tcp:127.0.0.1:{self.port}" if self.transport == "tcp" \
            else f"udpout:127.0.0.1:{self.port}"

    def start(self) -> "MavVehicle":
        """Start the vehicle thread."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and close the sockets."""
        self._stop.set()
        self._thread.join(5)
        for sock in (self._client, self._server):
            if sock is not None:
                sock.close()

    def __enter__(self) -> "MavVehicle":
        """Start on entering a ``with`` block."""
        return self.start()

    def __exit__(self, *exc) -> None:
        """Stop on leaving a ``with`` block."""
        self.stop()

    def drop_link(self) -> None:
        """Go silent and deaf; on TCP also close the client socket and refuse new ones."""
        with self.lock:
            self.link_up = False
            if self._client is not None:
                self._client.close()
                self._client = None
            self.events.append((time.monotonic(), "link dropped"))

    def restore_link(self) -> None:
        """Talk and listen again (TCP: accept the next client)."""
        with self.lock:
            self.link_up = True
            self.events.append((time.monotonic(), "link restored"))

    def reboot(self) -> None:
        """Restart as an autopilot does: the link drops, then it is back disarmed.

        It comes back on the ground where it was, in STABILIZE (PX4: POSCTL), with no target.
        """
        with self.lock:
            self.drop_link()
            self.mode = PX4_POSCTL if self.autopilot == "px4" else STABILIZE
            self.armed = False
            self.target = None
            self.position[2] = 0.0
            self.on_ground = True
            self.events.append((time.monotonic(), "rebooted"))
            self.restore_link()

    def heartbeats_from_bridge(self) -> int:
        """How many HEARTBEATs the vehicle has heard from its companion so far."""
        return len(self.messages("HEARTBEAT"))

    def wait_heartbeats(self, count: int, timeout: float = 10.0) -> float:
        """Wait until ``count`` more bridge HEARTBEATs arrived (1 Hz); return the time."""
        target = self.heartbeats_from_bridge() + count
        self.wait_for(lambda: len([r for r in self.received if r.type == "HEARTBEAT"])
                      >= target, timeout, f"{count} heartbeats from the bridge")
        return time.monotonic()

    def set_mode_external(self, mode: int) -> None:
        """Change mode as a pilot on the RC would."""
        with self.lock:
            self.mode = mode
            self.target = None if mode != LAND else self.target
            if self._is_land_mode(mode):
                self.target = [self.position[0], self.position[1], 0.0]

    # ------------------------------------------------------------------ queries

    def messages(self, kind: str | None = None) -> list[Received]:
        """Return what the vehicle received, of one message type or all, oldest first."""
        with self.lock:
            return [r for r in self.received if kind is None or r.type == kind]

    def commands(self, command: int | None = None) -> list[Received]:
        """Return the received COMMAND_LONGs (of one command id)."""
        return [r for r in self.messages("COMMAND_LONG")
                if command is None or r.msg.command == command]

    def wait_for(self, predicate, timeout: float, what: str = "condition") -> None:
        """Wait until ``predicate()`` holds; fail the test with ``what`` if it does not."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if predicate():
                    return
            time.sleep(0.01)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}; "
                             f"vehicle mode={self.mode} armed={self.armed} "
                             f"pos={[round(v, 1) for v in self.position]}")

    @property
    def altitude(self) -> float:
        """Height above ground (m)."""
        return -self.position[2]

    # ------------------------------------------------------------------ I/O

    def _write(self, buf: bytes) -> None:
        if not self.link_up:
            return
        try:
            if self.transport == "tcp":
                if self._client is not None:
                    self._client.sendall(buf)
            elif self._peer is not None:
                self._server.sendto(buf, self._peer)
        except OSError:
            if self.transport == "tcp" and self._client is not None:
                self._client.close()
                self._client = None

    def _loop(self) -> None:
        last = time.monotonic()
        next_hb = 0.0
        while not self._stop.is_set():
            socks = [self._server] if self._client is None else [self._client]
            try:
                ready, _, _ = select.select(socks, [], [], 0.005)
            except (OSError, ValueError):
                ready = []
            with self.lock:
                for sock in ready:
                    self._read(sock)
                now = time.monotonic()
                self._physics(now - last, now)
                last = now
                if self.boot_time is not None:
                    if now >= next_hb:
                        next_hb = now + 1.0 / self.heartbeat_hz
                        if self.heartbeat_on:
                            self._send_heartbeat()
                    self._send_telemetry(now)

    def _read(self, sock: socket.socket) -> None:
        if self.transport == "tcp" and sock is self._server:
            try:
                client, _ = self._server.accept()
            except OSError:
                return
            if not self.link_up:
                client.close()
                return
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client.setblocking(False)
            self._client = client
            if self.boot_time is None:   # SITL starts with its first client
                self.boot_time = time.monotonic()
                self.events.append((self.boot_time, "boot"))
            return
        try:
            if self.transport == "tcp":
                data = sock.recv(65536)
                if not data:
                    sock.close()
                    self._client = None
                    return
            else:
                data, addr = sock.recvfrom(65536)
                if self.link_up:
                    self._peer = addr
        except BlockingIOError:
            return
        except OSError:
            if self.transport == "tcp":
                sock.close()
                self._client = None
            return
        if not self.link_up:
            return
        try:
            msgs = self._parser.parse_buffer(data) or []
        except mav2.MAVError:
            return
        now = time.monotonic()
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                continue
            self.received.append(Received(now, msg, self.mode, self.armed))
            self._handle(msg, now)

    # ------------------------------------------------------------------ behaviour

    def _is_guided(self, mode: int) -> bool:
        return mode == (PX4_OFFBOARD if self.autopilot == "px4" else GUIDED)

    def _is_land_mode(self, mode: int) -> bool:
        return mode == (PX4_LAND if self.autopilot == "px4" else LAND)

    def _ack(self, command: int, result: int) -> None:
        self._mav.command_ack_send(command, result)

    def _text(self, severity: int, text: str) -> None:
        self._mav.statustext_send(severity, text.encode())

    def _handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == "COMMAND_LONG":
            self._command(msg, now)
        elif kind == "SET_MODE":
            self._set_mode(int(msg.custom_mode), now, mav2.MAVLINK_MSG_ID_SET_MODE)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._last_setpoint = now
            if msg.coordinate_frame != mav2.MAV_FRAME_LOCAL_NED or msg.type_mask != 3576:
                self.events.append((now, f"ignored setpoint frame={msg.coordinate_frame} "
                                         f"mask={msg.type_mask}"))
                return
            if self._is_guided(self.mode) and self.armed:
                if self.autopilot == "px4" or not self.on_ground:
                    self.target = [msg.x, msg.y, msg.z]
        elif kind == "REQUEST_DATA_STREAM":
            if msg.start_stop:
                for msg_id in (32, 147, 1, 245):
                    self.intervals[msg_id] = 1.0 / max(msg.req_message_rate, 1)

    def _command(self, msg, now: float) -> None:
        command = msg.command
        if command in self.reject_always:
            self._ack(command, self.reject_always[command])
            return
        queue = self.reject.get(command)
        if queue:
            self._ack(command, queue.popleft())
            return
        accepted = mav2.MAV_RESULT_ACCEPTED
        if command == mav2.MAV_CMD_DO_SET_MODE:
            if self.autopilot == "px4":
                mode = (int(msg.param2) << 16) | (int(msg.param3) << 24)
            else:
                mode = int(msg.param2)
            self._set_mode(mode, now, command)
        elif command == mav2.MAV_CMD_COMPONENT_ARM_DISARM:
            if (msg.param1 == 1 and self.autopilot == "px4" and self.mode == PX4_OFFBOARD
                    and now - self._last_setpoint > 0.5):
                # PX4 v1.14 arms in OFFBOARD only with a live setpoint stream.
                self._text(mav2.MAV_SEVERITY_CRITICAL, "Arming denied: no offboard signal")
                self._ack(command, mav2.MAV_RESULT_TEMPORARILY_REJECTED)
                return
            if msg.param1 == 1:
                since = now - (self.boot_time or now)
                if since < self.arm_refusal_s:
                    reason = ("Accels/Gyros inconsistent" if since < self.arm_refusal_s / 2
                              else "Need Position Estimate")
                    self._text(mav2.MAV_SEVERITY_CRITICAL, f"PreArm: {reason}")
                    self._ack(command, mav2.MAV_RESULT_FAILED)
                    return
                self.armed = True
                self._touchdown_at = None
                self.events.append((now, "armed"))
            else:
                self.armed = False
                self.events.append((now, "disarmed"))
            self._ack(command, accepted)
        elif command == mav2.MAV_CMD_NAV_TAKEOFF:
            if self.autopilot == "px4":
                self._ack(command, mav2.MAV_RESULT_UNSUPPORTED)
            elif not (self._is_guided(self.mode) and self.armed and self.on_ground):
                self._text(mav2.MAV_SEVERITY_WARNING, "Takeoff: not in GUIDED and armed")
                self._ack(command, mav2.MAV_RESULT_FAILED)
            else:
                self.target = [self.position[0], self.position[1], -float(msg.param7)]
                self.on_ground = False
                self.events.append((now, f"takeoff {msg.param7}"))
                self._ack(command, accepted)
        elif command == mav2.MAV_CMD_NAV_LAND:
            if not self.armed:
                self._ack(command, mav2.MAV_RESULT_FAILED)
                return
            self.mode = PX4_LAND if self.autopilot == "px4" else LAND
            self.target = [self.position[0], self.position[1], 0.0]
            self.events.append((now, "land"))
            self._ack(command, accepted)
        elif command == mav2.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(msg.param1), msg.param2
            if interval_us < 0:
                self.intervals.pop(msg_id, None)
            else:
                self.intervals[msg_id] = (interval_us or 1e6) / 1e6
            self._ack(command, accepted)
        else:
            self._ack(command, mav2.MAV_RESULT_UNSUPPORTED)

    def _set_mode(self, mode: int, now: float, ack_command: int) -> None:
        if self.autopilot == "px4" and mode == PX4_OFFBOARD and now - self._last_setpoint > 0.5:
            self._text(mav2.MAV_SEVERITY_WARNING, "Offboard: no setpoints")
            self._ack(ack_command, mav2.MAV_RESULT_TEMPORARILY_REJECTED)
            return
        known = ({PX4_OFFBOARD, PX4_LAND, PX4_POSCTL, PX4_HOLD} if self.autopilot == "px4"
                 else {GUIDED, STABILIZE, LAND, LOITER, RTL})
        if mode not in known:
            self._ack(ack_command, mav2.MAV_RESULT_DENIED)
            return
        if (self.autopilot == "ardupilot" and mode == GUIDED and not self._has_position(now)):
            self._text(mav2.MAV_SEVERITY_WARNING, "Mode change to GUIDED failed: requires "
                       "position")
            self._ack(ack_command, mav2.MAV_RESULT_FAILED)
            return
        if (self.guided_quirk and not self._quirk_used and mode == GUIDED
                and self.autopilot == "ardupilot"):
            self._quirk_used = True
            self._revert_at = now + self.quirk_revert_s
            self.events.append((now, "guided quirk armed"))
        self.mode = mode
        self.events.append((now, f"mode {mode}"))
        if self._is_land_mode(mode):
            self.target = [self.position[0], self.position[1], 0.0]
        elif not self._is_guided(mode):
            self.target = None
        self._ack(ack_command, mav2.MAV_RESULT_ACCEPTED)

    def _has_position(self, now: float) -> bool:
        return self.boot_time is not None and now - self.boot_time >= self.position_after_s

    def _physics(self, dt: float, now: float) -> None:
        if self._revert_at is not None and now >= self._revert_at:
            self._revert_at = None
            self.mode = STABILIZE
            self.events.append((now, "guided lost: back to STABILIZE"))
        if self.armed:
            self.battery_pct = max(0.0, self.battery_pct - self.battery_drain_pct_s * dt)
        if not self.armed or self.target is None:
            return
        if self.autopilot == "px4" and not (self._is_guided(self.mode)
                                            or self._is_land_mode(self.mode)):
            return
        north, east, down = self.position
        tn, te, td = self.target
        horizontal = math.hypot(tn - north, te - east)
        step = self.speed_mps * dt
        if horizontal > 1e-9:
            k = min(1.0, step / horizontal)
            north += (tn - north) * k
            east += (te - east) * k
        climb = (self.land_mps if self._is_land_mode(self.mode) else self.climb_mps) * dt
        down += max(-climb, min(climb, td - down))
        down = min(down, 0.0)
        self.position = [north, east, down]
        if -down > 0.05:
            self.on_ground = False
        elif self._is_land_mode(self.mode) and not self.on_ground:
            self.on_ground = True
            self._touchdown_at = now
            self.events.append((now, "touchdown"))
        if (self._touchdown_at is not None and self.armed
                and now - self._touchdown_at >= self.land_disarm_s):
            self.armed = False
            self.target = None
            self._touchdown_at = None
            self.events.append((now, "disarmed after landing"))
            if self.autopilot == "px4":
                # PX4 v1.14 goes back to the mode the user chose before Land: it sits in
                # OFFBOARD, disarmed, on the ground.
                self.mode = PX4_OFFBOARD

    def _send_heartbeat(self) -> None:
        base = mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mav2.MAV_MODE_FLAG_SAFETY_ARMED
        autopilot = (mav2.MAV_AUTOPILOT_PX4 if self.autopilot == "px4"
                     else mav2.MAV_AUTOPILOT_ARDUPILOTMEGA)
        status = mav2.MAV_STATE_ACTIVE if self.armed else mav2.MAV_STATE_STANDBY
        self._mav.heartbeat_send(mav2.MAV_TYPE_QUADROTOR, autopilot, base, self.mode, status)

    def _send_telemetry(self, now: float) -> None:
        boot_ms = int((now - self.boot_time) * 1000)
        for msg_id, period in list(self.intervals.items()):
            if now < self._next_send.get(msg_id, 0.0):
                continue
            self._next_send[msg_id] = now + period
            if msg_id == mav2.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
                if not self._has_position(now):
                    continue
                self._mav.local_position_ned_send(boot_ms, *self.position, 0, 0, 0)
            elif msg_id == mav2.MAVLINK_MSG_ID_BATTERY_STATUS:
                volts = [16000] + [0xFFFF] * 9
                self._mav.battery_status_send(0, 0, 0, 2500, volts, 1200, -1, -1,
                                              int(self.battery_pct))
            elif msg_id == mav2.MAVLINK_MSG_ID_SYS_STATUS:
                self._mav.sys_status_send(0, 0, 0, 500, 16000, 1200, int(self.battery_pct),
                                          0, 0, 0, 0, 0, 0)
            elif msg_id == mav2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
                state = (mav2.MAV_LANDED_STATE_ON_GROUND if self.on_ground
                         else mav2.MAV_LANDED_STATE_IN_AIR)
                self._mav.extended_sys_state_send(0, state)
