# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Whole missions on ArduCopter and PX4 SITL: policy_node + channel_node + the bridge.

For each ``--autopilot``, ``--min-step-s`` and battery (SITL's default or one made large),
starts a SITL (ArduCopter at speedup 10, ``UAV_LS_RL_SITL`` names the launcher; PX4 at
speed factor 5 with ``config/px4_mission.params``, ``UAV_LS_RL_PX4_SITL``), flies the
mission with the bridge given only ``fcu_url``, ``scenario``, ``publish_state`` and
``min_step_s`` and the policy its ``state_timeout_s``, and prints steps, wall time,
collected data against ``uav-ls-rl evaluate``, where it ended, and the waypoint -> setpoint
latency.

``--failures`` instead flies the failures the autopilot's own failsafes must carry, on one
SITL with ``config/ardupilot_mission.parm``: the policy going quiet, the bridge killed
with SIGKILL mid-flight, a low battery; for each, where the vehicle came down and the time
from the failure to touchdown.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "test"))
import px4_support  # noqa: E402
from sitl_support import (HEARTBEAT_RATE_HZ, LARGE_BATTERY, SPEEDUP, Monitor,  # noqa: E402
                          Sitl, evaluate_figure, fly_mission, launcher, mission_params,
                          skip_reason, start_controller, wait_landed_near)

#: A bridge in a child process, to be killed with SIGKILL: takes off, flies to (x, y).
KILLED_BRIDGE = """
import sys, time
from uav_ls_rl.mavlink import BridgeConfig, FlightController
url, rate, x, y = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
bridge = FlightController(BridgeConfig(fcu_url=url, heartbeat_rate_hz=rate, min_step_s=0.05,
                                       arm_retry_s=0.5, takeoff_timeout_s=60.0))
bridge.start()
while bridge.telemetry().phase != "holding":
    time.sleep(0.05)
bridge.set_goal(x, y, 40.0)
time.sleep(3600)
"""


def aloft_near(monitor: Monitor, x: float, y: float, radius: float) -> bool:
    """Flying at altitude within ``radius`` of grid (x, y)."""
    if monitor.ned is None:
        return False
    north, east, down = monitor.ned
    return math.hypot(east - x, north - y) <= radius and -down > 35


def failures(scenario: str) -> int:
    """Fly each failure; print where it came down and the time to touchdown."""
    from uav_ls_rl.mavlink import MissionGeometry
    from uav_ls_rl.scenario import load_scenario
    rally = MissionGeometry.from_scenario(load_scenario(scenario)).rally_points_m
    print(f"rally points: {rally}; SITL at speedup {SPEEDUP}")
    print("| failure | from | landed at | distance (m) | failure -> touchdown, wall (s) "
          "| SITL time (s) |")
    print("|---|---|---|---|---|---|")
    sitl = Sitl(mission_params())
    failed = False

    def row(what, start, monitor, since):
        point, _ = wait_landed_near(monitor, rally, 5.0, 120, what)
        wall = time.monotonic() - since
        north, east, _ = monitor.ned
        print(f"| {what} | {start} | ({point[0]:g}, {point[1]:g}) | "
              f"{math.hypot(east - point[0], north - point[1]):.1f} | {wall:.1f} | "
              f"{wall * SPEEDUP:.0f} |", flush=True)

    try:
        # The policy goes quiet right after the take-off at (0, 0).
        controller = start_controller(sitl, policy_timeout_s=1.0)
        while not controller.steps:
            time.sleep(0.02)
        quiet_since = time.monotonic()
        monitor = Monitor(sitl.monitor_url)
        row("policy quiet (policy_timeout_s 1 s)", "(0, 0)", monitor, quiet_since)
        controller.shutdown(land=False, timeout_s=10)
        # The bridge killed on its way to (700, 900).
        child = subprocess.Popen([sys.executable, "-c", KILLED_BRIDGE, sitl.url,
                                  str(HEARTBEAT_RATE_HZ), "700", "900"],
                                 start_new_session=True)
        monitor.wait(lambda m: aloft_near(m, 700, 900, 50), 120, "near (700, 900)")
        os.killpg(child.pid, signal.SIGKILL)
        child.wait()
        row("bridge SIGKILL (FS_GCS_TIMEOUT 20 s)", "near (700, 900)", monitor,
            time.monotonic())
        # A low battery at (200, 600).
        controller = start_controller(sitl)
        while not controller.steps:
            time.sleep(0.02)
        controller.set_goal(200.0, 600.0, 40.0)
        monitor.wait(lambda m: aloft_near(m, 200, 600, 3), 120, "at (200, 600)")
        monitor.set_param("SIM_BATT_VOLTAGE", 10.0)
        row("low battery (SIM_BATT_VOLTAGE 10 V)", "(200, 600)", monitor, time.monotonic())
        failed |= controller.telemetry().failsafe != "battery"
        controller.shutdown(land=False, timeout_s=10)
        monitor.close()
    finally:
        sitl.stop()
    return 1 if failed else 0


