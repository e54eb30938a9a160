# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl evaluate``: fly the greedy policy of trained weights, compare with the optimum.

The mission is flown with expected rates (as docs/model.md evaluates); ``--episodes N`` adds
the mean and standard deviation of the collected data over N missions under sampled fading.
Without ``--weights`` the shipped weights whose scenario hash matches are used. A fleet
scenario (``uavs:``) flies fleet weights (:mod:`uav_ls_rl.commands.evaluate_fleet`).
"""

from __future__ import annotations

import argparse
import json

from uav_ls_rl.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", required=True,
                        help="scenario YAML file, or a shipped name such as paper_fig3_snr10")
    parser.add_argument("--weights", metavar="W",
                        help="weights file, or a train output folder holding policy.pt "
                             "(default: the shipped weights for this scenario)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--episodes", type=int, metavar="N",
                        help="also fly N missions under sampled fading: mean and std")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampled fading")
    shield = parser.add_mutually_exclusive_group()
    shield.add_argument("--shield", dest="shield", action="store_true", default=None,
                        help="mask actions with the battery shield (default: as trained)")
    shield.add_argument("--no-shield", dest="shield", action="store_false",
                        help="plain greedy on Q, no battery shield")
    parser.add_argument("--plot", metavar="PNG", help="also draw the greedy mission here")


def sampled_missions(policy, episodes: int, seed: int, shield: bool):
    """Collected data and return flags of ``episodes`` greedy missions under sampled fading."""
    import numpy as np

    from uav_ls_rl.env import BatchedMissionEnv

    env = BatchedMissionEnv(policy.model, episodes, rates="sampled",
                            encoding=policy.encoding, seed=seed)
    env.reset()
    while not env.done.all():
        env.step(np.asarray(policy.act(env.point, env.spent, shield=shield)))
    return env.collected.copy(), env.point == policy.model.final


def run(args: argparse.Namespace) -> int:
    """Load, fly, print."""
    from uav_ls_rl.files import check_writable
    from uav_ls_rl.limits import MAX_EPISODES, check_episodes, check_seed
    if args.episodes is not None and not 1 <= args.episodes <= MAX_EPISODES:
        raise UserError(f"--episodes must be in 1..{MAX_EPISODES:,}, got {args.episodes}")
    check_seed(args.seed)
    if args.plot:
        check_writable(args.plot, "--plot file")
    from uav_ls_rl.commands.optimal import describe, share_of_optimum
    from uav_ls_rl.commands.run_outputs import sampled_line, sampled_summary
    from uav_ls_rl.mission import fly
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.policy import QPolicy, resolve_weights
    from uav_ls_rl.scenario import load_fleet

    fleet = load_fleet(args.scenario)
    if fleet.size > 1:
        from uav_ls_rl.commands.evaluate_fleet import run_fleet
        return run_fleet(args, fleet)
    scenario = fleet.members[0]
    from uav_ls_rl.commands.evaluate_fleet import refuse_fleet_weights
    refuse_fleet_weights(resolve_weights(args.weights), scenario)
    policy = QPolicy.load(resolve_weights(args.weights), scenario)
    if args.episodes is not None:
        check_episodes(args.episodes, policy.network.obs_size)
    shield = policy.metadata.get("shield", True) if args.shield is None else args.shield
    optimal, _ = optimal_mission(policy.model)
    result = fly(policy.model, lambda p, s: policy.act(p, s, shield=shield))
    ratio = result.ratio_to(optimal.collected_data)
    out = {"scenario": scenario.name, "weights": str(policy.path), "shield": bool(shield),
           **result.to_json(), "optimal": optimal.collected_data,
           "ratio": ratio if optimal.collected_data > 0 else None}
    if args.episodes is not None:
        collected, returned = sampled_missions(policy, args.episodes, args.seed, shield)
        out["sampled"] = sampled_summary(args.episodes, collected, returned)
    if args.plot:
        from uav_ls_rl.plots import plot_mission
        plot_mission(policy.model, result, args.plot,
                     title=f"{scenario.name}: greedy policy, "
                           f"{share_of_optimum(ratio, optimal.collected_data, 1)}")
    if args.json:
        print(json.dumps(out))
        return 0
    print(describe(scenario.name, result))
    failed = "" if result.returned else "a failed mission (did not return): "
    print(f"{failed}{share_of_optimum(ratio, optimal.collected_data)} "
          f"(weights {policy.path}, shield {'on' if shield else 'off'})")
    if args.episodes is not None:
        print(sampled_line(out["sampled"], "returned"))
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
