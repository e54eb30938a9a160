# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the trainer: time and episodes to 99% of the optimum, env steps per second.

Runs the ``default`` preset on the paper's four scenarios and on scenarios it was never
tuned on (other grids, batteries, SNRs, obstacles, several landing spots, another fading
model, start != (0, 0)), each for a few seeds, stopping at ``--stop-ratio`` of the
dynamic-programming optimum or the time limit; then the ``paper`` preset for the same time
on the paper's 10 dB scenario; then the raw speed of the batched environment.

    python bench/bench_train.py                        # everything (long: tens of minutes)
    python bench/bench_train.py --only unseen_grid6 --seeds 0 1 2 --time-limit 300
    python bench/bench_train.py --json bench/results_train.json
    python bench/bench_train.py --scale                   # the fine-grid scale table only
    python bench/bench_train.py --scale --grids 41 --layouts city spread --seeds 0
    python bench/bench_train.py --scale --grids 41 --layouts bench/scale41/twin.yaml
    python bench/bench_train.py --scale --grids 41 --set coarse_true_spots=true
    python bench/bench_train.py --scale --grids 41 --set coarse_shift=false
    python bench/bench_train.py --scale --set coarse_plan_share=0
    python bench/bench_train.py --scale --set last_plan_share=0.25

The scale table trains the scenario files of ``bench/scale41/`` (five seeds each) and
``bench/scale81/`` (three seeds each), layouts the trainer was never tuned on, with the
preset the trainer picks by size (``fine`` from 21 up); ``--layouts`` names others (the
layouts of ``bench/scale_scenarios.py``, placed on any of ``--grids``, or files). Each run
is a task of the sweep machinery (``uav_ls_rl.sweep``, the ``sweep`` extra) on a local
Ray, its peak resident memory its own; 300 s per run, 1800 s on 81 x 81. Below the rows,
each grid's worst case: the slowest run, the most episodes, the lowest final ratio and
every run that missed 99 %.

Wall-clock figures depend on the machine and on what else runs on it; docs/benchmarks.md states
the machine they were measured on.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from uav_ls_rl import curriculum, dqn
from uav_ls_rl.env import BatchedMissionEnv
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import load_scenario, scenario_from_dict

PAPER = ("paper_fig3_snr10", "paper_fig3_snr-15", "paper_fig4_beta0.01", "paper_fig4_beta0.1")


def _uav(start, final, battery_wh, speed_mps=12.5, flight_power_w=400, comm_power_w=40):
    return {"start_m": start, "final_m": final, "altitude_m": 40, "speed_mps": speed_mps,
            "battery_wh": battery_wh, "flight_power_w": flight_power_w,
            "comm_power_w": comm_power_w}


#: Scenarios the default preset was not tuned on.
UNSEEN = {
    "unseen_grid6": {   # 6 x 6 grid, start mid-edge, final in another corner, two spots
        "name": "unseen_grid6", "grid": {"size_m": 500, "cell_m": 100},
        "uav": _uav([200, 0], [0, 500], 14),
        "channel": {"cell_edge_snr_db": 5},
        "users_m": [[450, 450], [500, 300], [100, 100], [350, 500], [420, 380]],
        "landing_spots_m": [[300, 300], [0, 200]],
    },
    "unseen_grid16": {   # 16 x 16 grid, three spots, two buildings
        "name": "unseen_grid16", "grid": {"size_m": 1500, "cell_m": 100},
        "uav": _uav([0, 0], [1500, 1500], 45),
        "channel": {"cell_edge_snr_db": 10, "nlos_factor": 0.05},
        "users_m": [[1200, 200], [1300, 300], [1250, 100], [1400, 250], [200, 1300],
                    [300, 1400], [800, 800], [700, 900], [1100, 1200], [500, 300]],
        "landing_spots_m": [[1100, 400], [400, 1100], [800, 600]],
        "obstacles": [{"x_m": [1000, 1080], "y_m": [250, 330], "height_m": 120},
                      {"x_m": [450, 520], "y_m": [1150, 1250], "height_m": 80}],
    },
    "unseen_snr-5_obstacles": {   # -5 dB, start and final swapped corners, two buildings
        "name": "unseen_snr-5_obstacles", "grid": {"size_m": 1000, "cell_m": 100},
        "uav": _uav([1000, 0], [0, 1000], 28),
        "channel": {"cell_edge_snr_db": -5, "nlos_factor": 0.1},
        "users_m": [[200, 200], [100, 300], [300, 100], [800, 800], [900, 700], [500, 500],
                    [600, 200], [150, 850]],
        "landing_spots_m": [[300, 300], [700, 700], [100, 900]],
        "obstacles": [{"x_m": [380, 460], "y_m": [380, 460], "height_m": 150},
                      {"x_m": [620, 680], "y_m": [720, 790], "height_m": 60}],
    },
    "unseen_round_trip": {   # 8 x 8, back to base, other powers and speed, rayleigh fading
        "name": "unseen_round_trip", "grid": {"size_m": 700, "cell_m": 100},
        "uav": _uav([0, 0], [0, 0], 20, speed_mps=10, flight_power_w=300, comm_power_w=60),
        "channel": {"cell_edge_snr_db": 0, "fading": "rayleigh", "path_loss_exponent": 2.5},
        "users_m": [[600, 600], [700, 500], [500, 700], [100, 600]],
        "landing_spots_m": [[400, 500]],
    },
    "unseen_no_spot": {   # no landing spot at all: hover by the users and return
        "name": "unseen_no_spot", "grid": {"size_m": 1000, "cell_m": 100},
        "uav": _uav([0, 500], [1000, 500], 31),
        "channel": {"cell_edge_snr_db": 0},
        "users_m": [[500, 900], [600, 1000], [400, 950], [900, 100]],
    },
}