def main() -> int:
    """Fly, print one Markdown row per run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig3_snr10")
    parser.add_argument("--min-step-s", type=float, nargs="+", default=[0.3])
    parser.add_argument("--battery", choices=["large", "default"], nargs="+",
                        default=["large", "default"])
    parser.add_argument("--autopilot", choices=["ardupilot", "px4"], nargs="+",
                        default=["ardupilot"])
    parser.add_argument("--timeout", type=float, default=900.0)
    parser.add_argument("--failures", action="store_true",
                        help="fly the failures instead and time failure -> touchdown")
    args = parser.parse_args()
    if "ardupilot" in args.autopilot and launcher() is None:
        raise SystemExit(skip_reason())
    if "px4" in args.autopilot and px4_support.launcher() is None:
        raise SystemExit(px4_support.skip_reason())
    if args.failures:
        return failures(args.scenario)
    figure = evaluate_figure(args.scenario)
    print(f"evaluate: {figure['collected_data']:.3f} bit/Hz in {figure['steps']} steps, "
          f"{figure['landed_steps']} landed")
    print("| autopilot | battery | min_step_s | steps (landed) | wall to done (s) "
          "| wall to landed (s) | collected (bit/Hz) | vs evaluate | ended | vehicle afterwards "
          "| autopilot drain at done | waypoint -> setpoint p50 / max (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    failed = False
    runs = [(a, b, m) for a in args.autopilot for b in args.battery for m in args.min_step_s]
    for autopilot, battery, min_step_s in runs:
        if autopilot == "px4":
            sitl = px4_support.Px4Sitl(px4_support.mission_params(battery == "large"))
            watch = px4_support.Px4Monitor
        else:
            sitl = Sitl(LARGE_BATTERY if battery == "large" else None)
            watch = Monitor
        try:
            with tempfile.TemporaryDirectory() as logs:
                run = fly_mission(sitl, args.scenario, min_step_s, Path(logs),
                                  args.timeout, random.randint(161, 200))
            monitor = watch(sitl.monitor_url)
            final = run["model"].scenario.final_m
            try:
                monitor.wait(lambda m: m.ned is not None, 10, "a position")
                landed = monitor.landed_at(*final)
                north, east, down = monitor.ned
            finally:
                monitor.close()
        finally:
            sitl.stop()
        result, states = run["result"], run["states"]
        ratio = result.collected_data / figure["collected_data"]
        latency = run["latency_ms"]
        last = states[-1]
        report = run["bridge_report"] or {}   # the bridge's latched ~/mission_report
        drain = (f"{float(report['measured_drain_pct']):.0f}%"
                 if report.get("measured_drain_pct") else "-")
        print(f"| {autopilot} | {battery} | {min_step_s:g} | {len(states) - 1} "
              f"({sum(s.landed for s in states[1:])}) | {run['done_s']:.1f} | "
              f"{run['landed_s']:.1f} | {result.collected_data:.3f} | "
              f"{100 * ratio:.2f}% | ({last.x_m:g}, {last.y_m:g}) "
              f"{'final' if result.returned else 'NOT final'} | "
              f"{'landed' if landed else 'NOT landed'} at ({east:.1f}, {north:.1f}, "
              f"{-down:.1f}) | {drain} | "
              + (f"{latency[0]:.2f} / {latency[1]:.2f} over {latency[2]:.0f} |"
                 if latency else "- |"), flush=True)
        failed |= not (result.returned and landed)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
