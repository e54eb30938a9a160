# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The MAVLink bridge core against the test vehicle, over real loopback TCP and UDP."""

from __future__ import annotations

import math
import os
import socket
import sys
import time
from collections import deque

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mav_vehicle import (GUIDED, LOITER, PX4_HOLD, PX4_OFFBOARD, STABILIZE,  # noqa: E402
                         MavVehicle, mav2)
from nodes_support import wait_for  # noqa: E402

from uav_ls_rl.errors import UserError  # noqa: E402
from uav_ls_rl.mavlink import (POSITION_ONLY_MASK, BridgeConfig,  # noqa: E402
                               FlightController, GridMapping, MissionEnergy, Telemetry,
                               check_waypoint, parse_fcu_url)
from uav_ls_rl.mavlink.phases import Phase, PhaseError, check_transition  # noqa: E402
from uav_ls_rl.mission import MissionModel  # noqa: E402
from uav_ls_rl.scenario import load_scenario  # noqa: E402

ARM = mav2.MAV_CMD_COMPONENT_ARM_DISARM
TAKEOFF = mav2.MAV_CMD_NAV_TAKEOFF
LAND_CMD = mav2.MAV_CMD_NAV_LAND
SET_MODE = mav2.MAV_CMD_DO_SET_MODE
INTERVAL = mav2.MAV_CMD_SET_MESSAGE_INTERVAL
ALT = 40.0


def fast_config(url: str, **changes) -> BridgeConfig:
    """A config with short timeouts so each flight takes seconds, not minutes."""
    values = dict(fcu_url=url, altitude_m=ALT, heartbeat_timeout_s=0.5, arm_retry_s=0.2,
                  ack_timeout_s=0.3, min_step_s=0.05, connect_timeout_s=3.0,
                  reconnect_max_s=0.4, takeoff_timeout_s=10.0, land_timeout_s=10.0,
                  preflight="off")   # the test vehicle has no parameters or fence to check
    values.update(changes)
    return BridgeConfig(**values)


def free_udp_port() -> int:
    """A free loopback UDP port (for a ``udpin`` bridge)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture
def fleet():
    """Start vehicles and controllers; stop them all however the test ends."""
    vehicles, controllers = [], []

    class Fleet:
        def vehicle(self, **kwargs) -> MavVehicle:
            vehicle = MavVehicle(**kwargs).start()
            vehicles.append(vehicle)
            return vehicle

        def controller(self, config: BridgeConfig) -> FlightController:
            controller = FlightController(config)
            controllers.append(controller)
            controller.steps = []
            controller.on_step = controller.steps.append
            controller.start()
            return controller

    yield Fleet()
    for controller in controllers:
        controller.shutdown(land=False, timeout_s=5)
    for vehicle in vehicles:
        vehicle.stop()
    assert not any(c.running for c in controllers)


def airborne(vehicle: MavVehicle, controller: FlightController, timeout: float = 15.0):
    """Wait for the bridge's own start-up: armed, at altitude, holding."""
    vehicle.wait_for(lambda: vehicle.armed and vehicle.altitude > ALT - 1.5, timeout,
                     "take-off to altitude")
    wait_for(lambda: controller.telemetry().phase == "holding", timeout, "holding")


def at(vehicle: MavVehicle, x: float, y: float, radius: float = 2.0) -> bool:
    """Whether the vehicle is within ``radius`` of grid ``(x, y)`` horizontally."""
    north, east, _ = vehicle.position
    return math.hypot(north - y, east - x) <= radius


def setpoints(vehicle: MavVehicle, after: float = 0.0) -> list:
    """SET_POSITION_TARGET_LOCAL_NED messages the vehicle received after ``after``."""
    return [r for r in vehicle.messages("SET_POSITION_TARGET_LOCAL_NED") if r.time > after]


def px4_airborne(fleet, **changes):
    """A PX4-like vehicle on UDP (it sends to a ``udpin`` bridge), the bridge airborne on it."""
    port = free_udp_port()
    vehicle = fleet.vehicle(transport="udp", autopilot="px4", arm_refusal_s=0.3,
                            udp_peer=("127.0.0.1", port))
    controller = fleet.controller(fast_config(f"udpin:127.0.0.1:{port}", **changes))
    airborne(vehicle, controller)
    return vehicle, controller


