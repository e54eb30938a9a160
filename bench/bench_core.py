# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the core: planner time and batched-env throughput (not a test).

Run: ``python bench/bench_core.py`` (prints a Markdown table for docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uav_ls_rl.env import BatchedMissionEnv
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission, reachable_levels
from uav_ls_rl.scenario import load_scenario, scenario_from_dict


def best_of(fn, repeats: int) -> float:
    """Fastest wall-clock time of ``repeats`` calls, in seconds."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def large_scenario(points: int, battery_wh: float) -> MissionModel:
    """The paper's users scaled onto a finer grid, with a bigger battery."""
    base = load_scenario("paper_fig4_beta0.1").to_dict()
    base["grid"]["cell_m"] = 1000 / (points - 1)
    base["uav"]["battery_wh"] = battery_wh
    base["uav"]["speed_mps"] = base["grid"]["cell_m"] / 8.0
    return MissionModel(scenario_from_dict(base))


def env_steps_per_s(model: MissionModel, num_envs: int, seconds: float) -> float:
    """Shielded random actions with sampled fading, resetting finished missions."""
    env = BatchedMissionEnv(model, num_envs, rates="sampled", seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        mask = env.safe_action_mask()
        scores = rng.random(mask.shape) * mask
        _, _, terminated, _ = env.step(scores.argmax(axis=1))
        if terminated.any():
            env.reset(terminated)
        steps += num_envs
    return steps / (time.perf_counter() - start)


def main() -> None:
    """Print the figures as Markdown tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="per env measurement")
    args = parser.parse_args()
    print("| scenario | grid | battery levels | planner (build model + DP + mission) |")
    print("|---|---|---|---|")
    cases = [(name, MissionModel(load_scenario(name))) for name in
             ("paper_fig3_snr10", "paper_fig3_snr-15", "paper_fig4_beta0.01",
              "paper_fig4_beta0.1")]
    cases += [("paper users, 21x21, 62 Wh", large_scenario(21, 62)),
              ("paper users, 41x41, 124 Wh", large_scenario(41, 124))]
    for name, model in cases:
        levels = len(reachable_levels(model))
        seconds = best_of(lambda: optimal_mission(MissionModel(model.scenario)), 3)
        print(f"| {name} | {model.n}x{model.n} | {levels} | {seconds * 1e3:.1f} ms |")
    print()
    print("| batched env (paper_fig3_snr10, sampled fading, shielded random actions) "
          "| steps/s |")
    print("|---|---|")
    model = MissionModel(load_scenario("paper_fig3_snr10"))
    for num_envs in (1, 64, 1024, 4096):
        rate = env_steps_per_s(model, num_envs, args.seconds)
        print(f"| num_envs = {num_envs} | {rate:,.0f} |")


if __name__ == "__main__":
    main()
