# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl plot``: the paper's Fig. 3/4 view of a scenario and its optimal mission."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", required=True,
                        help="scenario YAML file, or a shipped name such as paper_fig3_snr10")
    parser.add_argument("--out", required=True, metavar="PNG", help="where to write the figure")


def run(args: argparse.Namespace) -> int:
    """Solve the scenario and draw it."""
    from uav_ls_rl.files import check_writable
    from uav_ls_rl.scenario import load_fleet

    check_writable(args.out, "--out file")
    fleet = load_fleet(args.scenario)
    if fleet.size > 1:
        return _plot_fleet(args, fleet)
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.plots import plot_mission

    scenario = fleet.members[0]
    model = MissionModel(scenario)
    result, _ = optimal_mission(model)
    plot_mission(model, result, args.out, title=f"{scenario.name}: optimal mission")
    print(f"plot written to {args.out}")
    return 0


def _plot_fleet(args: argparse.Namespace, fleet) -> int:
    """The exact joint optimum where it fits its limit, else the planner's mission (said so)."""
    from uav_ls_rl import limits
    from uav_ls_rl.fleet import FleetModel
    from uav_ls_rl.fleet_planner import joint_plan_states, optimal_fleet_mission
    from uav_ls_rl.fleet_priority import plan_fleet
    from uav_ls_rl.plots import plot_fleet_mission

    model = FleetModel(fleet)
    if fleet.size == 2 and joint_plan_states(model) <= limits.MAX_FLEET_PLAN_STATES:
        result, _ = optimal_fleet_mission(model)
        title = f"{fleet.name}: optimal fleet mission"
    else:
        planned = plan_fleet(model)
        result = planned.result
        title = f"{fleet.name}: planned fleet mission, {100 * planned.gap:.2f} % below a bound"
        print(f"the exact joint optimum of this fleet is beyond its limit (docs/fleet.md): "
              f"drawing the planner's mission, {100 * planned.gap:.2f} % below the upper bound "
              f"{planned.upper_bound:.1f} bit/Hz")
    plot_fleet_mission(model.models, result, args.out, title=title)
    print(f"plot written to {args.out}")
    return 0