# --------------------------------------------------------------------------- flights


def test_full_sequence_ardupilot_tcp(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.8)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)

    # Telemetry was requested, and before any mode change.
    intervals = vehicle.commands(INTERVAL)
    assert {int(r.msg.param1) for r in intervals} >= {32, 147, 1, 245}
    assert intervals[0].time < vehicle.commands(SET_MODE)[0].time
    # Arming was refused at first (with STATUSTEXT) and retried until accepted.
    arms = vehicle.commands(ARM)
    assert len(arms) >= 2 and all(r.mode == GUIDED for r in arms[-1:])
    assert "arming" in controller.telemetry().last_error
    takeoffs = vehicle.commands(TAKEOFF)
    assert len(takeoffs) == 1 and takeoffs[0].msg.param7 == pytest.approx(ALT)
    assert takeoffs[0].mode == GUIDED and takeoffs[0].armed
    # Our heartbeat: an onboard controller, about 1 Hz.
    beats = [r for r in vehicle.messages("HEARTBEAT")]
    assert beats and all(r.msg.type == mav2.MAV_TYPE_ONBOARD_CONTROLLER for r in beats)
    span = beats[-1].time - beats[0].time
    assert span > 0 and 0.6 <= (len(beats) - 1) / span <= 1.6
    wait_for(lambda: controller.steps, 3, "the first step, after take-off")
    assert controller.steps[0].position_ned[2] == pytest.approx(-ALT, abs=2.0)

    t0 = time.monotonic()
    assert controller.set_goal(300.0, 200.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 300, 200), 10, "waypoint (300, 200)")
    t_reached = time.monotonic()
    sent = setpoints(vehicle, t0)
    assert sent, "no position target"
    target = sent[-1].msg
    assert (target.coordinate_frame, target.type_mask) == (mav2.MAV_FRAME_LOCAL_NED,
                                                           POSITION_ONLY_MASK)
    assert (target.x, target.y, target.z) == pytest.approx((200.0, 300.0, -ALT))
    wait_for(lambda: len(controller.steps) >= 2, 5, "step after reaching the waypoint")

    # Re-sent at setpoint_rate_hz (10) until reached; then ArduPilot gets a 1 Hz keep-alive.
    flying_s = t_reached - t0
    assert flying_s > 1.0 and len(sent) >= 0.6 * 10 * flying_s
    t1 = time.monotonic()
    t2 = vehicle.wait_heartbeats(3)                  # about 2 s of the bridge's 1 Hz beat
    kept = [r for r in setpoints(vehicle, t1) if r.time <= t2]
    assert 1 <= len(kept) <= 5 < 0.5 * 10 * (t2 - t1)    # 10 Hz would be about 20

    # z = 0: fly there, land, auto-disarm.
    assert controller.set_goal(300.0, 300.0, 0.0)
    vehicle.wait_for(lambda: not vehicle.armed and vehicle.on_ground, 10, "landed")
    assert at(vehicle, 300, 300) and len(vehicle.commands(LAND_CMD)) == 1
    wait_for(lambda: controller.telemetry().phase == "landed", 5, "landed phase")
    t_landed = time.monotonic()

    # The next flying waypoint takes off again first.
    assert controller.set_goal(400.0, 300.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 400, 300) and vehicle.altitude > ALT - 2, 10,
                     "re-take-off and waypoint (400, 300)")
    takeoffs = vehicle.commands(TAKEOFF)
    assert len(takeoffs) == 2 and takeoffs[1].time > t_landed
    moved = [r for r in setpoints(vehicle, t_landed) if r.msg.y == pytest.approx(400.0)]
    assert moved and moved[0].time > takeoffs[1].time
    assert not controller.telemetry().error_active


