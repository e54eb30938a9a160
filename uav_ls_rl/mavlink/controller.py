# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The flight: take off, follow the grid waypoints, land, and never take the vehicle back.

One worker thread runs the flight as plain sequential code (wait for the heartbeat, request
telemetry, GUIDED or OFFBOARD, arm, take off, stream position targets, land). The link,
the intake and the commands it uses live in their own modules.

Safety: the bridge arms and takes off by itself only for the first take-off and after a
landing of its own. Once the vehicle is found disarmed in flight, rebooted (on the ground
after a link loss), or in a mode the bridge did not set, it suspends and waits for
:meth:`FlightController.resume` (the operator's ``~/resume``).
"""

from __future__ import annotations

import math
import os
import threading
from collections import deque
from dataclasses import dataclass
from typing import Callable

from uav_ls_rl.errors import UserError
from uav_ls_rl.mavlink.autopilots import Autopilot
from uav_ls_rl.mavlink.commands import CommandFailed, CommandsMixin
from uav_ls_rl.mavlink.config import BridgeConfig
from uav_ls_rl.mavlink.geometry import MissionGeometry
from uav_ls_rl.mavlink.link import LinkLost, LinkMixin, Stopping, now
from uav_ls_rl.mavlink.missions import MissionsMixin
from uav_ls_rl.mavlink.phases import Phase
from uav_ls_rl.mavlink.reporting import ReportingMixin
from uav_ls_rl.mavlink.telemetry import IntakeMixin, Telemetry
from uav_ls_rl.mavlink.vehicle_setup import PreflightMixin
from uav_ls_rl.mavlink.wire import mavlink


@dataclass(frozen=True)
class Goal:
    """A waypoint in local NED, numbered so the flight code sees when it changes."""

    seq: int
    north: float
    east: float
    down: float
    land: bool
    received: float


#: What the autopilot's STATUSTEXT says when a failsafe of its own fires (lower case;
#: ArduCopter: "Battery Failsafe", "Battery 1 is low ...", "Max Alt fence breached",
#: "GCS Failsafe"); a text that says "cleared" names none.
FAILSAFE_TEXTS = (("battery", ("battery failsafe", "is low", "battery critical")),
                  ("GCS", ("gcs failsafe",)), ("fence", ("fence breach",)),
                  ("radio", ("radio failsafe",)), ("EKF", ("ekf failsafe", "ekf variance")))


class FlightController(ReportingMixin, LinkMixin, IntakeMixin, CommandsMixin,
                       PreflightMixin, MissionsMixin):
    """The flight, as a plain object with a worker thread; thread-safe public methods.

    Callbacks (called from the worker thread; keep them short): ``on_position(x, y, z)`` in
    grid metres at each LOCAL_POSITION_NED, ``on_battery(Telemetry)`` at each battery
    report, ``on_status(Telemetry)`` when link, mode, armed, phase or error change, and
    ``on_step(Telemetry)`` when a step is complete (a waypoint reached, a landed stay held
    for ``min_step_s``, or once after the first take-off); ``Telemetry.step`` says which.
    """

    def __init__(self, config: BridgeConfig, log: Callable[[str, str], None] | None = None,
                 geometry: MissionGeometry | None = None):
        """Validate the config (``UserError`` if bad); ``log(level, text)`` gets the log.

        ``geometry`` (default: the scenario of ``config.scenario``) is what the preflight
        uploads and checks against.
        """
        self.config = config
        self.url = config.validate()
        if geometry is None:
            from uav_ls_rl.scenario import load_scenario
            geometry = MissionGeometry.from_scenario(load_scenario(config.scenario))
        self.geometry = geometry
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
        self._target_sys = self._target_comp = 0
        self._last_hb = self._sent_hb = -math.inf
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
        self._acks: dict[int, int] = {}
        self._statustext = ""
        self._statustext_time = -math.inf
        self._statustext_seen: dict[str, float] = {}
        self._phase = Phase.STARTING
        self._logged_phase = Phase.STARTING
        self._suspended = ""
        self._controlling = False
        self._flown = False          # taken off at least once: the mission has started
        self._takeoff_ok = True      # may arm and take off without the operator
        self._landed_mode: int | None = None   # the mode our landing left the vehicle in
        self._mission_over = False
        self._last_error = ""
        self._error_active = False
        self._goal: Goal | None = None
        self._goal_seq = 0
        self._step_done = -1
        self._stream: tuple[float, float, float] | None = None
        self._stream_sent = self._stream_set = self._airborne_since = -math.inf
        self._hold: tuple[float, float, float] | None = None
        self._last_status_key = None
        self._start_time = now()
        self._params: dict[str, float] = {}
        self._origin: tuple[int, int] | None = None
        self._home: tuple[int, int, int] | None = None   # HOME_POSITION lat, lon (1e-7), mm
        self._mission_inbox: deque = deque(maxlen=256)
        self._preflight_passed = False
        self._preflight_state = "not run"
        self._preflight_problems: tuple[str, ...] = ()
        #: Fence and rally points as read back from the autopilot (grid metres).
        self.read_back: dict[str, list[tuple[float, float]]] = {}
        self._failsafe = ""
        self._failsafe_until = -math.inf   # a STATUSTEXT until then may name the failsafe
        self._failsafe_landing = ""
        self._last_step_time = -math.inf
        self.setpoints_sent = 0
        #: Seconds from a new target to its first SET_POSITION_TARGET_LOCAL_NED.
        self.setpoint_latency_s: list[float] = []

    # ------------------------------------------------------------------ public API

    def start(self) -> None:
        """Open the link (listening or serial URLs fail here, as ``UserError``) and fly."""
        if not self.url.is_tcp_client:
            try:
                self._open()
            except ImportError as exc:   # pyserial is only needed for serial links
                raise UserError(f"fcu_url {self.url.text!r}: serial links need pyserial "
                                f"(pip install pyserial): {exc}") from None
            except (OSError, ValueError, OverflowError) as exc:
                reason = getattr(exc, "strerror", None) or exc
                raise UserError(f"fcu_url {self.url.text!r}: cannot open ({reason})") from None
        self._thread = threading.Thread(target=self._run, name="mavlink_bridge", daemon=True)
        self._thread.start()

    def set_goal(self, x: float, y: float, z: float) -> bool:
        """Fly to grid point ``(x, y)`` (``z > 0``) or land there (``z == 0``).

        Returns ``False`` (the waypoint is dropped) while there is no live heartbeat (the
        bridge takes no new targets on a dead link) and after the mission is over.
        """
        with self._lock:
            if not self._link_up_locked() or self._mission_over:
                return False
            north, east, _ = self.config.mapping.to_ned(x, y, 0.0)
            self._goal_seq += 1
            self._goal = Goal(self._goal_seq, north, east, -self.config.altitude_m,
                              z <= 0.0, now())
        self._wake()
        return True

    def end_mission(self, land: bool) -> None:
        """The mission is done: take no more waypoints; land where it is if ``land``."""
        with self._lock:
            if self._mission_over:
                return
            self._mission_over = True
            self._takeoff_ok = False
            target = self._hold or self._stream
            if land and target is not None:
                self._goal_seq += 1
                self._goal = Goal(self._goal_seq, target[0], target[1], target[2], True,
                                  now())
        self._wake()

    def resume(self) -> tuple[bool, str]:
        """The operator's go-ahead after a suspension; ``(accepted, why)``."""
        with self._lock:
            if not self._suspended:
                return False, "not suspended"
            if not self._link_up_locked():
                return False, "no live link to the autopilot"
            if self._mission_over:
                return False, "the mission is over"
            reason, self._suspended = self._suspended, ""
            self._takeoff_ok = True
        self._log("warn", f"resumed by the operator (was suspended: {reason})")
        self._wake()
        return True, f"resumed (was suspended: {reason})"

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

    # ------------------------------------------------------------------ safety

    def _suspend(self, reason: str) -> None:
        """Stop commanding and wait for the operator; never take the vehicle back."""
        with self._lock:
            if self._suspended:
                return
            self._suspended = reason
            self._stream = None
            self._controlling = False
            self._takeoff_ok = False
        self._log("warn", f"suspended: {reason}; no targets, no arming and no take-off "
                  "until the operator calls ~/resume")
        self._emit_status()

    def _watch_vehicle(self, was_armed: bool) -> None:
        """At each HEARTBEAT: suspend when the vehicle is no longer where we left it."""
        if self._suspended or self._mission_over:
            return
        mode = self._mode_name(self._custom_mode, self._base_mode)
        if self._controlling and not self._in_guided():
            cause = self._failsafe_cause()
            with self._lock:
                self._failsafe = cause
                self._failsafe_until = now() + 3.0
            self._suspend(f"{cause} failsafe: the autopilot switched to {mode}" if cause
                          else f"mode changed to {mode} by the pilot or a failsafe")
        elif self._controlling and was_armed and not self._armed \
                and self._phase in (Phase.HOLDING, Phase.FLYING):
            self._suspend("found disarmed in flight")
        elif self._landed_mode is not None and self._custom_mode != self._landed_mode:
            self._suspend(f"mode changed to {mode} while landed")

    def _failsafe_cause(self) -> str:
        """The failsafe named by the autopilot's STATUSTEXT of the last few seconds."""
        t = now()
        for text, seen in list(self._statustext_seen.items()):
            lower = text.lower()
            if t - seen <= 3.0 and "cleared" not in lower:
                for name, phrases in FAILSAFE_TEXTS:
                    if any(phrase in lower for phrase in phrases):
                        return name
        return ""

    def _statustext_after_mode_change(self, text: str) -> None:
        """A STATUSTEXT just after a mode change of the autopilot's may name the failsafe."""
        if self._failsafe or now() > self._failsafe_until:
            return
        cause = self._failsafe_cause()
        if cause:
            mode = self.telemetry().mode
            with self._lock:
                self._failsafe = cause
                self._suspended = f"{cause} failsafe: the autopilot switched to {mode}"
            self._log("warn", f"the autopilot's {cause} failsafe took the vehicle "
                      f"({text}); the bridge stays suspended and does not re-arm")
            self._emit_status()

    def _policy_quiet(self) -> bool:
        """Flying, the step reported, and no waypoint since for ``policy_timeout_s``."""
        goal = self._goal
        key = goal.seq if goal is not None else 0
        if (self._suspended or self._mission_over or not self._controlling
                or self._step_done != key):
            return False
        return now() - self._last_step_time > self.config.policy_timeout_s

    def _return_to_rally(self) -> None:
        """The policy went quiet: RTL, which goes to the nearest rally point and lands."""
        quiet = now() - self._last_step_time
        with self._lock:
            self._failsafe = "policy quiet"
        self._suspend(f"policy quiet: no waypoint for {quiet:.1f} s (policy_timeout_s "
                      f"{self.config.policy_timeout_s:g}); RTL to the nearest rally point")
        ap = self._autopilot
        try:
            self._command(mavlink.MAV_CMD_DO_SET_MODE, *ap.set_mode_params(ap.rtl_name))
            self._log("warn", f"{ap.rtl_name} commanded: the autopilot returns to the nearest "
                      "rally point and lands")
        except CommandFailed as exc:
            self._error(f"policy quiet, and {ap.rtl_name} failed: {exc}; the vehicle holds")

    def _tell_failsafe_landing(self) -> None:
        """Once after a failsafe: where the vehicle came down, against the rally points."""
        if not self._failsafe or self._failsafe_landing or self._armed \
                or self._position is None:
            return
        x, y, _ = self.config.mapping.from_ned(*self._position)
        nearest = min(self.geometry.rally_points_m, key=lambda p: math.dist(p, (x, y)))
        text = (f"after the {self._failsafe} failsafe the vehicle landed and disarmed at grid "
                f"({x:.1f}, {y:.1f}), {math.dist(nearest, (x, y)):.1f} m from the rally point "
                f"({nearest[0]:g}, {nearest[1]:g})")
        with self._lock:
            self._failsafe_landing = text
        self._log("warn", text)
        self._emit_status()

    # ------------------------------------------------------------------ flight steps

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
            if not self._in_guided():
                if not self._takeoff_ok:
                    self._suspend(f"flying in {self.telemetry().mode}")
                    return
                self._ensure_guided()   # the operator resumed: take it back
            with self._lock:
                self._controlling = True
            return
        if not self._takeoff_ok:
            self._suspend("on the ground, disarmed or rebooted; the bridge does not arm "
                          "by itself")
            return
        self._take_off()

    def _take_off(self) -> None:
        ap = self._autopilot
        with self._lock:
            self._controlling = False
            self._landed_mode = None
        hold = None
        # A SITL needs half a minute after boot (no position estimate, GUIDED refused or
        # lost, arming refused): every step of getting ready is retried until arm_timeout_s.
        deadline = now() + self.config.arm_timeout_s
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
                if not self._preflight():
                    return   # suspended: the vehicle stays disarmed
                self._ensure_guided()
                if not self._armed:
                    self._set_phase(Phase.ARMING)
                    self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, retries=1)
                    self._wait(lambda: self._armed,
                               max(2.5, 2 * self.config.heartbeat_timeout_s))
            except CommandFailed as exc:
                if now() > deadline:
                    raise CommandFailed(f"not ready to fly after "
                                        f"{self.config.arm_timeout_s:g} s: {exc}") from None
                with self._lock:
                    self._last_error = f"arming: {exc}"
                self._log("warn", f"not ready to arm: {exc}; retrying in "
                          f"{self.config.arm_retry_s:g} s")
                self._pump(self.config.arm_retry_s)
                continue
            if self._armed and self._in_guided():
                self._home_at_final()
                break
            if now() > deadline:
                raise CommandFailed("could not arm in the guided mode")
        self._set_phase(Phase.TAKING_OFF)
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
            self._flown = True
            self._airborne_since = now()
        self._log("info", f"airborne at {self.config.altitude_m:g} m")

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
            self._set_phase(Phase.SUSPENDED)
            self._tell_failsafe_landing()
            self._pump(0.1)
            return
        goal = self._goal
        if self._mission_over and (goal is None or not goal.land or not self._airborne()):
            self._set_phase(Phase.DONE)
            self._pump(0.1)
            return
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
        self._set_stream(target, goal)
        self._set_phase(Phase.FLYING if goal is not None else Phase.HOLDING)
        seq = goal.seq if goal is not None else 0
        while not self._suspended:
            current = self._goal
            if (current.seq if current is not None else 0) != seq:
                return
            if self._policy_quiet():
                self._return_to_rally()
                return
            self._io_once(0.02)

    def _set_stream(self, target: tuple[float, float, float], goal: Goal | None) -> None:
        """Stream a new target; its latency counts from the waypoint's arrival."""
        with self._lock:
            self._stream = target
            self._hold = target
            # A take-off in between is not latency: count from when flying could start.
            self._stream_set = max(goal.received, self._airborne_since) if goal else now()
        self._send_setpoint(target)

    def _land_at(self, goal: Goal) -> None:
        """Fly to the goal at altitude, land there, wait on the ground."""
        target = (goal.north, goal.east, -self.config.altitude_m)
        horizontal = self._position is not None and math.dist(
            self._position[:2], target[:2]) <= self.config.acceptance_radius_m
        if not self._airborne() and horizontal:
            self._landed(goal)
            return
        self._ensure_airborne()   # takes off if allowed; suspends otherwise
        if self._suspended:
            return
        self._set_stream(target, goal)
        self._set_phase(Phase.FLYING)
        while self._distance(target) > self.config.acceptance_radius_m:
            if self._goal is not goal or self._suspended:
                return
            self._io_once(0.02)
        if self._land_here():
            self._landed(goal)

    def _start_landing(self) -> None:
        """Stop streaming setpoints and command MAV_CMD_NAV_LAND where the vehicle is."""
        with self._lock:
            self._controlling = False
            self._stream = None
        self._set_phase(Phase.LANDING)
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
        # Wait for the auto-disarm, so that a later mode change is the pilot's or a reboot.
        self._wait(lambda: not self._armed, max(5.0, 2 * self.config.heartbeat_timeout_s))
        with self._lock:
            self._hold = None
            self._landed_mode = self._custom_mode
            self._takeoff_ok = not self._mission_over
        return True

    def _landed(self, goal: Goal) -> None:
        """Sit on the ground; the step is complete after ``min_step_s``."""
        if self._mission_over:
            self._set_phase(Phase.DONE)
            self._log("info", "mission over: landed")
            return
        self._set_phase(Phase.LANDED)
        while self._goal is goal and not self._suspended:
            if (self._step_done != goal.seq
                    and now() - goal.received >= self.config.min_step_s):
                self._step_done = goal.seq
                self._report_step("landed")
            self._io_once(0.05)

    def _stream_tick(self, t: float) -> None:
        with self._lock:
            target = self._stream
            goal = self._goal
        if target is None:
            return
        reached = self._distance(target) <= self.config.acceptance_radius_m
        rate = self.config.setpoint_rate_hz
        if reached and not (self._autopilot and self._autopilot.takeoff_by_setpoint):
            rate = 1.0  # ArduPilot holds the last target by itself; PX4 needs the stream
        if t - self._stream_sent >= 1.0 / rate:
            self._send_setpoint(target)
        self._check_step(goal, reached, t)

    def _distance(self, ned: tuple[float, float, float]) -> float:
        position = self._position
        if position is None:
            return math.inf
        return math.dist(position, ned)

    def _check_step(self, goal: Goal | None, reached: bool, t: float) -> None:
        key = goal.seq if goal is not None else 0
        if (key == self._step_done or not reached or self._mission_over
                or self._phase not in (Phase.FLYING, Phase.HOLDING)):
            return
        if goal is not None and goal.land:
            return
        if goal is not None and t - goal.received < self.config.min_step_s:
            return
        self._step_done = key
        self._report_step("flying" if goal is not None else "initial")

    # ------------------------------------------------------------------ the thread

    def _await_heartbeat(self) -> None:
        self._set_phase(Phase.WAITING_HEARTBEAT)
        self._log("info", f"waiting for the vehicle's HEARTBEAT on {self.url.text}")
        end = now() + self.config.connect_timeout_s
        while self._autopilot is None or now() - self._last_hb > self.config.heartbeat_timeout_s:
            if now() > end:
                raise LinkLost(f"no HEARTBEAT within {self.config.connect_timeout_s:g} s")
            try:
                self._io_once(0.05)
            except LinkLost:
                if self._eof:
                    raise

    def _after_reconnect(self) -> None:
        """After a link loss: keep flying only a vehicle still flying in our mode."""
        if not self._flown or self._suspended or self._mission_over:
            return
        if self._airborne() and self._in_guided():
            with self._lock:
                self._controlling = True
                self._stream = self._hold   # hold where we were until the next goal
            return
        state = "flying" if self._airborne() else "on the ground"
        armed = "armed" if self._armed else "disarmed"
        self._suspend(f"after a link loss the vehicle is {state}, {armed}, in "
                      f"{self.telemetry().mode} (rebooted or taken over)")

    def _run(self) -> None:
        delay = 0.25
        while True:
            try:
                if self._conn is None:
                    self._set_phase(Phase.CONNECTING)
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
                self._wait(lambda: self._landed_state != mavlink.MAV_LANDED_STATE_UNDEFINED,
                           1.0)
                self._after_reconnect()
                self._emit_status()
                self._fly()
            except Stopping:
                break
            except (LinkLost, OSError) as exc:
                if self._stop_requested:
                    break
                with self._lock:
                    was_up = self._autopilot is not None
                    self._controlling = False
                    self._stream = None   # nothing is sent until the vehicle is judged
                self._error(f"link lost: {exc}" if was_up else f"no link: {exc}")
                self._set_phase(Phase.LINK_LOST)
                self._close()
                if self._sleep(delay):
                    break
                delay = min(delay * 2, self.config.reconnect_max_s)
            except Exception as exc:  # keep flying code bugs from silently killing the link
                self._error(f"internal error: {exc!r}")
                if self._sleep(1.0):
                    break
        self._exit_sequence()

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
            with self._lock:
                self._phase = Phase.STOPPED
            self._emit_status()
            self._close()

    def _land_on_exit(self) -> None:
        self._start_landing()
        if self._wait(lambda: self._autopilot.is_landing(self._custom_mode),
                      max(2.5, 2 * self.config.heartbeat_timeout_s)):
            self._log("info", "land mode confirmed; the autopilot finishes the landing")
        else:
            self._log("warn", "land acknowledged but not confirmed by HEARTBEAT")
