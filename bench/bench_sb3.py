# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Side by side: Stable-Baselines3 DQN with its defaults against our default preset.

Both get the same wall-clock budget on the same scenario. SB3 trains on our Gymnasium env
(:class:`uav_ls_rl.env.UavLsEnv`, one-hot observations, sampled fading, reward = collected
data) with every DQN hyperparameter at its default; as its exploration schedule is a
fraction of ``total_timesteps``, a short calibration run measures its steps per second so
that ``total_timesteps`` matches the budget. Both greedy policies are then flown with
expected rates and compared with the dynamic-programming optimum (a mission that does not
end at the final point counts as failed).

    pip install -c constraints-ci.txt 'stable-baselines3>=2.3'
    python bench/bench_sb3.py --scenario paper_fig3_snr10 --seconds 60
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    """Train both for the same time, print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig3_snr10")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args(argv)

    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    from uav_ls_rl import dqn
    from uav_ls_rl.env import UavLsEnv, encode_observation
    from uav_ls_rl.mission import MissionModel, fly
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    model = MissionModel(scenario)
    optimal, _ = optimal_mission(model)
    torch.set_num_threads(1)

    class StopAfter(BaseCallback):
        """Stop SB3's learn() after a wall-clock budget."""

        def __init__(self, seconds: float):
            super().__init__()
            self.seconds, self.start = seconds, time.perf_counter()

        def _on_step(self) -> bool:
            return time.perf_counter() - self.start < self.seconds

    # Calibrate SB3's speed so that its default schedule spans the budget.
    probe = DQN("MlpPolicy", UavLsEnv(scenario), seed=args.seed, verbose=0)
    start = time.perf_counter()
    probe.learn(total_timesteps=3_000)
    sb3_steps_per_s = 3_000 / (time.perf_counter() - start)
    total = int(sb3_steps_per_s * args.seconds)

    agent = DQN("MlpPolicy", UavLsEnv(scenario), seed=args.seed, verbose=0)
    start = time.perf_counter()
    agent.learn(total_timesteps=total, callback=StopAfter(args.seconds))
    sb3_wall = time.perf_counter() - start

    def sb3_choose(point, spent):
        obs = encode_observation(model, point, spent, "onehot")[0]
        return int(agent.predict(obs, deterministic=True)[0])

    def sb3_shielded(point, spent):
        obs = torch.from_numpy(encode_observation(model, point, spent, "onehot"))
        with torch.no_grad():
            q = agent.q_net(obs)[0].numpy()
        safe = model.safe_actions(point, spent)
        return int(np.argmax(np.where(safe, q, -np.inf))) if safe.any() else int(np.argmax(q))

    sb3 = fly(model, sb3_choose)
    sb3_data = sb3.collected_data if sb3.returned else 0.0
    shielded = fly(model, sb3_shielded)

    cfg = dqn.DEFAULT
    state = dqn.new_state(model, cfg, args.seed)
    dqn.train(model, cfg, state, optimal_data=optimal.collected_data,
              time_limit_s=args.seconds)
    ours = state.best_result

    out = {
        "scenario": scenario.name, "seconds": args.seconds, "optimal": optimal.collected_data,
        "sb3": {"collected_data": sb3.collected_data, "returned": sb3.returned,
                "ratio": sb3_data / optimal.collected_data, "landed_steps": sb3.landed_steps,
                "env_steps": int(agent.num_timesteps), "wall_s": sb3_wall,
                "env_steps_per_s": agent.num_timesteps / sb3_wall},
        "sb3_with_our_shield": {"collected_data": shielded.collected_data,
                                "returned": shielded.returned,
                                "ratio": (shielded.collected_data / optimal.collected_data
                                          if shielded.returned else 0.0),
                                "landed_steps": shielded.landed_steps,
                                "env_steps": int(agent.num_timesteps), "wall_s": sb3_wall},
        "ours": {"collected_data": ours["collected_data"], "returned": ours["returned"],
                 "ratio": state.best_ratio, "landed_steps": ours["landed_steps"],
                 "env_steps": state.env_steps, "wall_s": state.wall_s,
                 "env_steps_per_s": state.env_steps / state.wall_s,
                 "time_to_99_s": state.first_ratio_99_s},
    }
    out["ours_over_sb3"] = (state.best_ratio / out["sb3"]["ratio"]
                            if out["sb3"]["ratio"] > 0 else float("inf"))
    out["ours_over_sb3_with_our_shield"] = (
        state.best_ratio / out["sb3_with_our_shield"]["ratio"]
        if out["sb3_with_our_shield"]["ratio"] > 0 else float("inf"))
    out["ours_over_sb3_data_ignoring_return"] = ours["collected_data"] / sb3.collected_data
    for who in ("sb3", "sb3_with_our_shield", "ours"):
        r = out[who]
        print(f"{who:>19}: {100 * r['ratio']:6.2f}% of the optimum "
              f"({r['collected_data']:.0f} bit/Hz, returned {r['returned']}, landed "
              f"{r['landed_steps']} steps), {r['env_steps']} env steps in {r['wall_s']:.0f} s")
    print(f"ours / SB3 = {out['ours_over_sb3']:.2f}; ours / (SB3 + our shield at evaluation) "
          f"= {out['ours_over_sb3_with_our_shield']:.2f}; collected data, return ignored: "
          f"{out['ours_over_sb3_data_ignoring_return']:.2f} (same {args.seconds:g} s "
          f"wall-clock, {args.scenario})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
