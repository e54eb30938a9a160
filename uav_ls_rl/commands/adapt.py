# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl adapt``: fly missions in a true world, learning from the measured sum rates.

The learner starts from weights trained on the nominal scenario and sees only its own
states, actions and measured sum rates; the true world (``--world``) scores every mission
with expected rates against its exact optimum. ``--out`` writes the adapted ``policy.pt``
and a plot of the per-mission share of the optimum.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from uav_ls_rl.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", required=True, metavar="NOMINAL",
                        help="the scenario the weights were trained on (the learner's prior)")
    parser.add_argument("--world", required=True, metavar="TRUE",
                        help="the scenario the missions are flown in (only users, obstacles "
                             "and channel may differ)")
    parser.add_argument("--weights", metavar="W",
                        help="weights trained on NOMINAL, or a train output folder "
                             "(default: the shipped weights for NOMINAL)")
    parser.add_argument("--missions", type=int, required=True, metavar="K",
                        help="learning missions to fly in the true world")
    parser.add_argument("--seed", type=int, default=0, help="seed of fading and learner")
    parser.add_argument("--method", default="model", choices=("model", "dqn", "live"),
                        help="model: corrected rate map + fitted Q (default); dqn: the "
                             "trainer on the corrected map; live: model-free fine-tuning")
    parser.add_argument("--out", metavar="DIR",
                        help="write DIR/policy.pt (adapted weights) and DIR/adapt.png")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args: argparse.Namespace) -> int:
    """Load, check, fly and learn, report."""
    if args.missions < 1:
        raise UserError(f"--missions must be at least 1, got {args.missions}")
    import torch

    from uav_ls_rl.adapt import AdaptConfig, Learner, check_compatible
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.policy import QPolicy, save_policy
    from uav_ls_rl.scenario import load_scenario
    from uav_ls_rl.world import World, adapt_in_world, fly_mission

    torch.set_num_threads(1)
    nominal = load_scenario(args.scenario)
    true = load_scenario(args.world)
    check_compatible(nominal, true)
    weights = args.weights
    if weights is not None and Path(weights).is_dir():
        weights = Path(weights) / "policy.pt"
    policy = QPolicy.load(weights, nominal)
    world = World(true, seed=args.seed)
    learner = Learner(nominal, policy.network, policy.metadata,
                      AdaptConfig(method=args.method, seed=args.seed + 1))

    def progress(k: int, flown) -> None:
        if not args.json:
            status = "returned" if flown.result.returned else "DID NOT RETURN"
            print(f"mission {k}/{args.missions}: {flown.result.collected_data:.1f} bit/Hz, "
                  f"{100 * flown.ratio:.1f}% of the optimum, {status}", flush=True)

    flown, final = adapt_in_world(learner, world, args.missions, progress)
    _, nominal_plan = optimal_mission(MissionModel(nominal))
    nominal_ratio = fly_mission(world, nominal_plan.best_action).ratio
    out = {"scenario": nominal.name, "world": true.name, "method": args.method,
           "seed": args.seed, "optimal": world.optimal_data, "nominal_plan_ratio": nominal_ratio,
           "missions": [{"mission": k + 1, **f.to_json()} for k, f in enumerate(flown)],
           "final": final.to_json()}
    if args.out:
        folder = Path(args.out)
        meta = dict(policy.metadata)
        meta["adapted"] = {"world_name": true.name, "world_hash": true.content_hash,
                           "method": args.method, "missions": args.missions,
                           "seed": args.seed, "final_ratio": final.ratio}
        save_policy(folder / "policy.pt", learner.network(), meta)
        from uav_ls_rl.plots import plot_adaptation
        plot_adaptation({f"adapting ({args.method})": [f.ratio for f in flown]}, nominal_ratio,
                        folder / "adapt.png",
                        title=f"{nominal.name} flown in {true.name}: final greedy "
                              f"{100 * final.ratio:.1f}% of the optimum")
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"final greedy mission: {final.result.collected_data:.1f} bit/Hz, "
          f"{100 * final.ratio:.1f}% of the optimum {world.optimal_data:.1f} bit/Hz "
          f"(nominal plan: {100 * nominal_ratio:.1f}%), "
          f"{'returned' if final.result.returned else 'DID NOT RETURN'}")
    if args.out:
        print(f"adapted weights written to {Path(args.out) / 'policy.pt'}")
    return 0
