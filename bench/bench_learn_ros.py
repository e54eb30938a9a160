# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of learning in ROS: ``demo --learn`` against ``adapt``, and decision latency.

1. For each pair of ``bench_adapt.py``: ``uav-ls-rl demo --learn --json`` (three node
   processes over DDS) and the in-process adaptation, same seed and missions; the
   per-mission shares of the true optimum side by side, and the decision latency that
   ``policy_node`` reports for each mission (learning on; its ``~/mission_report``).
2. The same ``demo`` without ``--learn`` (one mission, learning off) for its latency, read
   from its ``--report`` file.
3. In process: decisions timed while :class:`OnlineLearner` learns in its background
   thread (the worst case: a next mission started before learning is over).

    python bench/bench_learn_ros.py --missions 5 --seed 0
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_adapt  # noqa: E402

from uav_ls_rl.online import OnlineLearner  # noqa: E402
from uav_ls_rl.policy import QPolicy  # noqa: E402
from uav_ls_rl.scenario import scenario_from_dict  # noqa: E402
from uav_ls_rl.adapt.world import World, fly_mission  # noqa: E402


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uav_ls_rl.cli", *args], capture_output=True,
                          text=True, timeout=900)


def ros_vs_adapt(pair: str, seed: int, missions: int, cache: Path, pairs: Path) -> None:
    """Run both, print one row per mission."""
    weights = bench_adapt.nominal_weights(pair, bench_adapt.PAIRS[pair][0], cache)
    done = _cli("demo", "--learn", "--scenario", str(pairs / f"{pair}_nominal.yaml"),
                "--world", str(pairs / f"{pair}_true.yaml"), "--weights", str(weights),
                "--missions", str(missions), "--seed", str(seed), "--json")
    if done.returncode != 0:
        sys.exit(f"demo --learn failed: {done.stderr[-2000:]}")
    ros = json.loads(done.stdout)
    local = bench_adapt.run_one(pair, "model", seed, missions, weights)
    for k, entry in enumerate(ros["missions"]):
        report = entry["mission_report"]
        p50, p99 = report["latency_p50_ms"], report["latency_p99_ms"]
        print(f"| {pair} | {k + 1} | {100 * entry['ratio']:.1f}% | "
              f"{100 * local['ratios'][k]:.1f}% | {p50} | {p99} |", flush=True)
    print(f"| {pair} | final | {100 * ros['final']['ratio']:.1f}% | "
          f"{100 * local['final_ratio']:.1f}% | | |", flush=True)


def latency_off(pair: str, cache: Path, pairs: Path) -> str:
    """p50 / p99 of one mission with learning off, from the demo's ``--report``."""
    weights = bench_adapt.nominal_weights(pair, bench_adapt.PAIRS[pair][0], cache)
    report_path = cache / "off.json"
    report_path.unlink(missing_ok=True)
    done = _cli("demo", "--scenario", str(pairs / f"{pair}_nominal.yaml"), "--weights",
                str(weights), "--sampled", "--out", str(cache / "off.png"),
                "--report", str(report_path))
    if not report_path.is_file():
        return f"demo failed (exit {done.returncode}): {done.stderr[-500:]}"
    report = json.loads(report_path.read_text())["mission_report"]
    if report is None:
        return "no mission report from policy_node"
    return f"p50 {report['latency_p50_ms']} ms, p99 {report['latency_p99_ms']} ms"


def concurrent_decisions(pair: str, cache: Path) -> None:
    """Time ``act`` while the learner thread runs (fit of the kept network included)."""
    torch.set_num_threads(1)
    nominal_dict, true_dict = bench_adapt.PAIRS[pair]
    nominal = scenario_from_dict(nominal_dict)
    weights = bench_adapt.nominal_weights(pair, nominal_dict, cache)
    online = OnlineLearner(nominal, QPolicy.load(weights, nominal), 1,
                           str(cache / f"{pair}_online.pt"), report=lambda line: None)
    world = World(scenario_from_dict(true_dict))
    for mission in range(3):
        online.new_mission()
        states, rates = [], {}

        def observe(point, spent, action, nxt, nxt_spent, rate):
            if not states:
                states.append(online.record_state(point, spent))
            online.record_action(len(online.states) - 1, action)
            rates[online.record_state(nxt, nxt_spent)] = rate

        fly_mission(world, online.act, observe)
        idle = _time_decisions(online, world, lambda: True, 2000)
        online.end_mission(rates)
        start = time.perf_counter()
        busy = _time_decisions(online, world, lambda: online.busy, None)
        learn_s = time.perf_counter() - start
        print(f"| {pair} | after mission {mission + 1} | {learn_s:.2f} | {len(busy)} | "
              f"{np.percentile(busy, 50):.3f} | {np.percentile(busy, 99):.3f} | "
              f"{np.percentile(idle, 99):.3f} |", flush=True)


def _time_decisions(online, world, keep_going, count):
    """Decision times in ms over the states of a greedy mission, cycled."""
    model = world.model
    times = []
    rng = np.random.default_rng(0)
    while keep_going() and (count is None or len(times) < count):
        point = int(rng.integers(model.num_points))
        spent = int(rng.integers(0, model.energy.last_spent))
        start = time.perf_counter()
        online.act(point, spent)
        times.append((time.perf_counter() - start) * 1e3)
    return np.array(times or [float("nan")])


def main() -> int:
    """Print the three tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", nargs="+", default=list(bench_adapt.PAIRS))
    parser.add_argument("--missions", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cache", type=Path, default=Path("runs/bench_adapt"))
    parser.add_argument("--only-threads", action="store_true",
                        help="only the in-process table (decisions while learning)")
    args = parser.parse_args()
    if args.only_threads:
        args.pairs, args.missions = [], 0
    pairs = args.cache / "pairs"
    subprocess.run([sys.executable, str(Path(__file__).with_name("bench_adapt.py")),
                    "--write-pairs", str(pairs)], check=True)
    print("| pair | mission | demo --learn (ROS) | adapt (in process) | decision p50 [ms] | "
          "decision p99 [ms] |\n|---|---|---|---|---|---|")
    for pair in args.pairs:
        ros_vs_adapt(pair, args.seed, args.missions, args.cache, pairs)
    print()
    for pair in args.pairs:
        print(f"learning off, {pair}: {latency_off(pair, args.cache, pairs)}")
    print("\n| pair | learning | learning time [s] | decisions meanwhile | p50 [ms] | "
          "p99 [ms] | p99 idle [ms] |\n|---|---|---|---|---|---|---|")
    for pair in (list(bench_adapt.PAIRS) if args.only_threads else args.pairs):
        concurrent_decisions(pair, args.cache)
    return 0


if __name__ == "__main__":
    sys.exit(main())