def test_full_sequence_px4_udp(fleet):
    vehicle, controller = px4_airborne(fleet)
    assert controller.telemetry().autopilot == "px4"
    offboard = [r for r in vehicle.commands(SET_MODE) if int(r.msg.param2) == 6]
    assert offboard, "OFFBOARD never requested"
    # Setpoints were streaming before the switch to OFFBOARD; no NAV_TAKEOFF on PX4.
    before = setpoints(vehicle)
    assert before and before[0].time < offboard[0].time - 0.3
    assert vehicle.commands(TAKEOFF) == []
    assert vehicle.mode == PX4_OFFBOARD

    assert controller.set_goal(0.0, 200.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 0, 200), 10, "waypoint (0, 200)")
    # PX4 needs the stream to continue after the target is reached.
    t_reached = time.monotonic()
    t_end = vehicle.wait_heartbeats(2)
    assert len([r for r in setpoints(vehicle, t_reached) if r.time <= t_end]) \
        >= 0.5 * 10 * (t_end - t_reached)
    assert controller.set_goal(0.0, 200.0, 0.0)
    vehicle.wait_for(lambda: not vehicle.armed and vehicle.on_ground, 10, "landed")
    assert at(vehicle, 0, 200)
    wait_for(lambda: controller.telemetry().phase == "landed", 5, "landed phase")
    assert vehicle.mode == PX4_OFFBOARD   # back in OFFBOARD, disarmed, the stream stopped
    t_landed = time.monotonic()
    vehicle.wait_heartbeats(2)
    assert not [r for r in setpoints(vehicle, t_landed) if r.time > t_landed + 0.2]

    # After the rest: re-armed in OFFBOARD with the stream live at the landed position.
    assert controller.set_goal(0.0, 300.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 0, 300) and vehicle.altitude > ALT - 2, 10,
                     "re-take-off and waypoint (0, 300)")
    arms = [r for r in vehicle.commands(ARM) if r.msg.param1 == 1 and r.time > t_landed]
    assert arms and arms[0].mode == PX4_OFFBOARD, "not re-armed in OFFBOARD"
    before = [r for r in setpoints(vehicle, t_landed) if r.time < arms[0].time]
    assert before and arms[0].time - before[-1].time < 0.5, "no live stream at the re-arm"
    assert (before[-1].msg.x, before[-1].msg.y, before[-1].msg.z) == pytest.approx(
        (200.0, 0.0, -ALT), abs=1.0)
    assert not [t for t, e in vehicle.events if e.startswith("ignored")]


def test_re_arm_refused_after_a_rest_stays_landed_and_says_why(fleet):
    # The autopilot refuses every re-arm: the take-off gives up after arm_timeout_s, and
    # the next goal, a rest where the vehicle is, goes to the landed phase along the table.
    vehicle, controller = px4_airborne(fleet, arm_timeout_s=1.0)
    assert controller.set_goal(0.0, 0.0, 0.0)
    wait_for(lambda: controller.telemetry().phase == "landed", 10, "landed phase")
    vehicle.reject_always[ARM] = mav2.MAV_RESULT_TEMPORARILY_REJECTED
    assert controller.set_goal(0.0, 100.0, ALT)
    wait_for(lambda: "not ready to fly after 1 s" in controller.telemetry().last_error, 15,
             "the take-off given up")
    assert controller.set_goal(0.0, 0.0, 0.0)   # rest where it is
    wait_for(lambda: controller.telemetry().phase == "landed", 10, "landed again")
    assert "internal error" not in controller.telemetry().last_error
    assert not vehicle.armed and controller.running


def test_a_rest_landed_off_the_point_stays_on_the_ground(fleet):
    # PX4 at speed touches down a few metres from the point it was sent to land on; the
    # next landed step at that grid point rests there, it does not take off and re-land.
    vehicle, controller = px4_airborne(fleet)
    assert controller.set_goal(0.0, 0.0, 0.0)
    wait_for(lambda: controller.telemetry().phase == "landed", 10, "landed phase")
    vehicle.wait_for(lambda: not vehicle.armed, 5, "disarmed")
    arms, steps = len(vehicle.commands(ARM)), len(controller.steps)
    assert controller.set_goal(0.0, 3.0, 0.0)   # 3 m off: beyond acceptance_radius_m
    wait_for(lambda: len(controller.steps) == steps + 1, 5, "the landed step")
    assert controller.steps[-1].step == "landed"
    vehicle.wait_heartbeats(2)
    assert len(vehicle.commands(ARM)) == arms and not vehicle.armed
    assert controller.set_goal(0.0, 100.0, 0.0)   # the next grid point: fly there
    vehicle.wait_for(lambda: at(vehicle, 0, 100) and vehicle.on_ground, 10, "at (0, 100)")


