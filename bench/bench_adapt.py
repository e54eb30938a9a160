# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of ``uav-ls-rl adapt``: learning a true world the nominal scenario got wrong.

Three (nominal, true) pairs on the paper's 11 x 11 grid and UAV, each built so that the
nominal optimal plan flown in the true world collects 40-60% of the true optimum:
unmapped buildings around the spot the nominal plan rests on, a user cluster moved by
450 m, a different cell-edge SNR. For each pair it trains weights on the nominal scenario
(once, cached in ``--cache``), then runs the adaptation for every method and seed and
prints the per-mission share of the true optimum, the missions needed to pass 90% and 95%
and the final greedy mission.

    python bench/bench_adapt.py                                  # all pairs, model, 3 seeds
    python bench/bench_adapt.py --pairs buildings --methods model dqn live --seeds 0
    python bench/bench_adapt.py --json bench/results_adapt.json --plot-dir docs/img
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import time
from pathlib import Path

import torch
import yaml

from uav_ls_rl.adapt import AdaptConfig, Learner, check_compatible
from uav_ls_rl.cli import main as cli_main
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.policy import QPolicy
from uav_ls_rl.scenario import scenario_from_dict
from uav_ls_rl.world import World, adapt_in_world, fly_mission

_UAV = {"start_m": [0, 0], "final_m": [1000, 1000], "altitude_m": 40, "speed_mps": 12.5,
        "battery_wh": 31, "flight_power_w": 400, "comm_power_w": 40}
_PAPER_USERS = [[800, 100], [900, 200], [700, 0], [1000, 100], [900, 0], [800, 300],
                [1000, 300], [700, 200], [300, 900], [500, 600]]
_CLUSTER_A = [[800, 100], [1000, 300], [900, 200], [700, 200]]
_CLUSTER_B = [[200, 800], [100, 1000], [300, 900], [200, 600], [0, 700]]


def _scenario(name, snr_db, users, spots, obstacles=()):
    return {"name": name, "grid": {"size_m": 1000, "cell_m": 100}, "uav": dict(_UAV),
            "channel": {"cell_edge_snr_db": snr_db}, "users_m": users,
            "landing_spots_m": spots, "obstacles": list(obstacles)}


def _world(nominal, name, **changes):
    out = copy.deepcopy(nominal)
    out["name"] = name
    for key, value in changes.items():
        if key == "cell_edge_snr_db":
            out["channel"][key] = value
        else:
            out[key] = value
    return out


_BUILDINGS = _scenario("spots3_20db", 20, _PAPER_USERS, [[600, 600], [100, 700], [700, 300]])
_CLUSTERS = _scenario("clusters2_m10db", -10, _CLUSTER_A + _CLUSTER_B, [])
_SNR = _scenario("spot_west_10db", 10, _PAPER_USERS, [[0, 500]])

#: name -> (nominal, true): the nominal plan collects 40-60% of the true optimum.
PAIRS = {
    "buildings": (_BUILDINGS, _world(
        _BUILDINGS, "spots3_20db_unmapped_buildings",
        obstacles=[{"x_m": [620, 700], "y_m": [480, 580], "height_m": 200},
                   {"x_m": [620, 680], "y_m": [640, 700], "height_m": 100}])),
    "moved_cluster": (_CLUSTERS, _world(
        _CLUSTERS, "clusters2_m10db_moved",
        users_m=_CLUSTER_A + [[x, y - 450] for x, y in _CLUSTER_B])),
    "snr": (_SNR, _world(_SNR, "spot_west_m18db", cell_edge_snr_db=-18)),
}


def nominal_weights(name: str, nominal: dict, cache: Path) -> Path:
    """Weights trained on the nominal scenario (the trainer, stopped at 99%), cached."""
    folder = cache / name
    if not (folder / "policy.pt").is_file():
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "nominal.yaml").write_text(yaml.safe_dump(nominal))
        code = cli_main(["train", "--scenario", str(folder / "nominal.yaml"), "--out",
                         str(folder), "--episodes", "6000", "--stop-ratio", "0.99",
                         "--seed", "0", "--no-progress"])
        if code != 0:
            sys.exit(f"training nominal weights for {name} failed")
    return folder / "policy.pt"


def first_mission_at(ratios, level: float):
    """1-based mission from which every later mission is at least ``level`` (None if never)."""
    for k in range(len(ratios)):
        if all(r >= level for r in ratios[k:]):
            return k + 1
    return None


