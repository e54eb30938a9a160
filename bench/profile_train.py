# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Where the trainer's time goes: env, encoding, forward, backward, optimizer, replay, checks.

Profiles one training run (cProfile, fixed episode budget, no early stop) and prints the
cumulative time of each part as a share of the training loop:

    python bench/profile_train.py paper_fig3_snr10 --episodes 1500
    python bench/profile_train.py scale_city_41 --episodes 1500

cProfile adds a per-call overhead, so the shares of the many small numpy calls are
somewhat inflated; the order of the parts is what to read.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_train import scenario  # noqa: E402

from uav_ls_rl import curriculum, dqn  # noqa: E402
from uav_ls_rl.mission import MissionModel  # noqa: E402
from uav_ls_rl.planner import optimal_mission  # noqa: E402

#: Part of the loop -> (file suffix, function name) whose cumulative time it is.
PARTS = {
    "env step (dynamics, sampled fading)": [("env.py", "step")],
    "encoding (observations)": [("torch_encoding.py", "__call__")],
    "forward passes (acting, targets, loss)": [("module.py", "_call_impl")],
    "backward": [("_tensor.py", "backward")],
    "optimizer (Adam, grad clipping)": [
        ("optimizer.py", "wrapper"), ("clip_grad.py", "clip_grad_norm_")],
    "replay (sample, add) and n-step": [
        ("replay.py", "sample"), ("replay.py", "add"), ("replay.py", "push")],
    "shield masks": [("mission.py", "shield_mask")],
    "greedy checks (expected rates)": [("train_checks.py", "greedy_check")],
}


def main() -> int:
    """Profile and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--episodes", type=int, default=1500)
    parser.add_argument("--preset", default=None, help="default: picked by grid size")
    args = parser.parse_args()
    model = MissionModel(scenario(args.scenario))
    optimal, _ = optimal_mission(model)
    cfg = dqn.preset(args.preset or dqn.auto_preset(model))
    state = dqn.new_state(model, cfg, 0)
    profile = cProfile.Profile()
    profile.enable()
    curriculum.train(model, cfg, state, optimal_data=optimal.collected_data,
                     episodes=args.episodes)
    profile.disable()
    stats = pstats.Stats(profile).stats
    cumulative = {}
    for (filename, _, name), (_, _, _, cum, _) in stats.items():
        key = (Path(filename).name, name)
        cumulative[key] = cumulative.get(key, 0.0) + cum
    total = max(cum for (f, n), cum in cumulative.items() if (f, n) == ("dqn.py", "train"))
    print(f"{args.scenario} ({model.n} x {model.n}), preset {cfg.preset}: {state.episodes} "
          f"episodes, {state.env_steps} env steps, {total:.1f} s in train() under cProfile")
    print("| part | s | % of train() |\n|---|---|---|")
    for part, keys in PARTS.items():
        seconds = sum(cumulative.get(key, 0.0) for key in keys)
        print(f"| {part} | {seconds:.1f} | {100 * seconds / total:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
