# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark: waypoint latency from a ROS message to the autopilot (not a test).

Starts ``mavlink_bridge_node`` as a process on a private ROS domain (localhost only),
flies the test vehicle (``test/mav_vehicle.py``) over loopback TCP, publishes waypoints on
``/uav/waypoint`` and times each one until the vehicle has read the matching
SET_POSITION_TARGET_LOCAL_NED off its socket. Both clocks are this process's monotonic
clock. Exits 1 if p99 is not below the issue's 50 ms.

Run: ``python bench/bench_mavlink.py [--samples 300] [--period 0.05]``
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "test"))
from mav_vehicle import MavVehicle  # noqa: E402

LIMIT_MS = 50.0


def wait(predicate, timeout: float, what: str) -> None:
    """Poll until ``predicate()`` holds, or fail loudly."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.005)
    raise SystemExit(f"timed out waiting for {what}")


def main() -> int:
    """Measure and print p50/p99/max latency in milliseconds."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=300)
    parser.add_argument("--period", type=float, default=0.05, help="seconds between waypoints")
    args = parser.parse_args()

    domain = random.randint(80, 120)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    vehicle = MavVehicle(transport="tcp", arm_refusal_s=0.0, speed_mps=500.0).start()
    script = os.path.join(os.path.dirname(sys.executable), "mavlink_bridge_node")
    log = tempfile.NamedTemporaryFile("w+", suffix=".log", delete=False)
    proc = subprocess.Popen(
        [script, "--ros-args", "-p", f"fcu_url:={vehicle.url}", "-p",
         "scenario:=paper_fig3_snr10", "-p", "arm_retry_s:=0.2", "-p", "min_step_s:=0.0",
         "-p", "preflight:=off"],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("bench_mavlink", context=context)
    pub = node.create_publisher(PoseStamped, "/uav/waypoint",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=lambda: executor.spin(), daemon=True)
    spinner.start()
    latencies = []
    try:
        wait(lambda: vehicle.armed and vehicle.altitude > 38, 60, "take-off")
        wait(lambda: pub.get_subscription_count() > 0, 20, "/uav/waypoint matching")
        time.sleep(0.5)
        points = [(x, y) for y in range(0, 1001, 100) for x in range(0, 1001, 100)]
        random.Random(0).shuffle(points)
        seen = len(vehicle.messages())
        for i in range(args.samples):
            x, y = points[i % len(points)]
            msg = PoseStamped()
            msg.header.frame_id = "map"
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = \
                float(x), float(y), 40.0
            sent = time.monotonic()
            pub.publish(msg)
            arrival = None
            end = sent + 1.0
            while arrival is None and time.monotonic() < end:
                received = vehicle.messages()
                for r in received[seen:]:
                    if (r.type == "SET_POSITION_TARGET_LOCAL_NED" and r.time >= sent
                            and (r.msg.x, r.msg.y) == (y, x)):
                        arrival = r.time
                        break
                seen = max(seen, len(received) - 50)
                time.sleep(0.0005)
            if arrival is None:
                raise SystemExit(f"waypoint {i} ({x}, {y}) never reached the vehicle")
            latencies.append(arrival - sent)
            time.sleep(args.period)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
        executor.shutdown(1)
        context.try_shutdown()
        spinner.join(5)
        vehicle.stop()
    ms = np.array(latencies) * 1e3
    p50, p99 = np.percentile(ms, 50), np.percentile(ms, 99)
    print("| samples | p50 (ms) | p99 (ms) | max (ms) |")
    print("|---|---|---|---|")
    print(f"| {len(ms)} | {p50:.2f} | {p99:.2f} | {ms.max():.2f} |")
    return 0 if p99 < LIMIT_MS else 1


if __name__ == "__main__":
    sys.exit(main())