def run_one(pair: str, method: str, seed: int, missions: int, weights: Path,
            beta: float | None = None) -> dict:
    """One adaptation run, scored like ``uav-ls-rl adapt --json``."""
    nominal_dict, true_dict = PAIRS[pair]
    nominal, true = scenario_from_dict(nominal_dict), scenario_from_dict(true_dict)
    check_compatible(nominal, true)
    policy = QPolicy.load(weights, nominal)
    world = World(true, seed=seed)
    cfg = AdaptConfig(method=method, seed=seed + 1)
    if beta is not None:
        cfg = dataclasses.replace(cfg, beta=beta)
    learner = Learner(nominal, policy.network, policy.metadata, cfg)
    start = time.perf_counter()
    flown, final = adapt_in_world(learner, world, missions)
    wall = time.perf_counter() - start
    _, plan = optimal_mission(MissionModel(nominal))
    ratios = [f.ratio for f in flown]
    return {"pair": pair, "method": method, "beta": cfg.beta, "seed": seed, "ratios": ratios,
            "returned_all": all(f.result.returned for f in flown),
            "nominal_plan_ratio": fly_mission(world, plan.best_action).ratio,
            "final_ratio": final.ratio, "final_returned": final.result.returned,
            "missions_to_90": first_mission_at(ratios, 0.90),
            "missions_to_95": first_mission_at(ratios, 0.95),
            "wall_s": round(wall, 1), "log": learner.log}


def plot_curves(runs: list[dict], folder: Path) -> None:
    """One PNG per pair: every run's per-mission share of the true optimum."""
    from uav_ls_rl.plots import plot_adaptation
    for pair in dict.fromkeys(r["pair"] for r in runs):
        chosen = [r for r in runs if r["pair"] == pair]
        curves = {(f"{r['method']}, seed {r['seed']}" if r["method"] == "live" else
                   f"{r['method']} (beta {r['beta']:g}), seed {r['seed']}"): r["ratios"]
                  for r in chosen}
        plot_adaptation(curves, chosen[0]["nominal_plan_ratio"], folder / f"adapt_{pair}.png",
                        title=f"{pair}: share of the true optimum per mission")


def main() -> int:
    """Run the selected pairs, methods and seeds; print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", nargs="+", default=list(PAIRS), choices=list(PAIRS))
    parser.add_argument("--methods", nargs="+", default=["model"],
                        choices=("model", "dqn", "live"))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--missions", type=int, default=20)
    parser.add_argument("--beta", type=float, help="optimism of the model-based methods")
    parser.add_argument("--cache", type=Path, default=Path("runs/bench_adapt"))
    parser.add_argument("--json", type=Path, help="write every run here")
    parser.add_argument("--plot-dir", type=Path, help="write one curve PNG per pair here")
    parser.add_argument("--plot-from", type=Path, nargs="+", metavar="JSON",
                        help="only draw the seed-0 curves of earlier --json files")
    parser.add_argument("--write-pairs", type=Path,
                        help="only write the pairs as NAME_nominal.yaml / NAME_true.yaml here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.write_pairs:
        args.write_pairs.mkdir(parents=True, exist_ok=True)
        for name, (nominal, true) in PAIRS.items():
            (args.write_pairs / f"{name}_nominal.yaml").write_text(yaml.safe_dump(nominal))
            (args.write_pairs / f"{name}_true.yaml").write_text(yaml.safe_dump(true))
        return 0
    if args.plot_from:
        runs = [r for f in args.plot_from for r in json.loads(f.read_text()) if r["seed"] == 0]
        plot_curves(runs, args.plot_dir or Path("."))
        return 0
    runs = []
    print("| pair | method | seed | nominal plan | missions 1-5 | mission 20 | min over "
          "missions | to 90% | to 95% | final greedy | all returned | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for pair in args.pairs:
        weights = nominal_weights(pair, PAIRS[pair][0], args.cache)
        for method in args.methods:
            for seed in args.seeds:
                run = run_one(pair, method, seed, args.missions, weights, args.beta)
                runs.append(run)
                r = run["ratios"]
                print(f"| {pair} | {method} | {seed} | {100 * run['nominal_plan_ratio']:.1f}% | "
                      f"{' '.join(f'{100 * x:.0f}' for x in r[:5])} | {100 * r[-1]:.1f}% | "
                      f"{100 * min(r):.1f}% | {run['missions_to_90']} | "
                      f"{run['missions_to_95']} | {100 * run['final_ratio']:.1f}% | "
                      f"{run['returned_all'] and run['final_returned']} | {run['wall_s']} |",
                      flush=True)
    if args.json:
        args.json.write_text(json.dumps(runs, indent=1))
    if args.plot_dir:
        plot_curves(runs, args.plot_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