def test_udpout_ardupilot(fleet):
    vehicle = fleet.vehicle(transport="udp", arm_refusal_s=0.2)
    controller = fleet.controller(fast_config(vehicle.url))   # udpout: the vehicle listens
    airborne(vehicle, controller)
    assert controller.set_goal(100.0, 0.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 100, 0), 10, "waypoint (100, 0)")


def test_guided_acked_then_lost_is_requested_again(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.9, guided_quirk=True,
                            quirk_revert_s=0.3)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    lost = [t for t, e in vehicle.events if e.startswith("guided lost")]
    assert len(lost) == 1
    guided = [r for r in vehicle.commands(SET_MODE) if int(r.msg.param2) == GUIDED]
    assert len(guided) >= 2 and guided[-1].time > lost[0]
    takeoff = vehicle.commands(TAKEOFF)
    assert takeoff and takeoff[-1].time > guided[-1].time and takeoff[-1].mode == GUIDED


def test_sitl_like_warm_up_is_waited_out(fleet):
    # No position estimate at first (no LOCAL_POSITION_NED), GUIDED refused twice, arming
    # refused, and GUIDED lost once: the bridge still gets airborne by itself.
    vehicle = fleet.vehicle(transport="tcp", position_after_s=1.2, arm_refusal_s=2.6,
                            guided_quirk=True, quirk_revert_s=0.3)
    vehicle.reject[SET_MODE] = deque([mav2.MAV_RESULT_FAILED] * 2)
    controller = fleet.controller(fast_config(vehicle.url, arm_retry_s=0.3))
    airborne(vehicle, controller, timeout=20)
    guided = [r for r in vehicle.commands(SET_MODE) if int(r.msg.param2) == GUIDED]
    assert guided[0].time - vehicle.boot_time >= 1.2    # waited for a position first
    assert len(guided) >= 4                              # 2 refused, 1 lost, 1 kept
    arms = vehicle.commands(ARM)
    assert len(arms) >= 2 and arms[-1].time - vehicle.boot_time >= 2.6
    assert vehicle.commands(TAKEOFF)[0].mode == GUIDED


def test_temporarily_rejected_is_retried_with_backoff(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    vehicle.reject[TAKEOFF] = deque([mav2.MAV_RESULT_TEMPORARILY_REJECTED] * 2)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    times = [r.time for r in vehicle.commands(TAKEOFF)]
    assert len(times) == 3
    assert times[2] - times[1] > times[1] - times[0] > 0.15   # 0.2 s then 0.4 s


def test_denied_command_is_reported_and_retried_later(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    vehicle.reject_always[TAKEOFF] = mav2.MAV_RESULT_DENIED
    controller = fleet.controller(fast_config(vehicle.url))
    wait_for(lambda: "MAV_CMD_NAV_TAKEOFF refused: DENIED" in
             controller.telemetry().last_error, 10, "the denial reported")
    tel = controller.telemetry()
    assert tel.error_active and tel.link_up and controller.running
    assert vehicle.on_ground and vehicle.altitude == 0.0
    first = len(vehicle.commands(TAKEOFF))
    wait_for(lambda: len(vehicle.commands(TAKEOFF)) > first, 5, "a later retry")
    del vehicle.reject_always[TAKEOFF]
    airborne(vehicle, controller)
    wait_for(lambda: not controller.telemetry().error_active, 5, "error cleared")


def test_no_ack_fails_after_retries_and_telemetry_falls_back(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    vehicle.reject_always[INTERVAL] = mav2.MAV_RESULT_UNSUPPORTED
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)   # position came through REQUEST_DATA_STREAM instead
    assert vehicle.messages("REQUEST_DATA_STREAM")
    assert controller.telemetry().position_ned is not None


def test_never_arms_without_a_live_heartbeat(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=3.0)
    vehicle.heartbeat_on = False
    controller = fleet.controller(fast_config(vehicle.url))
    vehicle.wait_heartbeats(2)    # the bridge talks, but it has not heard the vehicle
    assert vehicle.commands() == [], "commanded a vehicle it never heard"
    tel = controller.telemetry()
    assert not tel.link_up and tel.phase == "waiting for heartbeat"

    vehicle.heartbeat_on = True
    vehicle.wait_for(lambda: len(vehicle.commands(ARM)) >= 1, 10, "an arming try")
    vehicle.heartbeat_on = False        # silent in the middle of the arming retries
    t_silent = time.monotonic()
    wait_for(lambda: not controller.telemetry().link_up, 5, "link loss detected")
    vehicle.wait_heartbeats(2)
    late = [r for r in vehicle.commands(ARM) + vehicle.commands(TAKEOFF)
            if r.time > t_silent + 0.5 + 0.15]
    assert late == [] and not vehicle.armed
    assert not controller.telemetry().link_up


@pytest.mark.parametrize("transport", ["tcp", "udp"])
def test_link_loss_and_recovery_resumes_holding(fleet, transport):
    vehicle = fleet.vehicle(transport=transport, arm_refusal_s=0.0)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    assert controller.set_goal(200.0, 100.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 200, 100), 10, "waypoint (200, 100)")

    vehicle.drop_link()
    wait_for(lambda: not controller.telemetry().link_up, 3, "link loss detected")
    wait_for(lambda: "link lost" in controller.telemetry().last_error, 3, "error")
    assert controller.set_goal(500.0, 500.0, ALT) is False    # no new targets
    t_back = time.monotonic()
    vehicle.restore_link()
    wait_for(lambda: controller.telemetry().link_up, 10, "reconnect")
    vehicle.wait_for(lambda: len(setpoints(vehicle, t_back)) >= 2, 5, "setpoints resumed")
    resumed = setpoints(vehicle, t_back)
    assert all((r.msg.x, r.msg.y) == pytest.approx((100.0, 200.0)) for r in resumed)
    assert [r for r in vehicle.commands() if r.time > t_back
            and r.msg.command in (ARM, TAKEOFF)] == []
    assert at(vehicle, 200, 100) and vehicle.armed
    assert controller.set_goal(300.0, 100.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 300, 100), 10, "waypoint after recovery")


