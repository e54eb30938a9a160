# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge against the real autopilot: ArduCopter SITL at speedup 10, preflight on.

SITL carries the mission's parameters (``config/ardupilot_mission.parm``).

Runs when ``UAV_LS_RL_SITL`` names a ``run-sitl`` launcher (``.ci/run`` sets it when
``../shared/sitl/run-sitl`` exists) and is skipped, saying why, otherwise. One SITL with a
large battery serves the module in order: a flight with a landing and a second take-off,
a whole mission of the ROS nodes (started by ``launch/flight.launch.py`` with the real
launch system where it is installed, see ``launch_support``), and last a reboot of the
vehicle.
"""

from __future__ import annotations

import math
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from nodes_support import free_domain, wait_for  # noqa: E402
from launch_support import skip_reason as launch_skip_reason  # noqa: E402
from sitl_support import (HEARTBEAT_RATE_HZ, SPEEDUP, Monitor, Sitl,  # noqa: E402
                          evaluate_figure, fly_flight_launch, fly_mission, launcher,
                          mission_params, skip_reason)

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from test_mavlink_node import launch, probe, ros_env  # noqa: E402,F401 (fixtures)

from uav_ls_rl.mavlink import BridgeConfig, FlightController  # noqa: E402

pytestmark = pytest.mark.skipif(launcher() is None, reason=skip_reason())

ALT = 40.0
#: Wall seconds of one landed step: SITL flies a 100 m cell in about 1.2 s at speedup 10.
MIN_STEP_S = 0.3
SCENARIO = "paper_fig3_snr10"


@pytest.fixture(scope="module")
def sitl():
    """One SITL (the mission's parameters, a large battery) for the module."""
    vehicle = Sitl(mission_params())
    try:
        yield vehicle
    finally:
        vehicle.stop()


def sitl_config(url: str, **changes) -> BridgeConfig:
    """Timeouts in wall seconds: SITL's durations divided by the speedup, with margin."""
    values = dict(fcu_url=url, altitude_m=ALT, min_step_s=0.05, arm_retry_s=0.5,
                  takeoff_timeout_s=60.0, land_timeout_s=60.0,
                  heartbeat_rate_hz=HEARTBEAT_RATE_HZ)
    values.update(changes)
    return BridgeConfig(**values)


def flown_to(monitor: Monitor, x: float, y: float, radius: float = 3.0) -> bool:
    """Airborne within ``radius`` of grid ``(x, y)`` at altitude."""
    if monitor.ned is None:
        return False
    north, east, down = monitor.ned
    return math.hypot(east - x, north - y) <= radius and -down > ALT - 3


def test_takeoff_waypoints_landing_and_takeoff_again(sitl):
    controller = FlightController(sitl_config(sitl.url))
    steps = []
    controller.on_step = steps.append
    controller.start()
    monitor = None
    try:
        wait_for(lambda: steps, 120, "the first take-off (arming, 40 m)")
        monitor = Monitor(sitl.monitor_url)
        assert steps[0].step == "initial" and steps[0].armed
        assert -steps[0].position_ned[2] > ALT - 3
        # As the policy does: the next waypoint once the bridge reports the step.
        for number, (x, y, z) in enumerate([(100, 0, ALT), (100, 0, 0), (0, 0, ALT), (0, 0, 0)]):
            assert controller.set_goal(float(x), float(y), z)
            wait_for(lambda: len(steps) == number + 2, 60, f"step to ({x}, {y}, {z})")
            if z:
                monitor.wait(lambda m: flown_to(m, x, y), 10, f"SITL at ({x}, {y}) aloft")
            else:
                monitor.wait(lambda m: m.landed_at(x, y), 10, f"SITL landed at ({x}, {y})")
        assert [s.step for s in steps] == ["initial", "flying", "landed", "flying", "landed"]
        assert not controller.telemetry().suspended
    finally:
        controller.shutdown(land=False, timeout_s=10)
        if monitor is not None:
            monitor.close()


def test_whole_mission_ends_at_final_point_landed(sitl, tmp_path, request):
    """The whole mission, started by ``flight.launch.py`` where the launch system is here.

    Without it, the harness starts the same three nodes (one flight either way: SITL
    missions are the slow part of the suite).
    """
    figure = evaluate_figure(SCENARIO)
    domain = free_domain(range(121, 161))
    if launch_skip_reason() is None:
        mission = fly_flight_launch(sitl, SCENARIO, MIN_STEP_S, tmp_path, timeout_s=600,
                                    domain=domain, install=request.getfixturevalue("install"),
                                    bridge_params={"arm_retry_s": 0.5,
                                                   "heartbeat_rate_hz": HEARTBEAT_RATE_HZ})
        # every bridge parameter of the params file, whatever it holds, reaches the bridge;
        # the launch line sets fcu_url, the launch file publish_state
        assert mission["bridge_parameters"] == {**mission["bridge_section"],
                                                "fcu_url": sitl.url, "publish_state": True}
        assert mission["bridge_parameters"]["arm_retry_s"] == 0.5
        assert mission["launch_code"] == 0, mission["launch_log"][-2000:]
        assert "process has died" not in mission["launch_log"]
    else:
        mission = fly_mission(sitl, SCENARIO, MIN_STEP_S, tmp_path, timeout_s=600,
                              domain=domain,
                              bridge_params={"heartbeat_rate_hz": HEARTBEAT_RATE_HZ})
    result, model = mission["result"], mission["model"]
    states = mission["states"]
    assert states[-1].done and result.returned, mission["bridge_log"][-2000:]
    assert len(states) - 1 == figure["steps"]
    assert sum(s.landed for s in states[1:]) == figure["landed_steps"]   # the same rest
    assert result.collected_data >= 0.98 * figure["collected_data"]
    assert result.collected_data == pytest.approx(mission["expected"], rel=1e-9)
    batteries = [s.battery_wh for s in states]
    assert all(b >= a for a, b in zip(batteries[1:], batteries))   # never rises
    monitor = Monitor(sitl.monitor_url)
    try:
        final = model.scenario.final_m
        monitor.wait(lambda m: m.landed_at(*final), 30, "the vehicle landed at final_m")
    finally:
        monitor.close()
    report = mission["bridge_report"]   # the latched ~/mission_report, not the log
    assert report is not None, mission["bridge_log"][-2000:]
    assert (report["outcome"], report["at_final"]) == ("done", "true"), report
    assert int(report["steps"]) == len(states) - 1
    assert mission["bridge_report_text"].startswith("mission done after")
    assert "preflight passed" in mission["bridge_log"]


def test_reboot_mid_mission_waits_for_resume(sitl, launch, probe):  # noqa: F811
    # The bridge node as a process, as in a mission: it publishes the states.
    launch(f"fcu_url:={sitl.url}", f"scenario:={SCENARIO}", "publish_state:=true",
           "min_step_s:=0.05", "heartbeat_timeout_s:=1.0", "arm_retry_s:=0.5",
           "preflight:=enforce", f"heartbeat_rate_hz:={HEARTBEAT_RATE_HZ}")
    probe.wait(lambda: probe.states, 120, "the first uav/state, after the take-off")
    probe.wait(lambda: probe.waypoint_pub.get_subscription_count() > 0, 10, "matching")
    probe.send(100.0, 0.0, ALT)
    probe.wait(lambda: (probe.states[-1].x_m, probe.states[-1].y_m) == (100.0, 0.0), 30,
               "the state at (100, 0)")
    # uav/battery from the autopilot in flight: SITL's 3S battery, discharging.
    battery = probe.batteries[-1]
    assert 11.0 < battery.voltage < 13.0 and 0.0 < battery.percentage <= 1.0, battery
    assert battery.current < 0.0 and battery.present, battery
    sitl.reboot()
    probe.wait(lambda: probe.diagnostics[-1].level == DiagnosticStatus.WARN
               and "after a link loss" in probe.diagnostics[-1].message, 60,
               "diagnostics WARN: suspended after the reboot")
    monitor = Monitor(sitl.monitor_url)
    try:
        # SITL is ready to arm 30-50 s of its time after a boot; its HEARTBEAT is 1 Hz of
        # that time. Watch 60 of them: a bridge that would arm has armed by then.
        seen = monitor.poll().heartbeats
        monitor.wait(lambda m: m.heartbeats >= seen + 60, 60 * 2 / SPEEDUP + 30,
                     "60 heartbeats after the suspension")
        assert not monitor.armed and monitor.landed_at(0, 0, radius_m=150)
        answer = probe.resume()
        assert answer.success, answer.message
        monitor.wait(lambda m: flown_to(m, 100, 0), 120, "take-off to (100, 0) after ~/resume")
    finally:
        monitor.close()
