# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the ROS 2 closed loop over DDS (not a test): steps/s and decision latency.

Each mission runs ``uav_sim_node``, ``channel_node`` (expected rates) and ``policy_node``
as separate processes on a private domain; the bench subscribes only to ``policy_node``'s
latched ``~/mission_report`` (``--observer`` adds the demo's subscriber to every topic,
which costs CPU on a small machine). Reported, from the report's values:

- closed loop steps/s (``loop_steps_per_s``): steps over the time from the first step's
  state to the last one, as ``policy_node`` receives them (sim step -> state -> policy ->
  command -> sim ...);
- decision latency in ``policy_node`` (``/uav/state`` callback entered -> ``/uav/cmd``
  and ``/uav/waypoint`` published): ``latency_p50_ms`` and ``latency_p99_ms``.

By default the mission is the paper's Fig. 3 scenario with a 10x battery and untrained
weights (a longer mission, ~320 decisions); ``--scenario`` / ``--weights`` fly others.

Run: ``python bench/bench_ros.py [--missions 3]`` (prints a Markdown table).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from uav_ls_rl.domains import DEMO_DOMAINS
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.nodes.harness import (NodeGroup, Observing, params_file, start_mission,
                                     wait_until)
from uav_ls_rl.nodes.mission_report import report_values
from uav_ls_rl.scenario import load_scenario, resolve_scenario_path


def untrained_weights(path: Path, scenario_path: Path) -> Path:
    """An untrained Q-network for the scenario: the loop's cost does not depend on training."""
    import torch

    from uav_ls_rl.env import observation_size
    from uav_ls_rl.policy import QNetwork, save_policy

    scenario = load_scenario(scenario_path)
    torch.manual_seed(0)
    network = QNetwork(observation_size(MissionModel(scenario), "onehot"), (100, 100))
    save_policy(path, network, {"scenario_hash": scenario.content_hash,
                                "scenario_name": scenario.name, "encoding": "onehot"})
    return path


def start_unobserved(group: NodeGroup, watcher, params: dict, deadline: float) -> None:
    """Start the nodes one at a time, as ``start_mission`` does, each once the graph lists it.

    ``watcher`` subscribes to none of the mission's topics, so it only reads the graph:
    the loop runs without a fourth process receiving every message.
    """
    for name, topic in (("uav_sim_node", "uav/state"), ("channel_node", "step_sum_rate"),
                        ("policy_node", None)):
        group.start(name, params[name], params_file())
        if topic is not None:
            wait_until(group, deadline, f"{name} did not come up",
                       lambda: watcher.count_publishers(topic) > 0)


def fly_one(scenario_path: Path, weights: Path, domain: int, log_dir: Path,
            observe: bool) -> dict:
    """One mission over DDS; its figures from ``policy_node``'s report (and the observer's)."""
    model = MissionModel(load_scenario(scenario_path))
    params = {"uav_sim_node": {"scenario": scenario_path},
              "channel_node": {"scenario": scenario_path, "expected": True},
              "policy_node": {"scenario": scenario_path, "weights": weights}}
    with Observing(domain, model, topics=None if observe else ()) as (observer, _):
        with NodeGroup(domain, log_dir) as group:
            deadline = time.monotonic() + 120
            (start_mission if observe else start_unobserved)(group, observer, params, deadline)
            wait_until(group, deadline, "the mission did not end and get reported",
                       lambda: 1 in observer.reports)
        report = report_values(observer.reports[1])
        run = {"steps": int(report["steps"]), "steps_per_s": float(report["loop_steps_per_s"]),
               "node_p50": float(report["latency_p50_ms"]),
               "node_p99": float(report["latency_p99_ms"])}
        if observe:
            result, _, elapsed = observer.result()
            run["observed_steps_per_s"] = (result.steps - 1) / elapsed
    return run


def main() -> None:
    """Fly the missions and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig3_snr10")
    parser.add_argument("--weights", help="default: untrained weights for the scenario")
    parser.add_argument("--battery-scale", type=float, default=10.0,
                        help="multiply battery_wh, for a longer mission (default 10; "
                        "1 with --weights)")
    parser.add_argument("--missions", type=int, default=3)
    parser.add_argument("--domain-id", type=int, default=DEMO_DOMAINS.stop - 1)
    parser.add_argument("--observer", action="store_true",
                        help="also subscribe to every topic, as the demo does (more load)")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_ros_"))
    scenario_path = resolve_scenario_path(args.scenario).resolve()
    if args.weights is None and args.battery_scale != 1:
        data = yaml.safe_load(scenario_path.read_text())
        data["uav"]["battery_wh"] *= args.battery_scale
        data["name"] += f"_battery_x{args.battery_scale:g}"
        scenario_path = tmp / "scenario.yaml"
        scenario_path.write_text(yaml.safe_dump(data))
    weights = Path(args.weights) if args.weights else untrained_weights(
        tmp / "weights.pt", scenario_path)
    runs = []
    for i in range(args.missions):
        log_dir = tmp / f"mission{i}"
        log_dir.mkdir()
        runs.append(fly_one(scenario_path, weights, args.domain_id, log_dir, args.observer))
        print(f"mission {i + 1}: {runs[-1]['steps']} steps, "
              f"{runs[-1]['steps_per_s']:.0f} steps/s, policy_node p50 "
              f"{runs[-1]['node_p50']:.3f} ms p99 {runs[-1]['node_p99']:.3f} ms", flush=True)
    print()
    print(f"| closed loop over DDS ({load_scenario(scenario_path).name}, {args.missions} "
          f"missions of {runs[0]['steps']} steps{', with observer' if args.observer else ''})"
          f" | value |")
    print("|---|---|")
    rates = [r["steps_per_s"] for r in runs]
    print(f"| steps/s at policy_node (median, min) | {np.median(rates):.0f}, {min(rates):.0f} |")
    if args.observer:
        print(f"| steps/s seen by the observer (median) | "
              f"{np.median([r['observed_steps_per_s'] for r in runs]):.0f} |")
    print(f"| policy_node decision latency p50 (median over missions) | "
          f"{np.median([r['node_p50'] for r in runs]):.3f} ms |")
    print(f"| policy_node decision latency p99 (worst mission) | "
          f"{max(r['node_p99'] for r in runs):.3f} ms |")


if __name__ == "__main__":
    main()
