# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Ablation runs of the fine-grid trainer on the scenario files of bench/scale41 and scale81.

One process runs a list of (variant, scenario file, seed) runs one after the other, each
with an episode budget (not a time limit, so that the figures do not depend on the
machine's load), and appends one JSON line per run to ``--out``: whether the greedy
mission reached ``--stop-ratio`` of the optimum, the episodes, env steps and process CPU
seconds it took, the coarse stages, and the plan of the seed the last stage started from
against the optimal plan (landing spot, rest length, steps before the rest).

    python bench/scale_ablation.py --files bench/scale41/*.yaml --seeds 0 1 2 --out a41.jsonl
    python bench/scale_ablation.py --summary a41.jsonl   # the Markdown table

``--variants`` name the entries of :data:`VARIANTS`: configuration changes of the ``fine``
preset. A run already in ``--out`` is skipped, so an interrupted list resumes.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

from uav_ls_rl import curriculum, dqn
from uav_ls_rl.mission import MissionModel, MissionResult
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import load_scenario

#: The fields of every variant that the fine preset had before plan missions: no shift, no
#: plan missions, the last stage's starts those of the seeded stages; a variant names what
#: it changes from these.
UNAIDED = {"coarse_true_spots": False, "coarse_shift": False, "coarse_fine_attempts": 0,
           "coarse_plan_share": 0.0, "last_plan_share": 0.0, "stall_episodes": 0,
           "exploring_starts": curriculum.SEEDED["exploring_starts"],
           "spot_starts": dqn.preset("fine").spot_starts,
           "gradient_steps": dqn.preset("fine").gradient_steps,
           "learning_starts": dqn.preset("fine").learning_starts,
           "route_share": dqn.preset("fine").route_share}
#: The last stage of ``spot_g2_late``: spot starts, two gradient steps per env step and the
#: first update after 25,000 transitions.
LATE = {"exploring_starts": 0.5, "spot_starts": 0.5, "gradient_steps": 2,
        "learning_starts": 25_000}
#: Variants: changes to the ``fine`` preset (DqnConfig fields). ``coarse_true_spots``,
#: ``coarse_shift``, ``coarse_fine_attempts`` and ``coarse_plan_share`` (:data:`COARSE_FIELDS`)
#: change the coarse stages (variants that share them share their coarse stages); the other
#: fields only the last stage.
VARIANTS: dict[str, dict] = {name: dict(UNAIDED, **changes) for name, changes in {
    # the coarse stages snap the landing spots to their points (the fine preset until plan
    # missions)
    "no_escape": {},
    "escape": {"stall_episodes": 400},   # + escapes after 400
    # the coarse stages keep each landing spot's true position (coarse_true_spots: true)
    "true_spots": {"coarse_true_spots": True},
    "true_spots_escape": {"coarse_true_spots": True, "stall_episodes": 400},
    # the coarse grids' origin moved so that the landing spots are their points
    "shift": {"coarse_shift": True},
    "shift_true_spots": {"coarse_shift": True, "coarse_true_spots": True},
    # ... and the last coarse grid's three candidates flown on the fine grid, the best kept
    "shift_pick3": {"coarse_shift": True, "coarse_fine_attempts": 3},
    "pick3": {"coarse_fine_attempts": 3},
    # shifted coarse grids, a quarter of their missions flown by their optimal plan
    "shift_plan": {"coarse_shift": True, "coarse_plan_share": 0.25},
    # ... and a quarter of the last stage's missions started on a landing spot
    "shift_plan_spot": {"coarse_shift": True, "coarse_plan_share": 0.25,
                        "exploring_starts": 0.5, "spot_starts": 0.5},
    # ... with three quarters of the last stage's missions from random feasible states
    "spot_more": {"coarse_shift": True, "coarse_plan_share": 0.25,
                  "exploring_starts": 0.75, "spot_starts": 0.5},
    # ... with two gradient steps per batched env step (not four)
    "spot_g2": {"coarse_shift": True, "coarse_plan_share": 0.25, "exploring_starts": 0.5,
                "spot_starts": 0.5, "gradient_steps": 2},
    # ... and no update before 25,000 transitions are in the replay (not 2,000)
    "spot_g2_late": {"coarse_shift": True, "coarse_plan_share": 0.25, **LATE},
    # ... and half (a quarter) of the missions from the start first fly a shortest route,
    # drawn step by step, to a landing spot drawn at random
    "route_half": {"coarse_shift": True, "coarse_plan_share": 0.25, **LATE,
                   "route_share": 0.5},
    "route_quarter": {"coarse_shift": True, "coarse_plan_share": 0.25, **LATE,
                      "route_share": 0.25},
    # ... a quarter of all missions routed, a quarter on a spot, none from other random
    # states, half from the start: the fine preset (curriculum.LAST_STAGE)
    "route_spot": {"coarse_shift": True, "coarse_plan_share": 0.25, **curriculum.LAST_STAGE},
    # ... with the target network copied every 400 gradient steps (not 100)
    "spot_tgt": {"coarse_shift": True, "coarse_plan_share": 0.25,
                 "exploring_starts": 0.5, "spot_starts": 0.5, "target_update_steps": 400},
    # ... and a quarter of the last stage's flown by the asked grid's optimal plan
    "shift_plan_last": {"coarse_shift": True, "coarse_plan_share": 0.25,
                        "last_plan_share": 0.25},
    # plan missions on the snapped coarse grids and in the last stage
    "plan_last": {"coarse_plan_share": 0.25, "last_plan_share": 0.25},
}.items()}
#: The fields of a variant that change its coarse stages.
COARSE_FIELDS = ("coarse_true_spots", "coarse_shift", "coarse_fine_attempts",
                 "coarse_plan_share")


def coarse_key(variant: str) -> tuple:
    """The coarse-stage fields of ``variant`` (the fine preset's where it does not name them)."""
    fine = dqn.preset("fine")
    return tuple(VARIANTS[variant].get(name, getattr(fine, name)) for name in COARSE_FIELDS)


def plan_summary(result: MissionResult) -> dict:
    """Where a mission rests and for how long: first landed point, landed steps, steps before."""
    landed = [i for i, flag in enumerate(result.landed) if flag]
    return {"spot": result.trajectory[landed[0] + 1] if landed else None,
            "landed_steps": result.landed_steps,
            "steps_before_rest": landed[0] if landed else None, "steps": result.steps,
            "returned": result.returned, "collected_data": round(result.collected_data, 1)}


def one_seed(path: str, variants: list[str], seed: int, episodes: int,
             stop_ratio: float, done=None) -> list[dict]:
    """Train the coarse stages of ``path`` with ``seed``, then each variant's last stage.

    Variants that differ only in the last stage start from the same seed weights (a copy
    of the state after their shared coarse stages): a paired comparison. Each row's CPU
    seconds count the coarse stages too.
    """
    rows = []
    for key in sorted({coarse_key(v) for v in variants}, reverse=True):
        group = [v for v in variants if coarse_key(v) == key]
        rows += _one_coarse(path, group, seed, episodes, stop_ratio,
                            dict(zip(COARSE_FIELDS, key)), done)
    return rows


def _one_coarse(path: str, variants: list[str], seed: int, episodes: int,
                stop_ratio: float, coarse_fields: dict, done=None) -> list[dict]:
    """The runs of ``variants``, which share the coarse stages of ``coarse_fields``."""
    model = MissionModel(load_scenario(path))
    optimal, _ = optimal_mission(model)
    base = dataclasses.replace(dqn.preset("fine"), **coarse_fields)
    state = dqn.new_state(model, base, seed)
    cpu0 = time.process_time()

    def coarse_progress(sub, epsilon, ratio, stage=None):
        if sub.episodes % 500 < base.eval_every_episodes:
            print(f"    {stage} x {stage} ep {sub.episodes} greedy {100 * ratio:.2f}% of its "
                  f"optimum", flush=True)

    seeded, _, _ = curriculum.coarse_stages(model, base, state, episodes=episodes,
                                            progress=coarse_progress)
    seed_plan = dqn.greedy_mission(model, state.q_network, base.encoding, base.shield)
    coarse_cpu = time.process_time() - cpu0
    coarse = {"episodes": state.episodes, "env_steps": state.env_steps}
    print(f"    coarse stages ({coarse_fields}): {state.stages}, "
          f"{coarse_cpu:.1f} CPU s; seed {plan_summary(seed_plan)} "
          f"{100 * seed_plan.ratio_to(optimal.collected_data):.2f}%", flush=True)
    rows = []
    for variant in variants:
        run = copy.deepcopy(state)
        cfg = dataclasses.replace(seeded, **VARIANTS[variant])
        cpu1 = time.process_time()
        seen: dict = {}

        def progress(st, epsilon, ratio, stage=None):
            if ratio >= stop_ratio and "cpu99" not in seen:
                seen["cpu99"] = time.process_time() - cpu1
            if st.episodes % 200 < cfg.eval_every_episodes:
                print(f"    {variant} ep {st.episodes} eps {epsilon:.3f} greedy "
                      f"{100 * ratio:.2f}% best {100 * st.best_ratio:.2f}%", flush=True)

        ratio = dqn.greedy_check(model, cfg, run, optimal.collected_data, run.wall_s)
        reason = "ratio" if ratio >= stop_ratio else curriculum.last_stage(
            model, cfg, run, optimal_data=optimal.collected_data, episodes=episodes,
            stop_ratio=stop_ratio, progress=progress)
        reached = reason == "ratio"
        cpu = time.process_time() - cpu1
        env99 = next((row[1] for row in run.greedy if row[4] >= stop_ratio), None)
        best = run.best_result or {}
        rows.append({
            "file": Path(path).stem, "grid": model.n, "variant": variant, "seed": seed,
            "stopped": reason, "reached": reached, "best_ratio": round(run.best_ratio, 5),
            "episodes_to_target": run.episodes if reached else None,
            "env_steps_to_target": env99 if reached else None,
            "cpu_s_to_target": (round(coarse_cpu + seen.get("cpu99", cpu), 1)
                                if reached else None),
            "episodes": run.episodes, "env_steps": run.env_steps,
            "cpu_s": round(coarse_cpu + cpu, 1), "coarse_cpu_s": round(coarse_cpu, 1),
            "coarse_episodes": coarse["episodes"], "coarse_env_steps": coarse["env_steps"],
            "stages": [list(row) for row in run.stages],
            "seed_plan": dict(plan_summary(seed_plan),
                              ratio=round(seed_plan.ratio_to(optimal.collected_data), 5)),
            "best_plan": {k: best.get(k) for k in ("landed_steps", "steps", "returned")},
            "best_trajectory_head": (best.get("trajectory") or [])[:60:4],
            "seed_trajectory_head": seed_plan.trajectory[:60:4],
            "optimal_trajectory_head": optimal.trajectory[:60:4],
            "optimal_plan": plan_summary(optimal)})
        if done is not None:
            done(rows[-1])
    return rows


def summary(path: str) -> str:
    """The ablation table of a results file: variant x layout, over seeds."""
    rows = [json.loads(line) for line in open(path) if line.strip()]
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["variant"], r["grid"], r["file"]), []).append(r)
    lines = ["| variant | grid | layout | seeds | reached | episodes to target (median / max) "
             "| CPU s to target (median / max) | worst best % | stalled seeds (seed %) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (variant, grid, name), runs in sorted(groups.items()):
        ok = [r for r in runs if r["reached"]]
        eps = [r["episodes_to_target"] for r in ok]
        cpu = [r["cpu_s_to_target"] for r in ok]
        stalled = ", ".join(f"{r['seed']} ({100 * (r['seed_plan'] or {}).get('ratio', 0):.1f})"
                            for r in runs if not r["reached"]) or "-"
        lines.append(f"| {variant} | {grid} | {name} | {len(runs)} | {len(ok)}/{len(runs)} | "
                     + (f"{statistics.median(eps):.0f} / {max(eps)} | "
                        f"{statistics.median(cpu):.0f} / {max(cpu):.0f}" if ok else "- | -")
                     + f" | {100 * min(r['best_ratio'] for r in runs):.2f} | {stalled} |")
    lines += ["", "| layout | seed | variant | seed on the grid | reached | episodes / env steps"
              " / CPU s to target | best % | coarse stages: grid missions -> % "
              "(episodes, CPU s) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["grid"], r["file"], r["seed"], r["variant"])):
        target = (f"{r['episodes_to_target']:,} / {r['env_steps_to_target']:,} / "
                  f"{r['cpu_s_to_target']}" if r["reached"] else "-")
        coarse = "; ".join(f"{row[0]}: {row[1]} -> {100 * row[4]:.1f}" for row in r["stages"]
                           if row[0] != r["grid"])
        lines.append(f"| {r['file']} | {r['seed']} | {r['variant']} | "
                     f"{100 * r['seed_plan']['ratio']:.1f} % | {'yes' if r['reached'] else 'no'} "
                     f"| {target} | {100 * r['best_ratio']:.2f} | {coarse} "
                     f"({r.get('coarse_episodes', '-')}, {r['coarse_cpu_s']}) |")
    by_variant: dict = {}
    for r in rows:
        by_variant.setdefault((r["variant"], r["grid"]), []).append(r)
    for (variant, grid), runs in sorted(by_variant.items()):
        ok = [r for r in runs if r["reached"]]
        worst = max((r["cpu_s_to_target"] for r in ok), default=None)
        lines.append(f"\n{variant} on {grid} x {grid}: {len(ok)}/{len(runs)} reached; worst "
                     f"CPU s to target {worst}; worst best ratio "
                     f"{100 * min(r['best_ratio'] for r in runs):.2f} %")
    return "\n".join(lines)


def _keep(row: dict, out: str) -> None:
    """Append a finished run to ``out`` and print its line."""
    with open(out, "a") as f:
        f.write(json.dumps(row) + "\n")
    print(f"  {row['variant']}: reached {row['reached']} best {100 * row['best_ratio']:.2f}% "
          f"episodes {row['episodes']} cpu {row['cpu_s']} s (coarse {row['coarse_cpu_s']} s) "
          f"seed plan {row['seed_plan']} optimal {row['optimal_plan']}", flush=True)


def main(argv: list[str] | None = None) -> int:
    """Run the listed runs (skipping those already in ``--out``) or print a summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--files", nargs="*", default=[])
    parser.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--episodes", type=int, default=5000,
                        help="episode budget of each run, coarse stages included")
    parser.add_argument("--stop-ratio", type=float, default=0.99)
    parser.add_argument("--out", default="bench/ablation.jsonl")
    parser.add_argument("--summary", metavar="FILE", help="print the table of FILE and exit")
    args = parser.parse_args(argv)
    if args.summary:
        print(summary(args.summary))
        return 0
    done = set()
    if Path(args.out).exists():
        done = {(r["variant"], r["file"], r["grid"], r["seed"])
                for r in map(json.loads, open(args.out)) if r}
    for path in args.files:
        grid = MissionModel(load_scenario(path)).n
        for seed in args.seeds:
            todo = [v for v in args.variants if (v, Path(path).stem, grid, seed) not in done]
            if not todo:
                continue
            print(f"{Path(path).stem} {grid} seed {seed}: {', '.join(todo)}", flush=True)
            one_seed(path, todo, seed, args.episodes, args.stop_ratio,
                     done=lambda row: _keep(row, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
