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
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.plots import plot_mission
    from uav_ls_rl.scenario import load_scenario

    check_writable(args.out, "--out file")
    scenario = load_scenario(args.scenario)
    model = MissionModel(scenario)
    result, _ = optimal_mission(model)
    plot_mission(model, result, args.out, title=f"{scenario.name}: optimal mission")
    print(f"plot written to {args.out}")
    return 0