def test_pilot_mode_change_suspends_the_bridge(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    vehicle.set_mode_external(LOITER)
    wait_for(lambda: controller.telemetry().suspended, 3, "suspension")
    t0 = time.monotonic() + 0.2
    controller.set_goal(500.0, 0.0, ALT)
    vehicle.wait_heartbeats(2)
    assert setpoints(vehicle, t0) == [] and vehicle.mode == LOITER
    assert not [r for r in vehicle.commands(SET_MODE) if r.time > t0]
    vehicle.set_mode_external(GUIDED)   # the pilot selects GUIDED: still no targets
    vehicle.wait_heartbeats(2)
    assert setpoints(vehicle, t0) == [] and controller.telemetry().suspended
    assert controller.resume()[0]       # the operator's ~/resume
    vehicle.wait_for(lambda: at(vehicle, 500, 0), 10, "waypoint after resume")
    assert controller.resume() == (False, "not suspended")


def test_px4_resume_in_flight_streams_before_taking_offboard_back(fleet):
    vehicle, controller = px4_airborne(fleet)
    vehicle.set_mode_external(PX4_HOLD)   # the pilot: Hold
    wait_for(lambda: controller.telemetry().suspended, 3, "suspension")
    t0 = time.monotonic() + 0.2
    vehicle.wait_heartbeats(2)
    assert setpoints(vehicle, t0) == []
    assert controller.resume()[0]
    assert controller.set_goal(0.0, 300.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 0, 300), 10, "waypoint after resume")
    offboard = [r for r in vehicle.commands(SET_MODE) if r.time > t0]
    assert offboard and offboard[-1].mode == PX4_HOLD   # the bridge took OFFBOARD back
    before = [r for r in setpoints(vehicle, t0) if r.time < offboard[0].time]
    assert before and offboard[0].time - before[-1].time < 0.5   # with a live stream
    assert not [t for t, e in vehicle.events if e.startswith("ignored")]


def test_pilot_takeover_during_landing_is_respected(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0, land_mps=8.0)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    assert controller.set_goal(0.0, 0.0, 0.0)
    vehicle.wait_for(lambda: vehicle.commands(LAND_CMD) and vehicle.altitude < ALT - 3, 5,
                     "descending")
    vehicle.set_mode_external(LOITER)
    wait_for(lambda: "during the landing" in controller.telemetry().suspended, 3,
             "suspension")
    t0 = time.monotonic()
    vehicle.wait_heartbeats(2)
    assert len(vehicle.commands(LAND_CMD)) == 1 and setpoints(vehicle, t0) == []
    assert vehicle.mode == LOITER and vehicle.altitude > 10


