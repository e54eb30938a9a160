# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The benchmark study: the trainer against the DP optimum over the paper's random family.

Runs ``bench/study_paper_random.yaml`` (100 ``paper_random`` scenarios x 3 seeds, the
default trainer stopping at 99 % of the optimum or after 300 s) with ``uav-ls-rl sweep`` on
a local Ray of ``--workers`` CPUs, into ``--out`` (default ``runs/study_w<workers>``: a
rerun resumes it). It keeps the sweep's wall-clock per session in ``DIR/study.json`` and
prints the figures in the format of docs/benchmarks.md: the distribution of time to 99 %
(median, p90, max), the share of training runs at >= 99 % within the budget, runs at once.
``--compare DIR1 DIR2`` prints the speedup of the second study over the first (the same
runs, fresh, with 1 and 2 workers) and plots both CDFs of time to 99 %.

    python bench/bench_study.py --workers 1                       # the full study: hours
    python bench/bench_study.py --workers 2
    python bench/bench_study.py --compare runs/study_w1 runs/study_w2
    python bench/bench_study.py --workers 1 --count 6 --seeds 0   # a pilot of 6 runs
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import yaml

SPEC = Path(__file__).resolve().parent / "study_paper_random.yaml"
STUDY_JSON = "study.json"


def study_spec(count: int | None, seeds: list[int] | None,
               time_limit_s: float | None) -> dict:
    """The study's sweep file, with the pilot's smaller count, seeds or budget if given."""
    spec = yaml.safe_load(SPEC.read_text())
    if count is not None:
        spec["families"][0]["count"] = count
    if seeds is not None:
        spec["seeds"] = seeds
    if time_limit_s is not None:
        spec["methods"][1]["train"]["time_limit_s"] = time_limit_s
    return spec


def budget_s(spec: dict) -> float:
    """The training budget of the study's train method."""
    return float(spec["methods"][1]["train"]["time_limit_s"])


def run_study(out: Path, workers: int, spec: dict) -> int:
    """``uav-ls-rl sweep`` of ``spec`` into ``out``; the session's wall-clock into study.json."""
    from uav_ls_rl.cli import main as cli_main
    from uav_ls_rl.files import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    spec_path = out / "study.yaml"
    atomic_write_text(spec_path, yaml.safe_dump(spec, sort_keys=False))
    record = _record(out)
    if record.get("spec", spec) != spec or record.get("workers", workers) != workers:
        sys.exit(f"{out}: holds a study of another spec or worker count; use another --out")
    start = time.perf_counter()
    code = cli_main(["sweep", "--spec", str(spec_path), "--out", str(out),
                     "--num-cpus", str(workers)])
    wall = time.perf_counter() - start
    sessions = record.get("sessions", []) + [{"wall_s": wall, "exit": code,
                                              "host": os.uname().nodename,
                                              "load_avg_1m": os.getloadavg()[0]}]
    atomic_write_text(out / STUDY_JSON, json.dumps(
        {"spec": spec, "workers": workers, "sessions": sessions}, indent=1))
    return code


def _record(out: Path) -> dict:
    path = out / STUDY_JSON
    return json.loads(path.read_text()) if path.is_file() else {}


def figures(out: Path) -> dict:
    """The study's figures from its table and study.json."""
    from uav_ls_rl.sweep.table import read_rows

    record = _record(out)
    budget = budget_s(record["spec"])
    rows = read_rows(out)
    train = [r for r in rows if r["method_name"] == "train"]
    ok = [r for r in train if r["status"] == "ok"]
    reached = np.array([r["time_to_99_s"] for r in ok if r["time_to_99_s"] is not None
                        and r["time_to_99_s"] <= budget])
    episodes = np.array([r["episodes_to_99"] for r in ok if r["time_to_99_s"] is not None
                         and r["time_to_99_s"] <= budget])
    wall = sum(s["wall_s"] for s in record["sessions"])
    run_s = sum(r["seconds"] or 0.0 for r in rows)

    def spread(values):
        if not len(values):
            return None
        return {"median": float(np.median(values)), "p90": float(np.percentile(values, 90)),
                "max": float(values.max())}

    return {"workers": record["workers"], "runs": len(rows), "train_runs": len(train),
            "train_ok": len(ok), "failed": sum(r["status"] != "ok" for r in rows),
            "budget_s": budget, "at_99_within_budget": len(reached),
            "share_at_99": len(reached) / len(train) if train else None,
            "time_to_99_s": spread(reached), "episodes_to_99": spread(episodes),
            "ratio_median": float(np.median([r["ratio"] for r in ok])) if ok else None,
            "wall_s": wall, "runs_s": run_s, "runs_at_once": run_s / wall if wall else None,
            "env_steps_per_s_median": float(np.median([r["env_steps_per_s"] for r in ok]))
            if ok else None,
            "load_avg_1m": [s["load_avg_1m"] for s in record["sessions"]]}


