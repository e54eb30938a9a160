# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge against real PX4: PX4 v1.14 SITL (SIH quadcopter) at speed factor 5, lockstep.

PX4 carries the mission's parameters (``config/px4_mission.params``), a battery the mission
cannot drain and the offboard-loss timeout scaled to the speed factor. Runs when
``UAV_LS_RL_PX4_SITL`` names a ``run-px4-sitl`` launcher (``.ci/run`` sets it when
``../shared/px4-sitl/run-px4-sitl`` exists) and is skipped, saying why, otherwise.

One PX4 serves the module, power cycled before each test after the first, so that each
starts at home, (0, 0), on the ground, with its prearm checks passing (after a landing,
PX4's estimator can fail "horizontal velocity unstable" for minutes of wall clock at this
speed factor, refusing to arm all along). In order: the contract's parameters as PX4
names them and a flight with a landing and a second take-off (fence and rally points read
back); the whole mission of the ROS nodes; a pilot's Hold then Land in flight; the bridge
killed in flight nearer the start than any landing spot (PX4's offboard-loss Return lands
at the landing spot, not at the start, since the bridge moved home to the final point);
and last a reboot of PX4 mid-mission.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from nodes_support import free_domain, wait_for  # noqa: E402
from px4_support import (SPEED, Px4Monitor, Px4Sitl, launcher,  # noqa: E402
                         mission_params, params_file, skip_reason)
from sitl_support import evaluate_figure, fly_mission  # noqa: E402
from test_sitl_failsafes import Logged  # noqa: E402

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from test_mavlink_node import launch, probe, ros_env  # noqa: E402,F401 (fixtures)

from uav_ls_rl.mavlink import BridgeConfig, FlightController, MissionGeometry  # noqa: E402
from uav_ls_rl.mavlink.autopilots import Px4  # noqa: E402
from uav_ls_rl.mavlink.preflight import contract_params  # noqa: E402
from uav_ls_rl.scenario import load_scenario  # noqa: E402

pytestmark = pytest.mark.skipif(launcher() is None, reason=skip_reason())

ALT = 40.0
SCENARIO = "paper_fig3_snr10"
GEOMETRY = MissionGeometry.from_scenario(load_scenario(SCENARIO))
RALLY = GEOMETRY.rally_points_m          # (100, 600) and the final point (1000, 1000)
START = (0.0, 0.0)                       # where PX4 arms: its home unless the bridge moves it
#: Wall seconds of one landed step: PX4 flies a 100 m cell in about 1.6 s at speed 5.
MIN_STEP_S = 0.3
#: A landing by PX4's own Return must end this close to a rally point (m).
RADIUS_M = 5.0
PX4 = Px4()
OFFBOARD, LOITER = PX4.custom_mode("OFFBOARD"), PX4.custom_mode("LOITER")


@pytest.fixture(scope="module")
def px4():
    """One PX4 with the mission's parameters for the module."""
    vehicle = Px4Sitl(mission_params())
    vehicle.served = 0   # tests flown on it
    try:
        yield vehicle
    finally:
        vehicle.stop()


@pytest.fixture(autouse=True)
def fresh(px4):
    """Each test on a PX4 just powered up at home, its prearm checks passing."""
    if px4.served:
        px4.reboot()
    px4.served += 1
    px4.ready_to_arm()


def start_controller(px4: Px4Sitl, log=None) -> FlightController:
    """A controller on PX4 with wall-clock timeouts for the speed factor; ``steps`` kept."""
    controller = FlightController(BridgeConfig(
        fcu_url=px4.url, altitude_m=ALT, min_step_s=0.05, arm_retry_s=0.5,
        takeoff_timeout_s=60.0, land_timeout_s=60.0, heartbeat_rate_hz=5.0), log=log)
    controller.steps = []
    controller.on_step = controller.steps.append
    controller.start()
    return controller


def logged_wait(log: Logged, condition, timeout: float, what: str) -> None:
    """:func:`wait_for`, failing with the controller's last log lines."""
    try:
        wait_for(condition, timeout, what)
    except AssertionError as exc:
        raise AssertionError(f"{exc}; the bridge's log: {log.lines[-12:]}") from None


def aloft_at(monitor: Px4Monitor, x: float, y: float, radius: float = 3.0) -> bool:
    """Airborne within ``radius`` of grid ``(x, y)`` at altitude (PX4's own position)."""
    if monitor.ned is None:
        return False
    north, east, down = monitor.ned
    return math.hypot(east - x, north - y) <= radius and -down > ALT - 3


def heartbeats_pass(monitor: Px4Monitor, count: int, check) -> None:
    """Let ``count`` of PX4's heartbeats (1 Hz of its time) go by, ``check`` at each poll."""
    seen = monitor.poll().heartbeats
    deadline = time.monotonic() + count * 2 / SPEED + 30
    while monitor.poll().heartbeats < seen + count:
        check(monitor)
        assert time.monotonic() < deadline, "PX4's heartbeats stopped"
        time.sleep(0.02)


