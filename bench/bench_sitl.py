# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Whole missions on ArduCopter SITL: policy_node + channel_node + mavlink_bridge_node.

For each ``--min-step-s`` (and battery: SITL's default or one made large), starts a SITL
at speedup 10 (``UAV_LS_RL_SITL`` names the launcher), flies the mission with the bridge
given only ``fcu_url``, ``scenario``, ``publish_state`` and ``min_step_s`` and the policy
its ``state_timeout_s``, and prints steps, wall time, collected data against
``uav-ls-rl evaluate``, where it ended, and the waypoint -> setpoint latency.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import sys
import tempfile
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "test"))
from sitl_support import (LARGE_BATTERY, Monitor, Sitl, evaluate_figure,  # noqa: E402
                          fly_mission, launcher, skip_reason)


def main() -> int:
    """Fly, print one Markdown row per run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig3_snr10")
    parser.add_argument("--min-step-s", type=float, nargs="+", default=[0.3])
    parser.add_argument("--battery", choices=["large", "default"], nargs="+",
                        default=["large", "default"])
    parser.add_argument("--timeout", type=float, default=900.0)
    args = parser.parse_args()
    if launcher() is None:
        raise SystemExit(skip_reason())
    figure = evaluate_figure(args.scenario)
    print(f"evaluate: {figure['collected_data']:.3f} bit/Hz in {figure['steps']} steps, "
          f"{figure['landed_steps']} landed")
    print("| battery | min_step_s | steps (landed) | wall to done (s) | wall to landed (s) "
          "| collected (bit/Hz) | vs evaluate | ended | vehicle afterwards "
          "| autopilot drain at done | waypoint -> setpoint p50 / max (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    failed = False
    for battery in args.battery:
        for min_step_s in args.min_step_s:
            sitl = Sitl(LARGE_BATTERY if battery == "large" else None)
            try:
                with tempfile.TemporaryDirectory() as logs:
                    run = fly_mission(sitl, args.scenario, min_step_s, Path(logs),
                                      args.timeout, random.randint(161, 200))
                monitor = Monitor(sitl.monitor_url)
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
            found = re.search(r"mission done after .*measured drain (\d+)%", run["bridge_log"])
            drain = f"{found.group(1)}%" if found else "-"
            print(f"| {battery} | {min_step_s:g} | {len(states) - 1} "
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
