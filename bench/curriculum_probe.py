# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Experiment probe: coarse-to-fine training of a scale scenario."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from scale_scenarios import scale_scenario  # noqa: E402

from uav_ls_rl import curriculum, dqn  # noqa: E402
from uav_ls_rl.mission import MissionModel  # noqa: E402
from uav_ls_rl.planner import optimal_mission  # noqa: E402


def parse_set(items):
    out = {}
    for item in items:
        key, value = item.split("=", 1)
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value
    return out


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("layout")
    parser.add_argument("grid", type=int)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=300)
    parser.add_argument("--stage-ratio", type=float, default=0.99)
    parser.add_argument("--stage-time", type=float, default=60)
    parser.add_argument("--stop-ratio", type=float, default=0.99)
    parser.add_argument("--stages", type=int, nargs="*")
    parser.add_argument("--set", nargs="*", default=[], help="all stages")
    parser.add_argument("--fine", nargs="*", default=[], help="later stages")
    parser.add_argument("--scale-divisor", type=int, default=1)
    args = parser.parse_args()
    fine_model = MissionModel(scale_scenario(args.layout, args.grid))
    grids = args.stages or curriculum.coarse_grids(args.grid)
    base = dataclasses.replace(dqn.DEFAULT, encoding="fourier", **parse_set(args.set))
    t0 = time.perf_counter()
    weights = None
    total_episodes = total_steps = 0
    for i, grid in enumerate(grids):
        model = fine_model if grid == args.grid else MissionModel(
            curriculum.coarse_scenario(fine_model.scenario, grid))
        optimal, _ = optimal_mission(model)
        cfg = base
        if args.scale_divisor:
            cfg = dataclasses.replace(cfg, reward_divisor=cfg.reward_divisor * (grid - 1) / 10)
        if i > 0:
            cfg = dataclasses.replace(cfg, **parse_set(args.fine))
        state = dqn.new_state(model, cfg, args.seed + i)
        if weights is not None:
            state.q_network.load_state_dict(weights)
            state.target_network.load_state_dict(weights)
            zero = dqn.greedy_mission(model, state.q_network, dqn.TorchObservation(
                model, cfg.encoding), cfg.shield)
            print(f"stage {grid}: zero-shot {100 * zero.collected_data / optimal.collected_data:.2f}% returned {zero.returned}", flush=True)
        last = grid == args.grid
        left = args.time_limit - (time.perf_counter() - t0)

        def progress(st, eps, ratio):
            print(f"  [{grid}] ep {st.episodes:6d} steps {st.env_steps:9d} t {time.perf_counter() - t0:6.1f} "
                  f"eps {eps:.3f} greedy {100 * ratio:6.2f}%", flush=True)
        reason = dqn.train(model, cfg, state, optimal_data=optimal.collected_data,
                           time_limit_s=left if last else min(left, args.stage_time),
                           stop_ratio=args.stop_ratio if last else args.stage_ratio,
                           progress=progress) if True else None
        total_episodes += state.episodes
        total_steps += state.env_steps
        weights = state.best_state
        print(f"stage {grid} done: {reason} best {100 * state.best_ratio:.2f}% ep {state.episodes} t {time.perf_counter() - t0:.1f}", flush=True)
    wall = time.perf_counter() - t0
    out = {"layout": args.layout, "grid": args.grid, "seed": args.seed, "grids": grids,
           "set": args.set, "fine": args.fine, "stopped": reason, "best_ratio": state.best_ratio,
           "fine_t99": state.first_ratio_99_s, "fine_ep99": state.first_ratio_99_episode,
           "wall_s": wall, "episodes": total_episodes, "env_steps": total_steps,
           "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    print("RESULT", json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