def _spread(d: dict | None, unit: str, digits: int) -> str:
    return "—" if d is None else " / ".join(f"{d[k]:.{digits}f}" for k in
                                            ("median", "p90", "max")) + unit


def print_figures(f: dict, header: bool = True) -> None:
    """One row of the docs' study table (with its header)."""
    share = "—" if f["share_at_99"] is None else f"{100 * f['share_at_99']:.1f} %"
    ratio = "—" if f["ratio_median"] is None else f"{100 * f['ratio_median']:.2f} %"
    speed = "—" if f["env_steps_per_s_median"] is None else \
        f"{f['env_steps_per_s_median']:,.0f}"
    at_once = "—" if f["runs_at_once"] is None else f"{f['runs_at_once']:.2f}"
    if header:
        print("| workers | training runs | at >= 99 % within the budget | time to 99 %: median / "
              "p90 / max | episodes to 99 %: median / p90 / max | ratio median | wall-clock of "
              "the sweep | runs at once | env steps/s, median |")
        print("|---|---|---|---|---|---|---|---|---|")
    print(f"| {f['workers']} | {f['train_runs']} ({f['failed']} failed rows) | "
          f"{f['at_99_within_budget']} / {f['train_runs']} ({share}, {f['budget_s']:g} s) | "
          f"{_spread(f['time_to_99_s'], ' s', 1)} | {_spread(f['episodes_to_99'], '', 0)} | "
          f"{ratio} | {f['wall_s']:.0f} s | {at_once} | {speed} |")


def compare(first: Path, second: Path) -> None:
    """Speedup of ``second`` over ``first`` (the same spec), and both CDFs in one figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uav_ls_rl.sweep.table import read_rows

    a, b = _record(first), _record(second)
    if a.get("spec") != b.get("spec"):
        sys.exit(f"{first} and {second} ran different specs: no speedup to give")
    fa, fb = figures(first), figures(second)
    print_figures(fa)
    print_figures(fb, header=False)
    print(f"\nspeedup, {fb['workers']} workers over {fa['workers']}: "
          f"{fa['wall_s'] / fb['wall_s']:.2f}x (wall-clock {fa['wall_s']:.0f} s -> "
          f"{fb['wall_s']:.0f} s; runs at once {fa['runs_at_once']:.2f} -> "
          f"{fb['runs_at_once']:.2f})")
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for folder, f in ((first, fa), (second, fb)):
        times = np.sort([r["time_to_99_s"] for r in read_rows(folder)
                         if r["method_name"] == "train" and r["time_to_99_s"] is not None])
        ax.step(np.concatenate([[0], times]),
                np.arange(len(times) + 1) / max(f["train_runs"], 1), where="post",
                label=f"{f['workers']} worker(s), wall-clock {f['wall_s']:.0f} s")
    ax.set_xlim(0, fa["budget_s"])
    ax.set_xlabel("wall-clock seconds of the run")
    ax.set_ylabel("share of training runs at >= 99 %")
    ax.set_title("Time to 99 % of the optimum, paper_random")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(second / "time_to_99_workers.png", dpi=120)
    print(f"wrote {second / 'time_to_99_workers.png'}")


def main(argv: list[str] | None = None) -> int:
    """Run or resume a study, or compare two."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, choices=(1, 2),
                        help="CPUs of the local Ray: runs at once")
    parser.add_argument("--out", type=Path, help="study folder (default runs/study_w<N>)")
    parser.add_argument("--count", type=int, help="scenarios (default: the spec's 100)")
    parser.add_argument("--seeds", type=int, nargs="+", help="seeds (default: 0 1 2)")
    parser.add_argument("--time-limit", type=float, help="training budget, s (default 300)")
    parser.add_argument("--compare", type=Path, nargs=2, metavar=("DIR1", "DIR2"))
    args = parser.parse_args(argv)
    if args.compare:
        compare(*args.compare)
        return 0
    if args.workers is None:
        parser.error("--workers 1|2 (or --compare DIR1 DIR2)")
    out = args.out or Path(f"runs/study_w{args.workers}")
    code = run_study(out, args.workers, study_spec(args.count, args.seeds, args.time_limit))
    print()
    print_figures(figures(out))
    return code


if __name__ == "__main__":
    sys.exit(main())
