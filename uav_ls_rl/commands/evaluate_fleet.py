# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl evaluate`` on a fleet scenario: fly fleet weights' greedy joint mission.

The mission is :meth:`uav_ls_rl.fleet_learn.FleetPolicy.mission`, flown by
:func:`uav_ls_rl.fleet.fly_fleet` with expected rates: the tally a fleet flown over ROS is
compared with. It is scored against the exact joint optimum where that fits its limit,
else against the prioritised planner. ``--episodes N`` adds the mean and standard
deviation over N fleet missions under sampled fading (each user's associated link).
"""

from __future__ import annotations

import argparse
import json

from uav_ls_rl.errors import UserError


def refuse_fleet_weights(path, scenario) -> None:
    """One line when fleet weights are given for a scenario of one UAV.

    Any other file is left to the single-UAV loader and its own refusals.
    """
    from uav_ls_rl.fleet_learn import weights_kind
    from uav_ls_rl.files import shown_path

    if path is None or not path.is_file():
        return
    try:
        kind = weights_kind(path)
    except UserError:
        return
    if kind == "fleet":
        raise UserError(f"{shown_path(path)}: fleet weights; scenario '{scenario.name}' has "
                        "one UAV (train single-UAV weights for it)")


def sampled_fleet_missions(policy, episodes: int, seed: int):
    """Collected data and every-UAV-returned flags of ``episodes`` greedy fleet missions."""
    import numpy as np

    from uav_ls_rl.fleet_env import BatchedFleetEnv

    env = BatchedFleetEnv(policy.model, episodes, rates="sampled", seed=seed)
    env.reset()
    returned = np.zeros(episodes, dtype=bool)
    while not env.done.all():
        _, terminated, info = env.step(policy.act(env.point, env.spent))
        returned |= terminated & info["returned"]
    return env.collected.copy(), returned


def run_fleet(args: argparse.Namespace, fleet) -> int:
    """Load fleet weights, fly, print."""
    from uav_ls_rl.commands.optimal import describe
    from uav_ls_rl.commands.run_outputs import sampled_line, sampled_summary
    from uav_ls_rl.fleet_learn import FleetPolicy, reference_mission
    from uav_ls_rl.limits import check_episodes
    from uav_ls_rl.policy import resolve_weights

    if args.weights is None:
        raise UserError(f"no shipped weights for fleet scenario '{fleet.name}'; train some "
                        "with 'uav-ls-rl train --scenario FILE --out DIR' and pass --weights DIR")
    if args.shield is False:
        raise UserError("--no-shield: a fleet policy always flies with the battery shield and "
                        "the separation rule as masks")
    policy = FleetPolicy.load(resolve_weights(args.weights), fleet)
    if args.episodes is not None:
        check_episodes(args.episodes, policy.network.obs_size * fleet.size)
    result = policy.mission()
    kind, reference = reference_mission(policy.model)
    label = "the optimum" if kind == "optimal" else "the planner"
    ratio = result.ratio_to(reference.collected_data)
    out = {"scenario": fleet.name, "weights": str(policy.path), "kind": "fleet",
           "shield": True, **result.to_json(), "reference": kind,
           "reference_data": reference.collected_data,
           "ratio": ratio if reference.collected_data > 0 else None}
    if args.episodes is not None:
        collected, returned = sampled_fleet_missions(policy, args.episodes, args.seed)
        out["sampled"] = sampled_summary(args.episodes, collected, returned)
    if args.plot:
        from uav_ls_rl.plots import plot_fleet_mission
        plot_fleet_mission(policy.model.models, result, args.plot,
                           title=f"{fleet.name}: greedy fleet policy, "
                                 f"{100 * ratio:.1f}% of {label}")
    if args.json:
        print(json.dumps(out))
        return 0
    status = "every UAV returned" if result.returned else "NOT EVERY UAV RETURNED"
    print(f"{fleet.name}: a fleet of {fleet.size} collected {result.collected_data:.3f} bit/Hz "
          f"in {result.steps} steps, {status}")
    for u, uav in enumerate(result.uavs):
        print("  " + describe(f"uavs[{u}]", uav).replace(" to the final point",
                                                         " to its final point"))
    print(f"{100 * ratio:.2f}% of {label} {reference.collected_data:.3f} bit/Hz "
          f"(weights {policy.path})")
    if args.episodes is not None:
        print(sampled_line(out["sampled"], "with every UAV returned"))
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
