# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The autopilot's own failsafes carry the mission: ArduCopter SITL at speedup 10.

One SITL with ``config/ardupilot_mission.parm`` (companion-loss timeout scaled to the
speedup) serves the module in order, each test starting where the last one landed: the
preflight refusing to arm with the companion-loss failsafe off, then passing after the fix
and ``~/resume`` with fence and rally points read back; ``policy_node`` killed in flight
(the bridge sends the vehicle to the nearest rally point); the bridge killed with SIGKILL
mid-flight (the autopilot's GCS failsafe lands at a rally point); a fence breach; and last
a low battery (the battery failsafe latches).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import time

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from nodes_support import free_domain, wait_for  # noqa: E402
from sitl_support import (HEARTBEAT_RATE_HZ, SPEEDUP, Monitor, Sitl, launcher,  # noqa: E402
                          mission_params, skip_reason, start_controller, wait_landed_near)

from test_mavlink_node import launch, probe, ros_env  # noqa: E402,F401 (fixtures)

from uav_ls_rl.mavlink import FlightController, MissionGeometry  # noqa: E402
from uav_ls_rl.mission import MissionModel  # noqa: E402
from uav_ls_rl.nodes.harness import NodeGroup, Observing  # noqa: E402
from uav_ls_rl.scenario import load_scenario  # noqa: E402

pytestmark = pytest.mark.skipif(launcher() is None, reason=skip_reason())

ALT = 40.0
SCENARIO = "paper_fig3_snr10"
GEOMETRY = MissionGeometry.from_scenario(load_scenario(SCENARIO))
RALLY = GEOMETRY.rally_points_m          # (100, 600) and the final point (1000, 1000)
#: A landing by a failsafe must end this close to a landing spot or the final point (m).
RADIUS_M = 5.0
#: Wall seconds for a return and landing: SITL flies 12.5 m/s of its time, 10 times faster.
RETURN_S = 90.0
#: Wall seconds without a waypoint, in flight, before the bridge calls the policy quiet.
POLICY_TIMEOUT_S = 2.0


@pytest.fixture(scope="module")
def sitl():
    """One SITL with the mission's parameters, the companion-loss failsafe off at first."""
    vehicle = Sitl(mission_params(FS_GCS_ENABLE=0))
    try:
        yield vehicle
    finally:
        vehicle.stop()


class Logged:
    """A controller's log, kept for assertions."""

    def __init__(self):
        self.lines: list[tuple[str, str]] = []

    def __call__(self, level: str, text: str) -> None:
        self.lines.append((level, text))

    def has(self, level: str, text: str) -> bool:
        return any(lvl == level and text in line for lvl, line in self.lines)


def controller_for(sitl: Sitl, log: Logged, **changes) -> FlightController:
    return start_controller(sitl, log, altitude_m=ALT, **changes)


def aloft_at(monitor: Monitor, x: float, y: float, radius: float = 5.0) -> bool:
    if monitor.ned is None:
        return False
    north, east, down = monitor.ned
    return math.hypot(east - x, north - y) <= radius and -down > ALT - 3


def landed_at_rally(monitor: Monitor, what: str) -> tuple[tuple[float, float], float]:
    """Wait for a landing at a rally point; return the point and the wall seconds taken."""
    return wait_landed_near(monitor, RALLY, RADIUS_M, RETURN_S, what)


def stays_disarmed(monitor: Monitor, heartbeats: int) -> None:
    """Let ``heartbeats`` of SITL's own (1 Hz of its time) go by: it stays disarmed."""
    seen = monitor.poll().heartbeats
    deadline = time.monotonic() + heartbeats * 2 / SPEEDUP + 30
    while monitor.poll().heartbeats < seen + heartbeats:
        assert not monitor.armed, "the vehicle was armed"
        assert time.monotonic() < deadline, "SITL's heartbeats stopped"
        time.sleep(0.05)
    assert not monitor.armed


def test_preflight_refuses_without_companion_failsafe_then_uploads_fence_and_rally(sitl):
    log = Logged()
    controller = controller_for(sitl, log)
    monitor = None
    try:
        wait_for(lambda: controller.telemetry().heartbeats > 0, 60, "the link")
        monitor = Monitor(sitl.monitor_url)
        wait_for(lambda: controller.telemetry().preflight == "failed", 60, "the preflight")
        telemetry = controller.telemetry()
        assert telemetry.suspended.startswith("preflight failed")
        assert [p.split(":")[0] for p in telemetry.preflight_problems] == ["FS_GCS_ENABLE = 0"]
        assert log.has("error", "preflight: FS_GCS_ENABLE = 0: needed 1 (RTL)")
        # SITL is ready to arm once the preflight runs (it waits for a position estimate).
        stays_disarmed(monitor, 30)
        assert not controller.steps
        monitor.set_param("FS_GCS_ENABLE", 1)
        accepted, why = controller.resume()
        assert accepted, why
        wait_for(lambda: controller.steps, 60, "the take-off after the fix and ~/resume")
        assert controller.telemetry().preflight == "passed"
        fence, rally = controller.read_back["FENCE"], controller.read_back["RALLY"]
        expected_fence = GEOMETRY.fence_m(controller.config.fence_margin_m)
        assert len(fence) == 4 and len(rally) == 2
        assert max(math.dist(a, b) for a, b in zip(fence, expected_fence)) <= 1.0, fence
        assert max(math.dist(a, b) for a, b in zip(rally, RALLY)) <= 1.0, rally
        assert controller.set_goal(0.0, 0.0, 0.0)   # leave it landed for the next test
        wait_for(lambda: len(controller.steps) == 2, 60, "the landing")
    finally:
        controller.shutdown(land=False, timeout_s=10)
        if monitor is not None:
            monitor.close()


def test_policy_killed_the_bridge_returns_to_the_nearest_rally_point(sitl, tmp_path):
    model = MissionModel(load_scenario(SCENARIO))
    domain = free_domain(range(121, 161))
    with Observing(domain, model) as (observer, _), NodeGroup(domain, tmp_path) as group:
        # The policy first: the bridge counts a quiet policy from its first take-off on.
        policy = group.start("policy_node", {"scenario": SCENARIO, "state_timeout_s": 60.0,
                                             "min_subscribers": 2})
        group.start("channel_node", {"scenario": SCENARIO, "expected": True})
        wait_for(lambda: "waiting for /uav/state" in policy.output(), 90, "the policy")
        bridge = group.start("mavlink_bridge_node", {
            "fcu_url": sitl.url, "scenario": SCENARIO, "publish_state": True,
            "min_step_s": 0.3, "heartbeat_rate_hz": HEARTBEAT_RATE_HZ,
            "policy_timeout_s": POLICY_TIMEOUT_S})
        # Kill the policy in flight, on its way to the landing spot.
        wait_for(lambda: len(observer.states) >= 3 and not observer.states[-1][1].landed,
                 120, "three states in flight")
        os.killpg(policy.process.pid, signal.SIGKILL)
        killed = time.monotonic()
        monitor = Monitor(sitl.monitor_url)
        try:
            point, _ = landed_at_rally(monitor, "RTL after the policy went quiet")
        finally:
            monitor.close()
        seconds = time.monotonic() - killed
        assert point == (100.0, 600.0)   # the nearest rally point: the landing spot
        wait_for(lambda: "mission stopped after" in bridge.output(), 10, "the mission record")
        log = bridge.output()
        assert "policy quiet: no waypoint for" in log and "RTL commanded" in log, log[-2000:]
        assert "after the policy quiet failsafe the vehicle landed and disarmed at grid " \
               "(100." in log
        print(f"policy_node SIGKILL -> touchdown: {seconds:.1f} s wall")


def test_bridge_killed_mid_flight_the_autopilot_lands_at_a_rally_point(
        sitl, launch, probe):  # noqa: F811
    bridge = launch(f"fcu_url:={sitl.url}", f"scenario:={SCENARIO}", "preflight:=enforce",
                    f"heartbeat_rate_hz:={HEARTBEAT_RATE_HZ}", "min_step_s:=0.05",
                    "arm_retry_s:=0.5")
    probe.wait(lambda: probe.preflight and probe.preflight[-1].message == "passed", 90,
               "the preflight passed on /diagnostics")
    probe.wait(lambda: probe.diagnostics and probe.diagnostics[-1].message == "holding", 90,
               "the take-off")
    probe.wait(lambda: probe.waypoint_pub.get_subscription_count() > 0, 10, "matching")
    monitor = Monitor(sitl.monitor_url)
    try:
        probe.send(700.0, 900.0, ALT)   # nearest rally point from there: the final point
        monitor.wait(lambda m: aloft_at(m, 700, 900, radius=50), 60, "near (700, 900)")
        os.killpg(bridge.pid, signal.SIGKILL)
        bridge.wait(10)
        point, seconds = landed_at_rally(monitor, "the GCS failsafe after SIGKILL")
        assert point == tuple(GEOMETRY.final_m)
        print(f"bridge SIGKILL -> touchdown: {seconds:.1f} s wall")
    finally:
        monitor.close()


@contextlib.contextmanager
def flying_to(sitl: Sitl, x: float, y: float):
    """A new bridge takes off where the vehicle is and flies to grid (x, y)."""
    log = Logged()
    controller = controller_for(sitl, log)
    monitor = None
    try:
        wait_for(lambda: controller.steps, 60, "the take-off")
        monitor = Monitor(sitl.monitor_url)
        assert controller.set_goal(x, y, ALT)
        wait_for(lambda: len(controller.steps) == 2, 60, f"the step to ({x:g}, {y:g})")
        yield controller, monitor, log
    finally:
        controller.shutdown(land=False, timeout_s=10)
        if monitor is not None:
            monitor.close()


def landed_by_failsafe(controller: FlightController, monitor: Monitor, log: Logged,
                       cause: str) -> tuple[tuple[float, float], float]:
    """The autopilot's ``cause`` failsafe lands at a rally point; the bridge names it."""
    wait_for(lambda: controller.telemetry().suspended, 30, "the suspension")
    point, seconds = landed_at_rally(monitor, f"the {cause} failsafe")
    telemetry = controller.telemetry()
    assert telemetry.failsafe == cause, (telemetry, log.lines[-10:])
    assert telemetry.suspended.startswith(f"{cause} failsafe")
    print(f"{cause} failsafe -> touchdown: {seconds:.1f} s wall")
    return point, seconds


def test_fence_breach_returns_to_a_rally_point_and_the_bridge_names_it(sitl):
    with flying_to(sitl, 900.0, 1000.0) as (controller, monitor, log):
        monitor.set_param("FENCE_ALT_MAX", ALT - 10)    # the vehicle is now above the fence
        try:
            point, _ = landed_by_failsafe(controller, monitor, log, "fence")
        finally:
            monitor.set_param("FENCE_ALT_MAX", 100.0)   # as the mission's parameters
        assert point == tuple(GEOMETRY.final_m)


def test_low_battery_lands_at_a_rally_point_and_the_bridge_stays_suspended(sitl):
    with flying_to(sitl, 200.0, 600.0) as (controller, monitor, log):
        monitor.set_param("SIM_BATT_VOLTAGE", 10.0)    # below BATT_LOW_VOLT 10.5
        point, _ = landed_by_failsafe(controller, monitor, log, "battery")
        assert point == (100.0, 600.0)
        wait_for(lambda: controller.telemetry().failsafe_landing, 10, "the landing place")
        wait_for(lambda: log.has("warn", "after the battery failsafe the vehicle landed"), 10,
                 "the landing reported")
        stays_disarmed(monitor, 30)
        assert controller.telemetry().suspended and len(controller.steps) == 2