def test_contract_names_exist_on_px4_and_a_flight_lands_and_takes_off_again(px4):
    monitor = Px4Monitor(px4.monitor_url)
    try:
        # Every parameter the contract and the shipped file name is one PX4 has.
        for name in dict.fromkeys(contract_params("px4") + list(params_file())):
            assert monitor.get_param(name) is not None, f"PX4 has no parameter {name}"
        # INT32 parameters arrive byte-wise; the shipped values are what PX4 holds.
        assert monitor.get_param("COM_OBL_RC_ACT") == 3 and monitor.get_param("RTL_TYPE") == 1
    finally:
        monitor.close()
    log = Logged()
    controller = start_controller(px4, log)
    steps = controller.steps
    monitor = None
    try:
        logged_wait(log, lambda: steps, 120,
                    "the first take-off (preflight, OFFBOARD, arming, 40 m)")
        monitor = Px4Monitor(px4.monitor_url)
        assert controller.telemetry().preflight == "passed", log.lines[-10:]
        assert steps[0].step == "initial" and steps[0].armed
        assert -steps[0].position_ned[2] > ALT - 3
        fence, rally = controller.read_back["FENCE"], controller.read_back["RALLY"]
        expected_fence = GEOMETRY.fence_m(controller.config.fence_margin_m)
        assert len(fence) == 4 and len(rally) == 2
        assert max(math.dist(a, b) for a, b in zip(fence, expected_fence)) <= 1.0, fence
        assert max(math.dist(a, b) for a, b in zip(rally, RALLY)) <= 1.0, rally
        for number, (x, y, z) in enumerate([(100, 0, ALT), (100, 0, 0), (0, 0, ALT), (0, 0, 0)]):
            assert controller.set_goal(float(x), float(y), z)
            logged_wait(log, lambda: len(steps) == number + 2, 60, f"step to ({x}, {y}, {z})")
            if z:
                monitor.wait(lambda m: aloft_at(m, x, y), 10, f"PX4 at ({x}, {y}) aloft")
            else:   # PX4 disarms by itself 2 s of its time after the touchdown
                monitor.wait(lambda m: m.landed_at(x, y), 10, f"PX4 landed at ({x}, {y})")
        assert [s.step for s in steps] == ["initial", "flying", "landed", "flying", "landed"]
        assert not controller.telemetry().suspended
    finally:
        controller.shutdown(land=False, timeout_s=10)
        if monitor is not None:
            monitor.close()


def test_whole_mission_ends_at_final_point_landed(px4, tmp_path):
    figure = evaluate_figure(SCENARIO)
    mission = fly_mission(px4, SCENARIO, MIN_STEP_S, tmp_path, timeout_s=600,
                          domain=free_domain(range(121, 161)))
    result, model, states = mission["result"], mission["model"], mission["states"]
    assert states[-1].done and result.returned, mission["bridge_log"][-2000:]
    assert len(states) - 1 == figure["steps"]
    assert sum(s.landed for s in states[1:]) == figure["landed_steps"]   # the same rest
    assert result.collected_data >= 0.98 * figure["collected_data"]
    assert result.collected_data == pytest.approx(mission["expected"], rel=1e-9)
    monitor = Px4Monitor(px4.monitor_url)
    try:
        monitor.wait(lambda m: m.landed_at(*model.scenario.final_m), 30,
                     "PX4 landed and disarmed at final_m")
        north, east, _ = monitor.ned
    finally:
        monitor.close()
    assert "preflight passed" in mission["bridge_log"]
    report = mission["bridge_report"]   # the latched ~/mission_report, not the log
    assert report is not None, mission["bridge_log"][-2000:]
    assert (report["outcome"], report["at_final"]) == ("done", "true"), report
    assert int(report["steps"]) == len(states) - 1
    assert mission["bridge_report_text"].startswith("mission done after")
    print(f"PX4 mission: {len(states) - 1} steps, done after {mission['done_s']:.1f} s wall, "
          f"{result.collected_data:.1f} of evaluate's {figure['collected_data']:.1f} bit/Hz, "
          f"landed at ({east:.1f}, {north:.1f})")