def scenario(name: str):
    """A paper scenario, one of :data:`UNSEEN`, or ``scale_<layout>_<grid>``."""
    if name.startswith("scale_"):
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from scale_scenarios import scale_scenario
        layout, grid = name[len("scale_"):].rsplit("_", 1)
        return scale_scenario(layout, int(grid))
    return scenario_from_dict(UNSEEN[name]) if name in UNSEEN else load_scenario(name)


def run_training(name: str, preset: str | None, seed: int, time_limit_s: float,
                 stop_ratio: float | None) -> dict:
    """One training run; the time and episodes at which the greedy mission first hit 99%.

    ``preset`` None: the one the trainer picks by grid size (:func:`dqn.auto_preset`).
    """
    model = MissionModel(scenario(name))
    optimal, _ = optimal_mission(model)
    preset = preset or dqn.auto_preset(model)
    cfg = dqn.preset(preset)
    state = dqn.new_state(model, cfg, seed)
    reason = curriculum.train(model, cfg, state, optimal_data=optimal.collected_data,
                              time_limit_s=time_limit_s, stop_ratio=stop_ratio)
    best = state.best_result or {}
    return {"scenario": name, "preset": preset, "seed": seed, "stopped": reason,
            "optimal": optimal.collected_data, "best_ratio": state.best_ratio,
            "best_returned": best.get("returned"), "best_landed_steps": best.get("landed_steps"),
            "best_collected_data": best.get("collected_data"),
            "time_to_99_s": state.first_ratio_99_s,
            "episodes_to_99": state.first_ratio_99_episode,
            "wall_s": state.wall_s, "episodes": state.episodes, "env_steps": state.env_steps,
            "train_env_steps_per_s": state.env_steps / max(state.wall_s, 1e-9),
            "grid": model.n, "stages": [list(row) for row in state.stages],
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


#: The scale table's scenario files: ``bench/scale<grid>/*.yaml`` (layouts the trainer was
#: not tuned on), run at that grid with SCALE_SEEDS seeds each.
SCALE_FOLDER = Path(__file__).resolve().parent / "scale{grid}"
#: Seeds per layout of the scale table, by grid (others: three).
SCALE_SEEDS = {41: 5, 81: 3}


def scale_layouts(grid: int, names: list[str] | None) -> list[str]:
    """The layouts of the scale table at ``grid``: ``names``, or the grid's scenario files.

    A name is a layout of ``bench/scale_scenarios.py`` (placed on any grid) or a scenario
    file (its own grid); without names, the files of ``bench/scale<grid>/`` or, where there
    is no such folder, every layout of ``bench/scale_scenarios.py``.
    """
    if names:
        return names
    folder = Path(str(SCALE_FOLDER).format(grid=grid))
    if folder.is_dir():
        return [str(p) for p in sorted(folder.glob("*.yaml"))]
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from scale_scenarios import LAYOUTS
    return list(LAYOUTS)


def scale_model(layout: str, grid: int) -> MissionModel:
    """A scale layout on ``grid``: a scenario file (it must have that grid) or a named layout."""
    if layout.endswith((".yaml", ".yml")):
        model = MissionModel(load_scenario(layout))
        if model.n != grid:
            raise SystemExit(f"{layout}: a {model.n} x {model.n} grid, not {grid} x {grid}")
        return model
    return MissionModel(scenario(f"scale_{layout}_{grid}"))


def scale_table(grids: list[int], layouts: list[str] | None, seeds: list[int] | None,
                stop_ratio: float, num_cpus: int = 1, out: str | None = None,
                assignments: dict | None = None) -> list[dict]:
    """The scale table, run through the sweep machinery (``uav_ls_rl.sweep``) on a local Ray.

    Each run is a Ray task on a worker of its own CPU; its peak memory is its own (the
    worker's peak is reset per run). ``out`` keeps the sweep table there, so that a rerun
    skips the runs already made. After the rows, each grid's worst case: the slowest run,
    the most episodes and the lowest final ratio, and every run that missed the target.
    ``assignments``: ``--set`` changes of every run's preset (``coarse_true_spots: true``
    trains the coarse stages with each landing spot at its true position,
    ``coarse_shift: false`` on coarse grids that snap the spots, ``coarse_plan_share: 0``
    without plan missions).
    """
    import tempfile

    from uav_ls_rl.sweep import engine
    from uav_ls_rl.sweep.spec import Method
    from uav_ls_rl.sweep.table import read_rows

    folder = Path(out or tempfile.mkdtemp(prefix="bench-scale-"))
    done = {row["run_id"]: row for row in read_rows(folder)}
    tasks, info, keys = [], {}, []
    for grid in grids:
        limit = 1800.0 if grid > 41 else 300.0
        options = {"time_limit_s": limit, "stop_ratio": stop_ratio}
        if assignments:
            options["set"] = dict(assignments)
        method = Method("train", "train", options, cpus=1, memory_mb=2000 if grid > 41 else 1000)
        for layout in scale_layouts(grid, layouts):
            model = scale_model(layout, grid)
            name = Path(layout).stem
            info[(name, grid)] = (model.scenario.cell_m, optimal_mission(model)[0].steps,
                                  dqn.auto_preset(model))
            for seed in seeds or range(SCALE_SEEDS.get(grid, 3)):
                task = engine.make_task(f"scale_{name}", grid, model.scenario, method, seed)
                keys.append((name, grid, seed, task["run_id"]))
                if task["run_id"] not in done:
                    tasks.append(task)
    rows = list(done.values())
    if tasks:
        ray = engine.start_ray(None, num_cpus)
        try:
            rows = engine.execute(ray, tasks, rows, folder, stop=lambda: False).rows
        finally:
            ray.shutdown()
    by_id = {row["run_id"]: row for row in rows}
    print(f"sweep table: {folder}/results.csv")
    print("| grid | scenario | cell [m] | optimal steps | preset | seed | time to 99% [s] | "
          "episodes to 99% | final % of optimum | stages: grid missions -> % of its optimum | "
          "env steps/s | peak RSS [MB] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    results = []
    for name, grid, seed, key in keys:
        r = dict(by_id[key], layout=name, grid=grid, seed=seed)
        results.append(r)
        if r["status"] != "ok":
            print(f"| {grid} | {name} | - | - | - | {seed} | failed: {r['error']} |")
            continue
        cell, steps, preset = info[(name, grid)]
        print(f"| {grid} | {name} | {cell:g} | {steps} | {preset} | {seed} | "
              f"{_fmt(r['time_to_99_s'], '.1f')} | {_fmt(r['episodes_to_99'], 'd')} | "
              f"{100 * r['ratio']:.2f} | {_stages(json.loads(r['stages']))} | "
              f"{r['env_steps_per_s']:.0f} | {r['peak_rss_mb']:.0f} |", flush=True)
    print()
    for line in worst_cases(results):
        print(line)
    return results


def worst_cases(results: list[dict]) -> list[str]:
    """Per grid: runs at the target, median and worst time and episodes, the lowest ratio.

    A run that missed the target counts as the worst, whatever its time: it is named.
    """
    lines = []
    for grid in sorted({r["grid"] for r in results}):
        runs = [r for r in results if r["grid"] == grid]
        ok = [r for r in runs if r["status"] == "ok" and r["time_to_99_s"] is not None]
        missed = [f"{r['layout']} seed {r['seed']} ({100 * r['ratio']:.2f} %)"
                  if r["status"] == "ok" else f"{r['layout']} seed {r['seed']} (failed)"
                  for r in runs if r not in ok]
        line = f"{grid} x {grid}: {len(ok)}/{len(runs)} runs reached 99 %"
        if ok:
            slow = max(ok, key=lambda r: r["time_to_99_s"])
            most = max(ok, key=lambda r: r["episodes_to_99"])
            times = [r["time_to_99_s"] for r in ok]
            line += (f"; time to 99 %: median {statistics.median(times):.1f} s, worst "
                     f"{slow['time_to_99_s']:.1f} s ({slow['layout']} seed {slow['seed']}); "
                     f"episodes: median "
                     f"{statistics.median(r['episodes_to_99'] for r in ok):.0f}, worst "
                     f"{most['episodes_to_99']} ({most['layout']} seed {most['seed']})")
        ratios = [r["ratio"] for r in runs if r["status"] == "ok"]
        if ratios:
            line += f"; lowest final ratio {100 * min(ratios):.2f} %"
        if missed:
            line += "; WORST: missed 99 %: " + ", ".join(missed)
        lines.append(line)
    return lines


def env_speed(name: str, num_envs: int, seconds: float = 3.0) -> float:
    """Env steps per second of :class:`BatchedMissionEnv` alone (random actions, sampled)."""
    env = BatchedMissionEnv(MissionModel(scenario(name)), num_envs, rates="sampled", seed=0)
    rng = np.random.default_rng(0)
    env.reset()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(rng.integers(0, 9, num_envs))
        env.observe()
        if env.done.any():
            env.reset(env.done)
        steps += num_envs
    return steps / (time.perf_counter() - start)


def _stages(rows) -> str:
    """Coarse stages (and their attempts) as ``grid: missions -> % of its optimum``."""
    return "; ".join(f"{row[0]}: {row[1]} -> {100 * row[4]:.1f}" for row in rows) or "-"


def _fmt(value, spec):
    return "-" if value is None else format(value, spec)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="scenario names (default: all)")
    parser.add_argument("--seeds", nargs="*", type=int, default=None,
                        help="seeds (default 0 1 2; scale table: 5 at 41 x 41, 3 at 81 x 81)")
    parser.add_argument("--time-limit", type=float, default=300.0)
    parser.add_argument("--stop-ratio", type=float, default=0.99)
    parser.add_argument("--paper-time-limit", type=float, default=300.0,
                        help="budget of the paper preset run (0: skip)")
    parser.add_argument("--json", help="also write all results here")
    parser.add_argument("--scale", action="store_true", help="only the scale table")
    parser.add_argument("--grids", nargs="*", type=int, default=[41, 81])
    parser.add_argument("--layouts", nargs="*", default=None,
                        help="scale layouts: names of bench/scale_scenarios.py or scenario "
                             "files (default: bench/scale<grid>/*.yaml, else every named one)")
    parser.add_argument("--num-cpus", type=int, default=1,
                        help="scale table: runs at once on the local Ray (default 1: timings "
                             "without contention)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="scale table: change every run's preset (e.g. --set "
                             "coarse_true_spots=true --set stall_episodes=400)")
    parser.add_argument("--sweep-out", metavar="DIR",
                        help="scale table: keep the sweep table here (a rerun resumes)")
    args = parser.parse_args(argv)
    if args.scale:
        from uav_ls_rl.train_config import parse_assignments
        results = scale_table(args.grids, args.layouts, args.seeds, args.stop_ratio,
                              args.num_cpus, args.sweep_out, parse_assignments(args.set))
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"scale": results}, f, indent=1)
        return 0
    names = args.only or list(PAPER) + list(UNSEEN)
    args.seeds = [0, 1, 2] if args.seeds is None else args.seeds

    results = []
    print("| scenario | seed | time to 99% [s] | episodes to 99% | best % of optimum | "
          "returned | train env steps/s |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        for seed in args.seeds:
            r = run_training(name, "default", seed, args.time_limit, args.stop_ratio)
            results.append(r)
            print(f"| {name} | {seed} | {_fmt(r['time_to_99_s'], '.1f')} | "
                  f"{_fmt(r['episodes_to_99'], 'd')} | {100 * r['best_ratio']:.2f} | "
                  f"{r['best_returned']} | {r['train_env_steps_per_s']:.0f} |", flush=True)
    reached = [r for r in results if r["time_to_99_s"] is not None]
    if reached:
        times = [r["time_to_99_s"] for r in reached]
        episodes = [r["episodes_to_99"] for r in reached]
        print(f"\nreached 99% in {len(reached)}/{len(results)} runs; time to 99%: median "
              f"{statistics.median(times):.1f} s, max {max(times):.1f} s; episodes: median "
              f"{statistics.median(episodes):.0f}, max {max(episodes)}")

    if args.paper_time_limit > 0:
        r = run_training("paper_fig3_snr10", "paper", 0, args.paper_time_limit, None)
        results.append(r)
        print(f"\npaper preset (Algorithm 1), paper_fig3_snr10, {args.paper_time_limit:g} s: "
              f"best greedy {100 * r['best_ratio']:.1f}% of the optimum (collected "
              f"{r['best_collected_data']:.0f} bit/Hz, returned: {r['best_returned']}, landed "
              f"{r['best_landed_steps']} steps; a mission that does not return scores 0), "
              f"{r['episodes']} episodes, {r['env_steps']} env steps")

    speeds = {n: env_speed("paper_fig3_snr10", n) for n in (1, 32, 1024)}
    for n, speed in speeds.items():
        print(f"BatchedMissionEnv alone, {n} missions: {speed:,.0f} env steps/s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"runs": results, "env_steps_per_s": speeds}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
