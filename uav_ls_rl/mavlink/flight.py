# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The flight: take off, follow the grid waypoints, land, and never take the vehicle back.

:class:`Flight` runs in the bridge's worker thread as plain sequential code (wait for the
heartbeat, request telemetry, GUIDED or OFFBOARD, arm, take off, stream position targets,
land). Every wait pumps the link; between pump steps the flight drains the vehicle's events
and hands them to their judge (:class:`~uav_ls_rl.mavlink.safety.Safety`) or to the
commander, so the intake never calls into the flight.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Callable

from uav_ls_rl.mavlink.commands import CommandFailed, Commander
from uav_ls_rl.mavlink.link import LinkLost, now, Stopping
from uav_ls_rl.mavlink.phases import Phase, PhaseMachine
from uav_ls_rl.mavlink.safety import Safety
from uav_ls_rl.mavlink.stream import SetpointStream
from uav_ls_rl.mavlink.vehicle_setup import Preflight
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


class Flight:
    """The flight logic and its state: the goal, the phase, the steps, the stop request."""

    def __init__(self, config, geometry, link, vehicle, reporter):
        """Fly ``vehicle`` over ``link``; ``reporter`` says what happens."""
        self.config = config
        self.geometry = geometry
        self._link = link
        self._vehicle = vehicle
        self._reporter = reporter
        self._lock = threading.Lock()
        self._phases = PhaseMachine()
        self._setpoints = SetpointStream(lambda ned: link.send_setpoint(vehicle.target, ned))
        self._safety = Safety(vehicle, self._setpoints, reporter)
        self._authority = self._safety.authority
        self._commander = Commander(config, self._send_command, self._io_once, self.pump,
                                    self.link_up, vehicle.recent_statustext, reporter.log)
        self._preflight = Preflight(config, geometry, link, vehicle, self._commander, reporter,
                                    self)
        self._judges: dict[str, Callable[[object], None]] = {
            "heartbeat": self._judge_heartbeat, "statustext": self._safety.statustext,
            "ack": lambda ack: self._commander.on_ack(*ack),
            "position": lambda ned: reporter.call("position", *config.mapping.from_ned(*ned)),
            "battery": lambda _: reporter.tell("battery"),
            "error": reporter.error}
        self._stop_requested = False
        self._land_on_stop = config.land_on_exit
        self._exiting = False
        self._goal: Goal | None = None
        self._goal_seq = 0
        self._step_done = -1
        self._last_step_time = -math.inf

    # ------------------------------------------------------------------ asked from outside

    @property
    def setpoints(self) -> SetpointStream:
        """The setpoint stream (its counts and latencies)."""
        return self._setpoints

    @property
    def read_back(self) -> dict[str, list[tuple[float, float]]]:
        """Fence and rally points as read back from the autopilot (grid metres)."""
        return self._preflight.read_back

    def link_up(self) -> bool:
        """A connection and a live HEARTBEAT."""
        return self._link.connected and self._vehicle.heartbeat_fresh()

    def telemetry_fields(self) -> dict:
        """The :class:`~uav_ls_rl.mavlink.telemetry.Telemetry` fields the flight knows."""
        return dict(link_up=self.link_up(), phase=self._phases.phase.value,
                    suspended=self._authority.suspended, target_ned=self._setpoints.target,
                    preflight=self._preflight.state,
                    preflight_problems=self._preflight.problems,
                    failsafe=self._safety.failsafe,
                    failsafe_landing=self._safety.failsafe_landing)

    def set_goal(self, north: float, east: float, land: bool) -> bool:
        """A new waypoint; ``False`` (dropped) on a dead link or after the mission."""
        with self._lock:
            if not self.link_up() or self._authority.mission_over:
                return False
            self._goal_seq += 1
            self._goal = Goal(self._goal_seq, north, east, -self.config.altitude_m, land, now())
        return True

    def end_mission(self, land: bool) -> bool:
        """No more waypoints; land where it is if ``land``; ``False`` if already over."""
        with self._lock:
            if not self._authority.end_mission():
                return False
            target = self._setpoints.hold or self._setpoints.target
            if land and target is not None:
                self._goal_seq += 1
                self._goal = Goal(self._goal_seq, *target, True, now())
        return True

    def resume(self) -> tuple[bool, str]:
        """The operator's go-ahead after a suspension; ``(accepted, former reason)``."""
        return self._authority.resume(self.link_up())

    def request_stop(self, land: bool | None) -> None:
        """Stop at the next pump step; land first if ``land`` (``None``: ``land_on_exit``)."""
        self._stop_requested = True
        if land is not None:
            self._land_on_stop = land

    def close(self) -> None:
        """Close the link; the next HEARTBEAT names the vehicle again."""
        self._link.close()
        self._vehicle.forget_link()

    # ------------------------------------------------------------------ I/O and judging

    def _send_command(self, command: int, attempt: int, params: list[float]) -> None:
        self._link.send("command_long_send", *self._vehicle.target, command, attempt, *params)

    def _request_streams(self) -> None:
        self._link.send("request_data_stream_send", *self._vehicle.target,
                        mavlink.MAV_DATA_STREAM_ALL, int(self.config.telemetry_rate_hz), 1)

    def _io_once(self, timeout: float) -> None:
        """One step of I/O, then judge what the vehicle said, then stream."""
        if self._stop_requested and not self._exiting:
            raise Stopping()
        try:
            self._link.pump(timeout, self._vehicle.handle)
            if self._vehicle.autopilot is not None and not self._vehicle.heartbeat_fresh():
                raise LinkLost(f"no HEARTBEAT for {self.config.heartbeat_timeout_s:g} s")
        finally:
            while (event := self._vehicle.next_event()) is not None:
                self._judges[event[0]](event[1])
        self._stream_tick(now())

    def _judge_heartbeat(self, was_armed) -> None:
        self._safety.heartbeat(bool(was_armed), self._phases.phase)
        self._reporter.status()

    def pump(self, duration: float) -> None:
        """Do I/O for ``duration`` seconds (at least once)."""
        end = now() + duration
        while True:
            self._io_once(min(max(end - now(), 0.0), 0.02))
            if now() >= end:
                return

    def wait(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Pump until ``predicate()`` holds or ``timeout`` passes; return whether it held."""
        end = now() + timeout
        while not predicate():
            if now() >= end:
                return False
            self._io_once(min(end - now(), 0.02))
        return True

    def set_phase(self, phase: Phase) -> None:
        """Change the phase along the table, and say so."""
        if self._phases.go(phase):
            self._reporter.phase(phase)

    def suspend(self, reason: str) -> None:
        """Stop commanding and wait for the operator (see :class:`Safety`)."""
        self._safety.suspend(reason)

    # ------------------------------------------------------------------ flight steps

    def _airborne(self) -> bool:
        return not self._vehicle.on_ground()

    def _command(self, command: int, *params: float, retries: int | None = None) -> None:
        self._commander.command(command, *params, retries=retries)

    def _wait_position(self) -> tuple[float, float, float]:
        if not self.wait(lambda: self._vehicle.position is not None, 5.0):
            raise CommandFailed("no LOCAL_POSITION_NED from the autopilot")
        return self._vehicle.position

    def _ensure_guided(self) -> None:
        """Request the guided mode until a fresh HEARTBEAT confirms it."""
        ap, vehicle = self._vehicle.autopilot, self._vehicle
        for _ in range(5):
            if vehicle.in_guided():
                return
            self.set_phase(Phase.SETTING_MODE)
            self._command(mavlink.MAV_CMD_DO_SET_MODE, *ap.guided_params())
            seen = vehicle.heartbeats
            # Confirm from a HEARTBEAT sent after the ack, not from an older one.
            if self.wait(lambda: vehicle.heartbeats >= seen + 1 and vehicle.in_guided(),
                         max(2.5, 2.5 * self.config.heartbeat_timeout_s)):
                return
            self._reporter.log("warn", f"{ap.guided_name} acknowledged but HEARTBEAT shows "
                               f"{vehicle.mode}; requesting again")
        raise CommandFailed(f"{ap.guided_name} not confirmed by HEARTBEAT")

    def _ensure_airborne(self) -> None:
        """On the ground: guided mode, arm (retrying while not ready) and take off."""
        if self._airborne():
            if not self._vehicle.in_guided():
                if not self._authority.may_take_off():
                    self.suspend(f"flying in {self._vehicle.mode}")
                    return
                self._stream_before_offboard()   # the operator resumed: take it back
                self._ensure_guided()
            self._authority.take_control()
            return
        if not self._authority.may_take_off():
            self.suspend("on the ground, disarmed or rebooted; the bridge does not arm by "
                         "itself")
            return
        self._take_off()

    def _get_ready(self) -> None:
        """Hold point, preflight, guided mode and arming, retried until ``arm_timeout_s``.

        A SITL needs half a minute after boot (no position estimate, GUIDED refused or lost,
        arming refused): every step of getting ready is retried until then.
        """
        ap, vehicle = self._vehicle.autopilot, self._vehicle
        hold = None
        deadline = now() + self.config.arm_timeout_s
        while True:
            try:
                if hold is None:
                    north, east, _ = self._wait_position()
                    hold = (north, east, -self.config.altitude_m)
                    self._setpoints.hold_at(hold, stream=ap.takeoff_by_setpoint)
                if not self._preflight.run():
                    return   # suspended: the vehicle stays disarmed
                self._stream_before_offboard(hold)
                self._ensure_guided()
                if not vehicle.armed:
                    self.set_phase(Phase.ARMING)
                    self._stream_before_offboard(hold)
                    self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, retries=1)
                    self.wait(lambda: vehicle.armed,
                              max(2.5, 2 * self.config.heartbeat_timeout_s))
            except CommandFailed as exc:
                if now() > deadline:
                    raise CommandFailed(f"not ready to fly after "
                                        f"{self.config.arm_timeout_s:g} s: {exc}") from None
                self._reporter.note_error(f"arming: {exc}")
                self._reporter.log("warn", f"not ready to arm: {exc}{self._stream_state()}; "
                                   f"retrying in {self.config.arm_retry_s:g} s")
                self.pump(self.config.arm_retry_s)
                continue
            if vehicle.armed and vehicle.in_guided():
                self._preflight.home_at_final()
                return
            if now() > deadline:
                raise CommandFailed("could not arm in the guided mode")

    def _stream_before_offboard(self, hold=None) -> None:
        """Where the take-off is by setpoints (PX4): the stream runs before OFFBOARD or arming.

        PX4 refuses OFFBOARD, and arming in OFFBOARD, without a live setpoint stream; after
        a rest it sits disarmed in OFFBOARD. Whatever stopped the stream meanwhile, it is
        streaming ``hold`` (``None``: above where the vehicle is), for half a second,
        before each request.
        """
        if not self._vehicle.autopilot.takeoff_by_setpoint:
            return
        if self._setpoints.target is None:
            if hold is None:   # taking OFFBOARD back in flight
                north, east, _ = self._wait_position()
                hold = (north, east, -self.config.altitude_m)
                self._reporter.log("info", "streaming the hold point before OFFBOARD")
            else:
                self._reporter.log("warn", "the setpoint stream was stopped while getting "
                                   "ready; streaming the hold point again")
            self._setpoints.hold_at(hold)
        if self._setpoints.sent_age_s() > 0.2:
            self.pump(0.5)

    def _stream_state(self) -> str:
        """For a refused arming where the take-off is by setpoints: what the stream sends."""
        if not self._vehicle.autopilot.takeoff_by_setpoint:
            return ""
        target, age = self._setpoints.target, self._setpoints.sent_age_s()
        if target is None:
            return " (setpoint stream off)"
        return (f" (setpoint stream at ({target[0]:.1f}, {target[1]:.1f}, {target[2]:.1f}) "
                f"NED, last sent {age:.2f} s ago)")

    def _take_off(self) -> None:
        ap, vehicle = self._vehicle.autopilot, self._vehicle
        self._authority.taking_off()
        self._get_ready()
        if self._authority.suspended:
            return
        self.set_phase(Phase.TAKING_OFF)
        if not ap.takeoff_by_setpoint:
            for attempt in range(3):
                try:
                    self._command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0,
                                  self.config.altitude_m)
                    break
                except CommandFailed:
                    if attempt == 2 or vehicle.in_guided() or not vehicle.armed:
                        raise
                    self._ensure_guided()   # the mode fell back after arming
        ok = self.wait(lambda: vehicle.position is not None
                       and -vehicle.position[2] >= self.config.altitude_m
                       - self.config.acceptance_radius_m, self.config.takeoff_timeout_s)
        if not ok:
            raise CommandFailed(f"take-off did not reach {self.config.altitude_m:g} m")
        if not vehicle.in_guided():
            self.suspend(f"mode changed to {vehicle.mode} during take-off")
            return
        self._setpoints.stream_hold()
        self._authority.airborne()
        self._setpoints.airborne()
        self._reporter.log("info", f"airborne at {self.config.altitude_m:g} m")

    def _fly(self) -> None:
        """Follow the goals until shutdown or link loss."""
        while True:
            try:
                self._fly_once()
            except CommandFailed as exc:
                if not self._authority.controlling:
                    self._setpoints.stop()
                self._reporter.error(str(exc))
                self.pump(max(self.config.arm_retry_s, 1.0))

    def _fly_once(self) -> None:
        if self._authority.suspended:
            self.set_phase(Phase.SUSPENDED)
            self._safety.tell_failsafe_landing(self.config.mapping,
                                               self.geometry.rally_points_m)
            self.pump(0.1)
            return
        goal = self._goal
        if self._authority.mission_over and (goal is None or not goal.land
                                             or not self._airborne()):
            self.set_phase(Phase.DONE)
            self.pump(0.1)
            return
        if goal is not None and goal.land:
            self._land_at(goal)
            return
        self._ensure_airborne()   # on the first start: take off and hold where we are
        if self._authority.suspended:
            return
        target = (goal.north, goal.east, goal.down) if goal is not None else self._setpoints.hold
        if target is None:
            north, east, _ = self._wait_position()
            target = (north, east, -self.config.altitude_m)
        self._setpoints.aim(target, goal.received if goal is not None else None)
        self.set_phase(Phase.FLYING if goal is not None else Phase.HOLDING)
        seq = goal.seq if goal is not None else 0
        while not self._authority.suspended:
            current = self._goal
            if (current.seq if current is not None else 0) != seq:
                return
            if self._policy_quiet():
                self._return_to_rally()
                return
            self._io_once(0.02)

    def _policy_quiet(self) -> bool:
        """Flying, the step reported, and no waypoint since for ``policy_timeout_s``."""
        goal = self._goal
        key = goal.seq if goal is not None else 0
        if (not self._authority.may_command() or not self._authority.controlling
                or self._step_done != key):
            return False
        return now() - self._last_step_time > self.config.policy_timeout_s

    def _return_to_rally(self) -> None:
        """The policy went quiet: RTL, which goes to the nearest rally point and lands."""
        quiet = now() - self._last_step_time
        self._safety.policy_quiet(f"policy quiet: no waypoint for {quiet:.1f} s "
                                  f"(policy_timeout_s {self.config.policy_timeout_s:g}); RTL "
                                  "to the nearest rally point")
        ap = self._vehicle.autopilot
        try:
            self._command(mavlink.MAV_CMD_DO_SET_MODE, *ap.set_mode_params(ap.rtl_name))
            self._reporter.log("warn", f"{ap.rtl_name} commanded: the autopilot returns to "
                               "the nearest rally point and lands")
        except CommandFailed as exc:
            self._reporter.error(f"policy quiet, and {ap.rtl_name} failed: {exc}; the vehicle "
                                 "holds")

    def _land_at(self, goal: Goal) -> None:
        """Fly to the goal at altitude, land there, wait on the ground."""
        target = (goal.north, goal.east, -self.config.altitude_m)
        position = self._vehicle.position
        # Landed at the goal's grid point: stay. The landing starts within the acceptance
        # radius and may touch down a little further (PX4 at speed: 2 m); a vehicle on the
        # ground counts where it snaps to the grid, as the mission's steps count it.
        on_point = max(self.config.acceptance_radius_m, 0.5 * self.geometry.cell_m)
        horizontal = position is not None and math.dist(position[:2], target[:2]) < on_point
        if not self._airborne() and horizontal:
            self._landed(goal)
            return
        self._ensure_airborne()   # takes off if allowed; suspends otherwise
        if self._authority.suspended:
            return
        self._setpoints.aim(target, goal.received)
        self.set_phase(Phase.FLYING)
        while self._distance(target) > self.config.acceptance_radius_m:
            if self._goal is not goal or self._authority.suspended:
                return
            self._io_once(0.02)
        if self._land_here():
            self._landed(goal)

    def _start_landing(self) -> None:
        """Stop streaming setpoints and command MAV_CMD_NAV_LAND where the vehicle is."""
        self._authority.release_control()
        self._setpoints.stop()
        self.set_phase(Phase.LANDING)
        self._command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0)

    def _land_here(self) -> bool:
        """Land where we are; ``False`` if the pilot or a failsafe took over meanwhile."""
        self._start_landing()
        ap, vehicle = self._vehicle.autopilot, self._vehicle
        confirm = max(2.5, 2 * self.config.heartbeat_timeout_s)
        if not self.wait(lambda: ap.is_landing(vehicle.custom_mode) or vehicle.on_ground(),
                         confirm):
            raise CommandFailed("MAV_CMD_NAV_LAND acknowledged but not confirmed by HEARTBEAT")
        if not self.wait(lambda: vehicle.on_ground() or not ap.is_landing(vehicle.custom_mode),
                         self.config.land_timeout_s):
            raise CommandFailed("landing not finished in time")
        if not vehicle.on_ground():
            self.suspend(f"mode changed to {vehicle.mode} during the landing")
            return False
        # Wait for the auto-disarm, so that a later mode change is the pilot's or a reboot.
        self.wait(lambda: not vehicle.armed, max(5.0, 2 * self.config.heartbeat_timeout_s))
        self._setpoints.hold_at(None, stream=False)
        self._authority.landed(vehicle.custom_mode)
        return True

    def _landed(self, goal: Goal) -> None:
        """Sit on the ground; the step is complete after ``min_step_s``."""
        if self._authority.mission_over:
            self.set_phase(Phase.DONE)
            self._reporter.log("info", "mission over: landed")
            return
        self.set_phase(Phase.LANDED)
        while self._goal is goal and not self._authority.suspended:
            if (self._step_done != goal.seq
                    and now() - goal.received >= self.config.min_step_s):
                self._report_step(goal.seq, "landed")
            self._io_once(0.05)

    def _stream_tick(self, t: float) -> None:
        target = self._setpoints.target
        if target is None:
            return
        goal = self._goal
        reached = self._distance(target) <= self.config.acceptance_radius_m
        ap = self._vehicle.autopilot
        rate = self.config.setpoint_rate_hz
        if reached and not (ap and ap.takeoff_by_setpoint):
            rate = 1.0  # ArduPilot holds the last target by itself; PX4 needs the stream
        if self._setpoints.due(t, rate):
            self._setpoints.send(target)
        self._check_step(goal, reached, t)

    def _distance(self, ned: tuple[float, float, float]) -> float:
        position = self._vehicle.position
        return math.inf if position is None else math.dist(position, ned)

    def _check_step(self, goal: Goal | None, reached: bool, t: float) -> None:
        key = goal.seq if goal is not None else 0
        if (key == self._step_done or not reached or self._authority.mission_over
                or self._phases.phase not in (Phase.FLYING, Phase.HOLDING)):
            return
        if goal is not None and (goal.land or t - goal.received < self.config.min_step_s):
            return
        self._report_step(key, "flying" if goal is not None else "initial")

    def _report_step(self, key: int, kind: str) -> None:
        self._step_done = key
        self._last_step_time = now()
        self._reporter.step(kind)

    # ------------------------------------------------------------------ the thread

    def _await_heartbeat(self) -> None:
        self.set_phase(Phase.WAITING_HEARTBEAT)
        self._reporter.log("info", f"waiting for the vehicle's HEARTBEAT on "
                           f"{self._link.url.text}")
        end = now() + self.config.connect_timeout_s
        while not self._vehicle.heartbeat_fresh():
            if now() > end:
                raise LinkLost(f"no HEARTBEAT within {self.config.connect_timeout_s:g} s")
            try:
                self._io_once(0.05)
            except LinkLost:
                if self._link.eof:
                    raise

    def _after_reconnect(self) -> None:
        """After a link loss: keep flying only a vehicle still flying in our mode."""
        if not self._authority.flown or not self._authority.may_command():
            return
        vehicle = self._vehicle
        if self._airborne() and vehicle.in_guided():
            self._authority.take_control()
            self._setpoints.stream_hold()   # hold where we were until the next goal
            return
        state = "flying" if self._airborne() else "on the ground"
        armed = "armed" if vehicle.armed else "disarmed"
        self.suspend(f"after a link loss the vehicle is {state}, {armed}, in {vehicle.mode} "
                     "(rebooted or taken over)")

    def _connect(self) -> None:
        """Open the link if needed, wait for the vehicle, ask for telemetry, judge it."""
        if not self._link.is_open:
            self.set_phase(Phase.CONNECTING)
            self._link.open()
        self._await_heartbeat()
        vehicle = self._vehicle
        vehicle.forget_position()
        self._reporter.log("info", f"link up: {vehicle.autopilot.name}, mode {vehicle.mode}, "
                           f"{'armed' if vehicle.armed else 'disarmed'}")
        self._reporter.clear_error()
        self._commander.request_telemetry(self._request_streams)
        self.wait(lambda: vehicle.position is not None, 3.0)
        self.wait(lambda: vehicle.landed_state != mavlink.MAV_LANDED_STATE_UNDEFINED, 1.0)
        self._after_reconnect()
        self._reporter.status()

    def run(self) -> None:
        """The worker thread: connect, fly, reconnect after a link loss, exit."""
        delay = 0.25
        while True:
            try:
                self._connect()
                delay = 0.25
                self._fly()
            except Stopping:
                break
            except (LinkLost, OSError) as exc:
                if self._stop_requested:
                    break
                was_up = self._vehicle.autopilot is not None
                self._authority.release_control()
                self._setpoints.stop()   # nothing is sent until the vehicle is judged
                self._reporter.error(f"link lost: {exc}" if was_up else f"no link: {exc}")
                self.set_phase(Phase.LINK_LOST)
                self.close()
                if self._link.sleep(delay, lambda: self._stop_requested):
                    break
                delay = min(delay * 2, self.config.reconnect_max_s)
            except Exception as exc:  # keep flying code bugs from silently killing the link
                self._reporter.error(f"internal error: {exc!r}")
                self.set_phase(Phase.CONNECTING)   # start again from the link, along the table
                if self._link.sleep(1.0, lambda: self._stop_requested):
                    break
        self._exit_sequence()

    def _exit_sequence(self) -> None:
        self._exiting = True
        try:
            alive = self.link_up()
            if self._land_on_stop and alive and self._airborne():
                self._reporter.log("warn", "shutting down while flying: landing")
                self._land_on_exit()
            elif alive and self._airborne():
                self._reporter.log("warn", "shutting down while flying, land_on_exit is "
                                   "false: the vehicle keeps its last target")
            elif self._land_on_stop and not alive and self._setpoints.hold is not None:
                self._reporter.log("error", "shutting down without a live link: cannot land; "
                                   "the autopilot's own link-loss failsafe applies")
        except (LinkLost, CommandFailed, OSError) as exc:
            self._reporter.error(f"landing on exit failed: {exc}")
        finally:
            self._phases.go(Phase.STOPPED)
            self._reporter.status()
            self.close()

    def _land_on_exit(self) -> None:
        self._start_landing()
        ap, vehicle = self._vehicle.autopilot, self._vehicle
        if self.wait(lambda: ap.is_landing(vehicle.custom_mode),
                     max(2.5, 2 * self.config.heartbeat_timeout_s)):
            self._reporter.log("info", "land mode confirmed; the autopilot finishes the "
                               "landing")
        else:
            self._reporter.log("warn", "land acknowledged but not confirmed by HEARTBEAT")