def test_pilot_hold_then_land_in_flight_the_bridge_suspends_and_never_fights(px4):
    log = Logged()
    controller = start_controller(px4, log)
    monitor = None
    try:
        logged_wait(log, lambda: controller.steps, 120, "the take-off at home")
        monitor = Px4Monitor(px4.monitor_url)
        assert controller.set_goal(100.0, 0.0, ALT)
        logged_wait(log, lambda: len(controller.steps) == 2, 60, "the step to (100, 0)")
        assert monitor.set_mode("LOITER") == 0   # the pilot: Hold
        logged_wait(log, lambda: controller.telemetry().suspended, 30, "the suspension")
        assert "mode changed to" in controller.telemetry().suspended
        # a waypoint now is refused or ignored: the bridge does not take the vehicle back
        controller.set_goal(200.0, 0.0, ALT)
        monitor.wait(lambda m: m.custom_mode == LOITER, 10, "PX4 in Hold")
        first = len(monitor.changes)

        def holds(m):
            assert m.custom_mode == LOITER and m.armed, (m.changes, log.lines[-5:])
        heartbeats_pass(monitor, 30, holds)
        assert aloft_at(monitor, 100, 0, radius=10), (monitor.ned, log.lines[-12:])
        assert monitor.set_mode("LAND") == 0     # the pilot: Land
        monitor.wait(lambda m: m.landed_at(100, 0, radius_m=10), 60, "the pilot's landing")

        def stays(m):
            assert not m.armed and m.custom_mode != OFFBOARD, (m.changes, log.lines[-5:])
        heartbeats_pass(monitor, 30, stays)
        # PX4's own changes only: Hold, Land, disarmed; never OFFBOARD or armed again
        assert all(mode != OFFBOARD for _, mode in monitor.changes[first:]), monitor.changes
        assert controller.telemetry().suspended and len(controller.steps) == 2
    finally:
        controller.shutdown(land=False, timeout_s=10)
        if monitor is not None:
            monitor.close()


def test_bridge_killed_in_flight_px4_returns_to_a_rally_point(px4, launch, probe):  # noqa: F811
    bridge = launch(f"fcu_url:={px4.url}", f"scenario:={SCENARIO}", "preflight:=enforce",
                    "heartbeat_rate_hz:=5.0", "min_step_s:=0.05", "arm_retry_s:=0.5")
    probe.wait(lambda: probe.preflight and probe.preflight[-1].message == "passed", 90,
               "the preflight passed on /diagnostics")
    probe.wait(lambda: probe.diagnostics and probe.diagnostics[-1].message == "holding", 90,
               "the take-off")
    probe.wait(lambda: probe.waypoint_pub.get_subscription_count() > 0, 10, "matching")
    monitor = Px4Monitor(px4.monitor_url)
    try:
        # PX4 v1.14 counts home among the Return destinations; it armed at the start (0, 0),
        # and from (100, 200) the start (224 m) is nearer than the landing spot (100, 600)
        # (400 m): only because the bridge moved home to the final point (1000, 1000) is
        # the landing spot the nearest.
        probe.send(100.0, 200.0, ALT)
        monitor.wait(lambda m: aloft_at(m, 100, 200, radius=20), 90, "near (100, 200)")
        os.killpg(bridge.pid, signal.SIGKILL)   # the companion and its policy are gone
        bridge.wait(10)
        killed = time.monotonic()
        monitor.wait(lambda m: m.custom_mode == PX4.custom_mode("RTL"), 30,
                     "PX4's offboard-loss Return")
        monitor.wait(lambda m: m.landed_near([*RALLY, START], RADIUS_M) is not None, 120,
                     "PX4 landed and disarmed at a rally point or the start")
        assert monitor.landed_near([*RALLY, START], RADIUS_M) == (100.0, 600.0)   # the spot
        print(f"PX4 bridge SIGKILL at (100, 200) -> touchdown at the landing spot: "
              f"{time.monotonic() - killed:.1f} s wall")
    finally:
        monitor.close()


def test_reboot_mid_mission_waits_for_resume(px4, launch, probe):  # noqa: F811
    launch(f"fcu_url:={px4.url}", f"scenario:={SCENARIO}", "publish_state:=true",
           "min_step_s:=0.05", "heartbeat_timeout_s:=1.0", "arm_retry_s:=0.5",
           "preflight:=enforce", "heartbeat_rate_hz:=5.0")
    probe.wait(lambda: probe.states, 120, "the first uav/state, after the take-off")
    probe.wait(lambda: probe.waypoint_pub.get_subscription_count() > 0, 10, "matching")
    start = probe.states[-1]
    goal = (start.x_m, start.y_m + 100.0)
    probe.send(*goal, ALT)
    probe.wait(lambda: (probe.states[-1].x_m, probe.states[-1].y_m) == goal, 30,
               f"the state at {goal}")
    seen = len(probe.diagnostics)
    px4.reboot()   # SIH starts again at home, on the ground
    # Suspended, whichever the bridge noticed first: the link loss, or the rebooted
    # vehicle's mode or disarmed state.
    probe.wait(lambda: any(s.level == DiagnosticStatus.WARN and s.message.startswith("suspended:")
                           for s in probe.diagnostics[seen:]), 60,
               "diagnostics WARN: suspended after the reboot")
    monitor = Px4Monitor(px4.monitor_url)
    try:
        # PX4 is ready to arm a few seconds of its time after a boot: a bridge that would
        # arm by itself has armed within 30 of its heartbeats.
        def stays(m):
            assert not m.armed, m.changes
        heartbeats_pass(monitor, 30, stays)
        assert monitor.landed_at(0, 0, radius_m=5)
        answer = probe.resume()
        assert answer.success, answer.message
        monitor.wait(lambda m: m.armed and -m.ned[2] > ALT - 3, 120,
                     "the take-off after ~/resume")
    finally:
        monitor.close()