def test_land_on_exit(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    controller.shutdown()
    assert not controller.running and len(vehicle.commands(LAND_CMD)) == 1
    vehicle.wait_for(lambda: vehicle.on_ground and not vehicle.armed, 10, "landed")


def test_no_land_on_exit_when_disabled(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    controller = fleet.controller(fast_config(vehicle.url, land_on_exit=False))
    airborne(vehicle, controller)
    controller.shutdown()
    vehicle.wait_for(lambda: vehicle._client is None, 5, "the bridge's disconnect")
    assert vehicle.commands(LAND_CMD) == [] and vehicle.armed and vehicle.altitude > 30


def test_waits_for_a_late_tcp_autopilot(fleet):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    controller = fleet.controller(fast_config(f"tcp:127.0.0.1:{port}"))
    wait_for(lambda: "Connection refused" in controller.telemetry().last_error, 3,
             "refused connection reported")
    assert controller.running and not controller.telemetry().link_up


def test_reboot_mid_mission_suspends_until_resume(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    assert controller.set_goal(200.0, 0.0, ALT)
    vehicle.wait_for(lambda: at(vehicle, 200, 0), 10, "waypoint (200, 0)")
    t_reboot = time.monotonic()
    vehicle.reboot()
    wait_for(lambda: "after a link loss" in controller.telemetry().suspended, 10,
             "suspension after the reboot")
    assert controller.set_goal(300.0, 0.0, ALT)
    vehicle.wait_heartbeats(3)
    after = [r for r in vehicle.commands() if r.time > t_reboot
             and r.msg.command in (ARM, TAKEOFF, SET_MODE)]
    assert after == [] and not vehicle.armed and setpoints(vehicle, t_reboot) == []
    assert controller.telemetry().phase == "suspended"
    t_resume = time.monotonic()
    assert controller.resume()[0]
    vehicle.wait_for(lambda: at(vehicle, 300, 0) and vehicle.altitude > ALT - 2, 15,
                     "take-off and waypoint after ~/resume")
    assert vehicle.commands(TAKEOFF)[-1].time > t_resume


def test_mode_change_while_landed_suspends(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    assert controller.set_goal(100.0, 0.0, 0.0)
    wait_for(lambda: controller.telemetry().phase == "landed", 15, "landed")
    vehicle.set_mode_external(STABILIZE)
    wait_for(lambda: "while landed" in controller.telemetry().suspended, 5, "suspension")
    t0 = time.monotonic()
    assert controller.set_goal(200.0, 0.0, ALT)
    vehicle.wait_heartbeats(2)
    assert [r for r in vehicle.commands() if r.time > t0] == [] and vehicle.on_ground


def test_end_of_mission_lands_where_it_is_and_stays(fleet):
    vehicle = fleet.vehicle(transport="tcp", arm_refusal_s=0.0)
    controller = fleet.controller(fast_config(vehicle.url))
    airborne(vehicle, controller)
    wait_for(lambda: controller.steps, 5, "the initial step")
    assert controller.set_goal(100.0, 100.0, ALT)
    wait_for(lambda: len(controller.steps) >= 2, 10, "the step to (100, 100)")
    assert [t.step for t in controller.steps] == ["initial", "flying"]
    controller.end_mission(land=True)
    vehicle.wait_for(lambda: vehicle.on_ground and not vehicle.armed, 10, "landed")
    assert at(vehicle, 100, 100) and len(vehicle.commands(LAND_CMD)) == 1
    wait_for(lambda: controller.telemetry().phase == "done", 5, "done")
    assert controller.set_goal(200.0, 100.0, ALT) is False
    t0 = time.monotonic()
    vehicle.wait_heartbeats(2)
    assert [r for r in vehicle.commands() if r.time > t0] == [] and len(controller.steps) == 2


# --------------------------------------------------------------------------- pure parts


BAD_URLS = ("", "bogus:1", "tcp:127.0.0.1", "tcp:127.0.0.1:x", "udpin:127.0.0.1:0",
            "udpout:127.0.0.1:70000", "/dev/ttyACM0,fast", "nonsense",
            "/dev/ttyS0,99999999999999999999", "tcp:127.0.0.1:99999999999999999999",
            "/dev/ttyS0,0", "/dev/ttyS0,-9600", "/dev/ttyS0,1e6", "/dev/ttyS0,",
            "/dev/ttyS0,\u0663\u0663", "tcp:127.0.0.1:\u0665\u0667\u0666\u0660",
            "udpin:0.0.0.0:+14550", "tcp:127.0.0.1: 5760", "tcp:\x00:5760",
            "tcp:" + "a" * 300 + ":5760", "udpout:" + "x" * 70 + ":1", "/dev/",
            "/dev/tty\x00S0", "tcp:host name:1", "udpin:[::1]:14550", "/dev/ttyS0,4e9",
            "tcp:999.1:5760", "tcp:1.2.3.4.5:5760", "tcp:-bad-:5760", "tcp:a..b:5760",
            "udpin:256.0.0.1:14550")


def test_bad_fcu_url_is_a_user_error():
    for url in BAD_URLS:
        with pytest.raises(UserError, match="fcu_url"):
            FlightController(BridgeConfig(fcu_url=url))
    with pytest.raises(UserError, match="autopilot"):
        BridgeConfig(fcu_url="tcp:127.0.0.1:5760", autopilot="apm").validate()
    with pytest.raises(UserError, match="setpoint_rate_hz"):
        BridgeConfig(fcu_url="tcp:127.0.0.1:5760", setpoint_rate_hz=1).validate()


#: Host text without letters: never a name that needs a DNS lookup (no network in tests).
no_names = st.text(st.characters(blacklist_categories=("Lu", "Ll", "Lt", "Lm", "Lo")),
                   max_size=40)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(["tcp:", "tcpin:", "udpin:", "udpout:", "udp:", "/dev/ttyS0", ""]),
       no_names, st.one_of(st.integers(-10 ** 30, 10 ** 30).map(str), st.text(max_size=12)))
def test_any_fcu_url_parses_or_is_a_user_error(prefix, middle, number):
    for text in (prefix + middle + ":" + number, prefix + middle + "," + number,
                 prefix + "127.0.0.1:" + number, prefix + "," + number):
        try:
            url = parse_fcu_url(text)
        except UserError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("fcu_url")
            continue
        assert 1 <= url.port <= 65535 or url.kind == "serial"
        assert url.kind != "serial" or 50 <= url.baud <= 12_000_000


def test_fcu_url_forms():
    assert parse_fcu_url("tcp:127.0.0.1:5760").kind == "tcp"
    assert parse_fcu_url("udpin:0.0.0.0:14550").port == 14550
    assert parse_fcu_url("udp:127.0.0.1:14540").kind == "udpin"
    assert parse_fcu_url("udpout:127.0.0.1:14550").kind == "udpout"
    serial = parse_fcu_url("/dev/ttyACM0,57600")
    assert (serial.kind, serial.device, serial.baud) == ("serial", "/dev/ttyACM0", 57600)


coord = st.floats(-1e4, 1e4, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(coord, coord, coord, coord, st.floats(0, 500))
def test_mapping_roundtrip_and_axes(north0, east0, x, y, z):
    mapping = GridMapping(north0, east0)
    north, east, down = mapping.to_ned(x, y, z)
    assert (north, east, down) == pytest.approx((north0 + y, east0 + x, -z))
    assert mapping.from_ned(north, east, down) == pytest.approx((x, y, z), abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 10), st.integers(0, 10), st.floats(-0.4, 0.4))
def test_check_waypoint_snaps_grid_points(ix, iy, jitter):
    x, y, z = check_waypoint(1000, 100, ix * 100 + jitter, iy * 100 - jitter, 40)
    assert (x, y, z) == (ix * 100, iy * 100, 40)


@pytest.mark.parametrize("x, y, z, why", [
    (math.nan, 0, 40, "not finite"), (0, math.inf, 40, "not finite"),
    (0, 0, math.nan, "not finite"), (1100, 0, 40, "outside"), (-100, 0, 40, "outside"),
    (150, 0, 40, "not on the"), (0, 0, -1, "z must be")])
def test_check_waypoint_rejects(x, y, z, why):
    with pytest.raises(ValueError, match=why):
        check_waypoint(1000, 100, x, y, z)


def test_mission_state_from_vehicle_telemetry():
    scenario = load_scenario("paper_fig3_snr10")
    model = MissionModel(scenario)
    mapping = GridMapping(5.0, -3.0)
    energy = MissionEnergy(model, "model")
    on_spot = Telemetry(on_ground=True, position_ned=(605.6, 97.4, -0.1))
    state = energy.state(on_spot, mapping)
    assert (state.x_m, state.y_m) == (100.0, 600.0)
    assert state.landed and state.ls_available and not state.done
    assert state.battery_wh == pytest.approx(scenario.battery_wh)
    flying = Telemetry(on_ground=False, position_ned=(605.0, 103.0, -40.0))
    state = energy.state(flying, mapping)
    assert state.ls_available and not state.landed
    assert energy.state(Telemetry(), mapping) is None
    e = model.energy
    energy.complete(Telemetry(on_ground=True, position_ned=(605.0, 103.0, 0.0), step="landed"),
                    mapping)
    assert energy.model_spent == e.landed_units          # down on the spot: a landed step
    energy.complete(Telemetry(on_ground=True, position_ned=(5.0, 97.0, 0.0), step="landed"),
                    mapping)
    assert energy.model_spent == e.landed_units + e.flight_units   # off a spot: a hover


def test_mission_energy_counts_model_steps_like_the_simulator():
    model = MissionModel(load_scenario("paper_fig3_snr10"))
    e = model.energy
    energy = MissionEnergy(model, "model")
    energy.start(1.0)
    energy.complete_step(False, 0.2)       # the autopilot is ignored with "model"
    energy.complete_step(True, 0.1)
    assert energy.spent == e.flight_units + e.landed_units
    steps = 2
    while not energy.done:
        energy.complete_step(True, None)
        steps += 1
    assert energy.spent == e.last_spent + 1 and steps > 100


battery_readings = st.lists(st.tuples(st.booleans(), st.none() | st.floats(0, 1)),
                            min_size=1, max_size=60)


@settings(max_examples=100, deadline=None)
@given(battery_readings, st.sampled_from(["min", "model", "autopilot"]))
def test_mission_battery_never_rises(readings, source):
    model = MissionModel(load_scenario("paper_fig3_snr10"))
    energy = MissionEnergy(model, source)
    energy.start(1.0)
    last = energy.remaining_wh
    for landed, fraction in readings:
        spent = energy.complete_step(landed, fraction)
        assert energy.remaining_wh <= last
        assert source == "autopilot" or spent >= energy.model_spent
        if source == "min" and fraction is not None:
            measured = model.energy.spent_from_remaining_j(fraction * model.energy.battery_j)
            assert spent >= measured
        last = energy.remaining_wh


def test_drain_check_warns_both_ways():
    model = MissionModel(load_scenario("paper_fig3_snr10"))
    energy = MissionEnergy(model, "min", drain_tolerance=0.05)
    energy.start(1.0)
    for _ in range(10):
        energy.complete_step(False, 1.0)
    modelled = energy.drain(1.0).modelled
    assert modelled == pytest.approx(10 * model.energy.flight_step_j / model.energy.battery_j)
    assert energy.drain(1.0).differs                    # the autopilot drained nothing
    assert not energy.drain(1.0 - modelled).differs
    assert energy.drain(1.0 - modelled - 0.06).differs  # the autopilot drained more
    assert energy.drain(None) is None
    # the line says which reading the mission follows: the larger drain under "min"
    assert energy.drain(1.0).describe().endswith("the mission counts the model "
                                                 "(battery_source min)")
    assert "counts the autopilot's reading" in energy.drain(0.5).describe()
    assert MissionEnergy(model, "model").drain(None) is None
    only_model = MissionEnergy(model, "model")
    only_model.start(1.0)
    only_model.complete_step(False, 0.5)
    assert only_model.drain(0.5).counted == "model"


def test_phase_table_judges_every_change():
    for old in Phase:
        check_transition(old, Phase.STOPPED)   # shutdown may come at any time
    with pytest.raises(PhaseError):
        check_transition(Phase.DONE, Phase.TAKING_OFF)
    with pytest.raises(PhaseError):
        check_transition(Phase.STARTING, Phase.FLYING)
