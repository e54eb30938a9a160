# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl plan``: a fleet's planned mission, its upper bound and, if it fits, the optimum."""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", required=True,
                        help="fleet scenario YAML file (uavs:), or a shipped name")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--plot", metavar="PNG", help="also draw the planned fleet mission here")
    parser.add_argument("--no-exact", action="store_true",
                        help="skip the exact joint optimum even where it is within its limit")


def run(args: argparse.Namespace) -> int:
    """Plan, bound, compare with the exact optimum where it fits, print."""
    from uav_ls_rl import limits
    from uav_ls_rl.files import check_writable
    from uav_ls_rl.fleet import FleetModel
    from uav_ls_rl.fleet_planner import joint_plan_states, optimal_fleet_mission
    from uav_ls_rl.fleet_priority import plan_fleet
    from uav_ls_rl.scenario import load_fleet

    if args.plot:
        check_writable(args.plot, "--plot file")
    fleet = load_fleet(args.scenario)
    model = FleetModel(fleet)
    planned = plan_fleet(model)
    exact = None
    if not args.no_exact and fleet.size <= 2 and (
            fleet.size == 1 or joint_plan_states(model) <= limits.MAX_FLEET_PLAN_STATES):
        exact = optimal_fleet_mission(model)[0].collected_data
    result = planned.result
    if args.plot:
        from uav_ls_rl.plots import plot_fleet_mission
        plot_fleet_mission(model.models, result, args.plot, title=f"{fleet.name}: planned")
    if args.json:
        print(json.dumps({"scenario": fleet.name, **result.to_json(),
                          "upper_bound": planned.upper_bound, "gap": planned.gap,
                          "optimum": exact, "order": list(planned.order)}))
        return 0
    print(f"{fleet.name}: planned {result.collected_data:.3f} bit/Hz in {result.steps} steps "
          f"({'every UAV returned' if result.returned else 'NOT EVERY UAV RETURNED'}), "
          f"upper bound {planned.upper_bound:.3f}: gap {100 * planned.gap:.2f} %")
    if exact is not None:
        print(f"  exact joint optimum {exact:.3f} bit/Hz: the plan is "
              f"{100 * result.collected_data / exact:.2f} % of it")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
