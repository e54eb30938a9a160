# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Experiment probe: one training run of a preset (with overrides) on a scale scenario."""

from __future__ import annotations

import argparse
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


def main() -> int:
    """Train once and print the greedy curve and a JSON summary line."""
    parser = argparse.ArgumentParser()
    parser.add_argument("layout")
    parser.add_argument("grid", type=int)
    parser.add_argument("--preset", default="default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=300)
    parser.add_argument("--stop-ratio", type=float, default=0.99)
    parser.add_argument("--set", nargs="*", default=[], help="key=value (python literal)")
    args = parser.parse_args()
    import ast
    overrides = {}
    for item in args.set:
        key, value = item.split("=", 1)
        try:
            overrides[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            overrides[key] = value
    model = MissionModel(scale_scenario(args.layout, args.grid))
    optimal, _ = optimal_mission(model)
    cfg = dataclasses.replace(dqn.preset(args.preset), **overrides)
    state = dqn.new_state(model, cfg, args.seed)
    cpu0 = time.process_time()

    def progress(st, eps, ratio, stage=None):
        where = f"stage {stage:3d}" if stage else "         "
        print(f"  {where} ep {st.episodes:6d} steps {st.env_steps:9d} t {st.wall_s:6.1f} "
              f"eps {eps:.3f} greedy {100 * ratio:6.2f}%", flush=True)
    reason = curriculum.train(model, cfg, state, optimal_data=optimal.collected_data,
                              time_limit_s=args.time_limit, stop_ratio=args.stop_ratio,
                              progress=progress)
    out = {"layout": args.layout, "grid": args.grid, "seed": args.seed, "set": args.set,
           "stopped": reason, "best_ratio": state.best_ratio,
           "t99": state.first_ratio_99_s, "ep99": state.first_ratio_99_episode,
           "wall_s": state.wall_s, "cpu_s": time.process_time() - cpu0,
           "episodes": state.episodes, "env_steps": state.env_steps,
           "steps_per_s": state.env_steps / max(state.wall_s, 1e-9),
           "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
           "stages": [list(row) for row in state.stages],
           "best_steps": (state.best_result or {}).get("steps"),
           "best_landed_steps": (state.best_result or {}).get("landed_steps"),
           "optimal_steps": optimal.steps, "optimal_landed_steps": optimal.landed_steps}
    print("RESULT", json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
