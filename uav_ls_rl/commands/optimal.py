# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl optimal``: the dynamic-programming optimum of a scenario."""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", required=True,
                        help="scenario YAML file, or a shipped name such as paper_fig3_snr10")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--plot", metavar="PNG", help="also draw the optimal mission here")


def run(args: argparse.Namespace) -> int:
    """Solve, print, optionally plot."""
    from uav_ls_rl.files import check_writable
    from uav_ls_rl.scenario import load_fleet

    if args.plot:
        check_writable(args.plot, "--plot file")
    fleet = load_fleet(args.scenario)
    if fleet.size > 1:
        return _run_fleet(args, fleet)
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission

    scenario = fleet.members[0]
    model = MissionModel(scenario)
    result, _ = optimal_mission(model)
    if args.plot:
        from uav_ls_rl.plots import plot_mission
        plot_mission(model, result, args.plot, title=f"{scenario.name}: optimal mission")
    if args.json:
        print(json.dumps({"scenario": scenario.name, **result.to_json()}))
    else:
        print(describe(scenario.name, result))
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0


def _run_fleet(args: argparse.Namespace, fleet) -> int:
    """The exact joint optimum of a fleet: one line for the fleet, one per UAV."""
    from uav_ls_rl.fleet import FleetModel
    from uav_ls_rl.fleet_planner import optimal_fleet_mission

    model = FleetModel(fleet)
    result, _ = optimal_fleet_mission(model)
    if args.plot:
        from uav_ls_rl.plots import plot_fleet_mission
        plot_fleet_mission(model.models, result, args.plot,
                           title=f"{fleet.name}: optimal fleet mission")
    if args.json:
        print(json.dumps({"scenario": fleet.name, **result.to_json()}))
        return 0
    print(f"{fleet.name}: a fleet of {fleet.size} collected {result.collected_data:.3f} bit/Hz "
          f"in {result.steps} steps, "
          f"{'every UAV returned' if result.returned else 'NOT EVERY UAV RETURNED'}")
    for u, uav in enumerate(result.uavs):
        print("  " + describe(f"uavs[{u}]", uav).replace(" to the final point",
                                                         " to its final point"))
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


def describe(name: str, result) -> str:
    """Summarize a mission in one line for people."""
    spots = sorted({tuple(result.trajectory[i + 1]) for i, landed in enumerate(result.landed)
                    if landed})
    where = ", ".join(f"({x:g}, {y:g})" for x, y in spots) or "nowhere"
    return (f"{name}: collected {result.collected_data:.3f} bit/Hz in {result.steps} steps, "
            f"landed {result.landed_steps} steps at {where}, "
            f"{'returned' if result.returned else 'DID NOT RETURN'} to the final point")


def share_of_optimum(ratio: float, optimal_data: float, digits: int = 2) -> str:
    """``12.34% of the optimum 56.789 bit/Hz``, the one phrasing of a mission's share.

    An optimum of 0 (no user to serve) has no share to report: it is said as such.
    """
    if not optimal_data > 0:
        return "no share to report: the optimum collects 0 bit/Hz (no user to serve)"
    return f"{100 * ratio:.{digits}f}% of the optimum {optimal_data:.3f} bit/Hz"
