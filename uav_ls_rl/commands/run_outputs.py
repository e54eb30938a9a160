# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What ``train`` and ``evaluate`` write and print alike, for one UAV and for a fleet.

``train``: the run's tables and learning curve (:func:`write_training_tables`) and the
end of an interrupted run (:func:`interrupted_exit`); ``evaluate``: the summary of its
sampled missions (:func:`sampled_summary`, :func:`sampled_line`); ``demo --report``: its
figures as a JSON file (:func:`write_json_report`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def write_training_tables(out: Path, state, reference_data: float, title: str) -> None:
    """``metrics.csv``, ``greedy.csv`` and ``learning_curve.png`` of a run's state.

    The curve draws the missions that began at the start(s), the greedy checks, and the
    reference (the optimum, or a fleet's planner) dashed.
    """
    from uav_ls_rl.checkpoint import GREEDY_COLUMNS, METRIC_COLUMNS
    from uav_ls_rl.plots import plot_learning_curve
    from uav_ls_rl.training_log import write_csv

    write_csv(out / "metrics.csv", METRIC_COLUMNS, state.metrics)
    write_csv(out / "greedy.csv", GREEDY_COLUMNS, state.greedy)
    from_start = [row for row in state.metrics if row[3] == "start"]
    plot_learning_curve([r[0] for r in from_start], [r[4] for r in from_start],
                        reference_data, out / "learning_curve.png", title=title,
                        greedy_episodes=[g[0] for g in state.greedy],
                        greedy_collected=[g[3] for g in state.greedy])


def interrupted_exit(args: argparse.Namespace, out: Path, reason: str, stops) -> int:
    """The exit code of a finished run: 0, or a stop request's, printing how to resume."""
    if reason == "interrupted" or stops.exit_code is not None:
        print(f"interrupted: continue with 'uav-ls-rl train --scenario {args.scenario} "
              f"--resume {out}'")
        return stops.exit_code or 130
    return 0


def sampled_summary(episodes: int, collected, returned) -> dict[str, Any]:
    """The ``sampled`` object of ``evaluate --json``: mean, spread and returned share."""
    return {"episodes": episodes, "mean": float(collected.mean()),
            "std": float(collected.std()), "returned_fraction": float(returned.mean())}


def sampled_line(summary: dict[str, Any], returned: str) -> str:
    """The line ``evaluate`` prints for :func:`sampled_summary`; ``returned``: what 100 % is of."""
    return (f"sampled fading, {summary['episodes']} missions: {summary['mean']:.1f} +- "
            f"{summary['std']:.1f} bit/Hz, {100 * summary['returned_fraction']:.0f}% "
            f"{returned}")


def write_json_report(path, figures: dict[str, Any]) -> None:
    """Write a command's figures to ``path`` as one JSON object, atomically (whole or none)."""
    from uav_ls_rl.files import atomic_write_text
    atomic_write_text(path, json.dumps(figures, indent=1) + "\n")
