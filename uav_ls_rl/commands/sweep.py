# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl sweep``: families x indices x methods x seeds on Ray, one row per run.

Writes ``DIR/results.csv`` and ``DIR/results.parquet`` (rewritten atomically as rows
finish), ``DIR/scenarios/<scenario_hash>.yaml`` (plain scenario files, the true worlds of
adapt runs too), ``DIR/weights/<run_id>.pt`` (the weights of each train row) and the figures
``ratio_by_method.png``, ``time_to_99_cdf.png`` and ``ratio_vs_grid.png``. A rerun skips
the runs already in the table; Ctrl-C or SIGTERM stops at the next finished row, keeps the
table consistent and exits 130 or 143. See docs/sweeps.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_ls_rl.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--spec", required=True, metavar="SWEEP.yaml",
                        help="sweep file: families, methods, seeds (see docs/sweeps.md)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="output folder; a rerun with the same DIR resumes")
    parser.add_argument("--address", metavar="ADDR",
                        help="join this Ray cluster (e.g. 10.0.0.1:6379, or 'auto'); "
                             "default: start a local Ray on this machine")
    parser.add_argument("--num-cpus", type=int, metavar="N",
                        help="CPUs of the local Ray, hence runs at once (default: all)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run the table's failed rows again")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Check, plan, run on Ray, write the table and the figures."""
    from uav_ls_rl.sweep.engine import check_address, require_ray

    require_ray()
    if args.num_cpus is not None and args.address:
        raise UserError("--num-cpus sizes a local Ray; a cluster at --address has its own")
    if args.num_cpus is not None and not 1 <= args.num_cpus <= 4096:
        raise UserError(f"--num-cpus must be in 1..4096, got {args.num_cpus}")
    from uav_ls_rl.files import check_writable, folder_lock
    from uav_ls_rl.interrupts import StopRequests
    from uav_ls_rl.sweep.spec import load_spec

    spec = load_spec(args.spec)
    check_address(args.address)
    out = Path(args.out)
    check_writable(out, "--out folder", folder=True)
    with folder_lock(out, "the --out folder"), StopRequests("uav-ls-rl sweep") as stops:
        return _sweep(args, spec, out, stops)


def _sweep(args, spec, out: Path, stops) -> int:
    from uav_ls_rl.sweep import engine
    from uav_ls_rl.sweep.plots import plot_sweep
    from uav_ls_rl.sweep.table import summary_lines, write_table

    planned = engine.plan(spec, out, retry_failed=args.retry_failed)
    print(f"sweep: {planned.total} runs, {planned.skipped} already in {out}, "
          f"{len(planned.tasks)} to run", flush=True)
    rows, interrupted, ran, failed, seconds = planned.rows, False, 0, 0, 0.0
    if planned.tasks and stops.reason is None:
        ray = engine.start_ray(args.address, args.num_cpus)
        try:
            outcome = engine.execute(ray, planned.tasks, planned.rows, out,
                                     stop=lambda: stops.reason is not None,
                                     progress=not args.no_progress)
        finally:
            ray.shutdown()
        rows, interrupted = outcome.rows, outcome.interrupted
        ran, failed, seconds = outcome.ran, outcome.failed, outcome.seconds
    write_table(out, rows)
    plot_sweep(rows, out)
    for line in summary_lines(rows):
        print(f"  {line}")
    failed_all = sum(row["status"] != "ok" for row in rows)
    print(f"sweep: ran {ran} runs ({failed} failed) in {seconds:.1f} s; the table holds "
          f"{len(rows)} rows ({failed_all} failed); wrote {out}/results.csv, results.parquet, "
          f"scenarios/, weights/, ratio_by_method.png, time_to_99_cdf.png, ratio_vs_grid.png")
    if interrupted or stops.exit_code is not None:
        print(f"interrupted: {len(planned.tasks) - ran} runs left; rerun the same command "
              f"to complete the sweep")
        return stops.exit_code or 130
    return 0
