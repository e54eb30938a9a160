# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the ROS 2 closed loop over DDS (not a test): steps/s and decision latency.

Each mission runs ``uav_sim_node``, ``channel_node`` (expected rates) and ``policy_node``
as separate processes on a private domain (``--observer`` adds the demo's subscriber to
every topic, which costs CPU on a small machine). Reported:

- closed loop steps/s: steps over the time from the first step's state to the last one,
  as ``uav_sim_node`` logs it (sim step -> state -> policy -> command -> sim ...);
- decision latency in ``policy_node`` (``/uav/state`` callback entered -> ``/uav/cmd``
  and ``/uav/waypoint`` published), p50/p99 as the node logs them.

By default the mission is the paper's Fig. 3 scenario with a 10x battery and untrained
weights (a longer mission, ~320 decisions); ``--scenario`` / ``--weights`` fly others.

Run: ``python bench/bench_ros.py [--missions 3]`` (prints a Markdown table).
"""

from __future__ import annotations

import argparse
import contextlib
import re
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from uav_ls_rl.domains import DEMO_DOMAINS
from uav_ls_rl.nodes.harness import (NodeGroup, Observing, params_file, start_mission,
                                     wait_until)
from uav_ls_rl.mission import MissionModel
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


def fly_one(scenario_path: Path, weights: Path, domain: int, log_dir: Path,
            observe: bool) -> dict:
    """One mission over DDS; its timings from the nodes' logs (and the observer's)."""
    model = MissionModel(load_scenario(scenario_path))
    params = {"uav_sim_node": {"scenario": scenario_path},
              "channel_node": {"scenario": scenario_path, "expected": True},
              "policy_node": {"scenario": scenario_path, "weights": weights}}
    with contextlib.ExitStack() as stack:
        observer = None
        if observe:
            observer, _ = stack.enter_context(Observing(domain, model))
        group = stack.enter_context(NodeGroup(domain, log_dir))
        deadline = time.monotonic() + 120
        if observe:
            start_mission(group, observer, params, deadline)
        else:   # one at a time, as start_mission does, each once it is up
            for name in ("uav_sim_node", "channel_node", "policy_node"):
                node = group.start(name, params[name], params_file())
                wait_until(group, deadline, f"{name} did not come up",
                           lambda: f"[{name}]: scenario" in node.output())
        sim, policy = group.nodes[0], group.nodes[-1]
        wait_until(group, deadline, "the mission did not end",
                   lambda: "mission done:" in policy.output())
        sim_line, policy_line = sim.output(), policy.output()
    loop = re.search(r"after (\d+) steps.*, (\d+) steps/s", sim_line)
    node = re.search(r"p50 ([0-9.]+) ms p99 ([0-9.]+) ms", policy_line)
    run = {"steps": int(loop.group(1)), "steps_per_s": float(loop.group(2)),
           "node_p50": float(node.group(1)), "node_p99": float(node.group(2))}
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
    print(f"| steps/s at uav_sim_node (median, min) | {np.median(rates):.0f}, {min(rates):.0f} |")
    if args.observer:
        print(f"| steps/s seen by the observer (median) | "
              f"{np.median([r['observed_steps_per_s'] for r in runs]):.0f} |")
    print(f"| policy_node decision latency p50 (median over missions) | "
          f"{np.median([r['node_p50'] for r in runs]):.3f} ms |")
    print(f"| policy_node decision latency p99 (worst mission) | "
          f"{max(r['node_p99'] for r in runs):.3f} ms |")


if __name__ == "__main__":
    main()
