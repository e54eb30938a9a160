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
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.scenario import load_scenario

    if args.plot:
        check_writable(args.plot, "--plot file")
    scenario = load_scenario(args.scenario)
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
