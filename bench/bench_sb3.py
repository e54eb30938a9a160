# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Side by side: Stable-Baselines3 DQN, sb3-contrib MaskablePPO and our default preset.

Each gets the same wall-clock budget on the same scenario, and each greedy policy is then
flown with expected rates and compared with the dynamic-programming optimum (a mission
that does not end at the final point counts as failed, 0 %).

- SB3 ``DQN`` trains on our Gymnasium env (:class:`uav_ls_rl.env.UavLsEnv`, one-hot
  observations, sampled fading, reward = collected data) with every hyperparameter at its
  default. It cannot mask actions; it is also flown with our shield added at evaluation.
  Its exploration schedule is a fraction of ``total_timesteps``, so a short calibration
  run measures its steps per second and ``total_timesteps`` matches the budget.
- sb3-contrib ``MaskablePPO`` is the fair peer: it gets the battery shield as its action
  mask (``UavLsEnv.action_masks()``) in training and at evaluation, our reward scaling
  (:func:`uav_ls_rl.dqn.reward_config`), ``--ppo-envs`` vectorized missions and the same
  100 x 100 network as ours; every other hyperparameter is at its default.
- ours: :data:`uav_ls_rl.dqn.DEFAULT`, the best greedy mission of the run.

    pip install -c constraints-ci.txt -e '.[bench]'
    python bench/bench_sb3.py --scenario paper_fig3_snr10 --seconds 60
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from uav_ls_rl.sweep.sb3 import maskable_ppo, stop_after

ALGORITHMS = ("sb3_dqn", "maskable_ppo", "ours")


def summary(mission, optimal_data: float, env_steps: int, wall_s: float) -> dict:
    """The figures of one greedy mission."""
    return {"collected_data": mission.collected_data, "returned": mission.returned,
            "ratio": mission.collected_data / optimal_data if mission.returned else 0.0,
            "landed_steps": mission.landed_steps, "env_steps": int(env_steps),
            "wall_s": wall_s, "env_steps_per_s": env_steps / wall_s}


def run_sb3_dqn(model, optimal_data: float, seconds: float, seed: int) -> dict:
    """SB3 DQN with defaults; flown as trained and with our shield added."""
    import torch
    from stable_baselines3 import DQN

    from uav_ls_rl.env import UavLsEnv, encode_observation
    from uav_ls_rl.mission import fly

    probe = DQN("MlpPolicy", UavLsEnv(model), seed=seed, verbose=0)
    start = time.perf_counter()
    probe.learn(total_timesteps=3_000)
    total = int(3_000 / (time.perf_counter() - start) * seconds)
    agent = DQN("MlpPolicy", UavLsEnv(model), seed=seed, verbose=0)
    start = time.perf_counter()
    agent.learn(total_timesteps=total, callback=stop_after(seconds))
    wall = time.perf_counter() - start

    def q_values(point, spent):
        obs = torch.from_numpy(encode_observation(model, point, spent, "onehot"))
        with torch.no_grad():
            return agent.q_net(obs)[0].numpy()

    plain = fly(model, lambda p, s: int(np.argmax(q_values(p, s))))
    shielded = fly(model, lambda p, s: int(np.argmax(np.where(model.shield_mask(p, s),
                                                              q_values(p, s), -np.inf))))
    out = summary(plain, optimal_data, agent.num_timesteps, wall)
    out["with_our_shield"] = summary(shielded, optimal_data, agent.num_timesteps, wall)
    return out


def run_maskable_ppo(model, optimal_data: float, seconds: float, seed: int,
                     num_envs: int) -> dict:
    """Train and fly sb3-contrib's MaskablePPO with the battery shield as its action mask."""
    from uav_ls_rl.mission import fly

    agent, choose = maskable_ppo(model, {"envs": num_envs}, seed)
    start = time.perf_counter()
    agent.learn(total_timesteps=10 ** 12, callback=stop_after(seconds))
    wall = time.perf_counter() - start
    return summary(fly(model, choose), optimal_data, agent.num_timesteps, wall)


def run_ours(model, optimal_data: float, seconds: float, seed: int) -> dict:
    """Our default preset; its best greedy mission (the one policy.pt keeps)."""
    from uav_ls_rl import dqn

    state = dqn.new_state(model, dqn.DEFAULT, seed)
    dqn.train(model, dqn.DEFAULT, state, optimal_data=optimal_data, time_limit_s=seconds)
    best = state.best_result
    return {"collected_data": best["collected_data"], "returned": best["returned"],
            "ratio": state.best_ratio, "landed_steps": best["landed_steps"],
            "env_steps": state.env_steps, "wall_s": state.wall_s,
            "env_steps_per_s": state.env_steps / state.wall_s,
            "time_to_99_s": state.first_ratio_99_s}


def main(argv: list[str] | None = None) -> int:
    """Train each for the same time, print the comparison as a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig3_snr10")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ppo-envs", type=int, default=8,
                        help="vectorized missions of MaskablePPO (default 8)")
    parser.add_argument("--only", nargs="+", choices=ALGORITHMS, default=list(ALGORITHMS))
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args(argv)

    import torch

    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.scenario import load_scenario

    torch.set_num_threads(1)
    scenario = load_scenario(args.scenario)
    model = MissionModel(scenario)
    optimal_data = optimal_mission(model)[0].collected_data
    out = {"scenario": scenario.name, "seconds": args.seconds, "optimal": optimal_data}
    if "sb3_dqn" in args.only:
        result = run_sb3_dqn(model, optimal_data, args.seconds, args.seed)
        out["sb3_dqn_with_our_shield"] = result.pop("with_our_shield")
        out["sb3_dqn"] = result
    if "maskable_ppo" in args.only:
        out["maskable_ppo"] = run_maskable_ppo(model, optimal_data, args.seconds, args.seed,
                                               args.ppo_envs)
    if "ours" in args.only:
        out["ours"] = run_ours(model, optimal_data, args.seconds, args.seed)

    print(f"\n{scenario.name}, {args.seconds:g} s wall-clock each, optimum "
          f"{optimal_data:.1f} bit/Hz\n")
    print("| learner | greedy mission, % of optimum | returned | landed steps | env steps "
          "| env steps/s |")
    print("|---|---|---|---|---|---|")
    for who in ("sb3_dqn", "sb3_dqn_with_our_shield", "maskable_ppo", "ours"):
        if who in out:
            r = out[who]
            print(f"| {who} | {100 * r['ratio']:.2f} | {'yes' if r['returned'] else 'no'} | "
                  f"{r['landed_steps']} | {r['env_steps']:,} | {r['env_steps_per_s']:,.0f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
