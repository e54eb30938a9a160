# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of ``uav-ls-rl adapt``: learning a true world the nominal scenario got wrong.

Pairs (nominal, true) on the paper's 11 x 11 grid and UAV: by default 12 drawn at random
from a family (:func:`draw_family`: clusters moved, users added or removed, unmapped
buildings, SNR shifts, a landing spot's link blocked; seeded, none hand-made), plus any
named pairs of :data:`PAIRS` (``--pairs``). For each pair it trains weights on the nominal
scenario with ``uav-ls-rl train`` (once, cached in ``--cache``), then adapts for every
method and seed and prints one row per run: the nominal plan and the nominal weights'
mission in the true world, mission 1 without and with in-mission re-planning, the first
mission at 95%, every mission, the final kept network, its difference to the last mission and its
check against the plan it was fitted to.

    python bench/bench_adapt.py                                  # 12 drawn pairs, 3 seeds
    python bench/bench_adapt.py --family 0 --pairs buildings --methods model live --seeds 0
    python bench/bench_adapt.py --family 12 --family-pick 1 2 3 --json runs.jsonl
    python bench/bench_adapt.py --family 24 --family-pick 13 14 15 --first-mission-only
    python bench/bench_adapt.py --family 24 --family-pick 16 23 --seeds 0 --diagnose 40
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from uav_ls_rl.adapt import (AdaptConfig, InMissionSurprise, RateBelief, check_compatible,
                             make_learner, model_with_rates)
from uav_ls_rl.cli import main as cli_main
from uav_ls_rl.dqn import DEFAULT, new_state
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission, solve
from uav_ls_rl.policy import QPolicy
from uav_ls_rl.scenario import scenario_from_dict
from uav_ls_rl.adapt.world import World, adapt_in_world, fly_mission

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


#: The pair of a two-cluster, two-spot world at -10 dB (15 users) whose upper-left cluster
#: moved 450 m: its trained weights resist a warm-started fit.
_A8 = [[800, 100], [900, 200], [700, 100], [1000, 100], [900, 0], [800, 300], [1000, 300],
       [700, 200]]
_B7 = [[200, 800], [100, 1000], [300, 900], [200, 600], [0, 700], [100, 800], [300, 700]]
_TWO_SPOTS = _scenario("clusters2_spots2_m10db", -10, _A8 + _B7, [[700, 300], [300, 700]])
PAIRS["moved_cluster_spots"] = (_TWO_SPOTS, _world(
    _TWO_SPOTS, "clusters2_spots2_m10db_moved", users_m=_A8 + [[x, y - 450] for x, y in _B7]))

#: Kinds of difference between the nominal scenario and the true world in the family.
CHANGES = ("moved", "added", "removed", "buildings", "snr", "spot_blocked")


def _cluster(rng, size: int) -> list[list[int]]:
    """``size`` users within 200 m of a random centre, on a 50 m raster, inside the area."""
    centre = rng.integers(1, 10, size=2) * 100
    users = centre + rng.integers(-4, 5, size=(size, 2)) * 50
    return np.clip(users, 0, 1000).tolist()


def _building(centre, rng) -> dict:
    half = int(rng.integers(3, 6)) * 10
    x, y = int(centre[0]), int(centre[1])
    return {"x_m": [max(x - half, -50), min(x + half, 1050)],
            "y_m": [max(y - half, -50), min(y + half, 1050)],
            "height_m": int(rng.integers(10, 21)) * 10}


def draw_pair(rng: np.random.Generator, index: int, change: str) -> tuple[str, dict, dict]:
    """One (nominal, true) pair of the family, drawn with ``rng`` (no pair is hand-made).

    Nominal: the paper's grid and UAV, two user clusters of 3-8 users, 0-3 landing spots on
    grid points, a cell-edge SNR of -10, 0, 10 or 20 dB. True world: the ``change`` of
    :data:`CHANGES`, drawn at random: a cluster moved 300-500 m; 4-8 users added in a new
    cluster; a cluster removed; 1-2 unmapped buildings by a cluster; the SNR shifted by
    6-15 dB either way; the landing spot the nominal plan rests on blocked by an unmapped
    building beside it (its link shadowed: the spot stays, its rates collapse).
    """
    clusters = [_cluster(rng, int(rng.integers(3, 9))) for _ in range(2)]
    spots = [(rng.integers(0, 11, size=2) * 100).tolist()
             for _ in range(int(rng.integers(0, 4)))]
    spots = [list(s) for s in dict.fromkeys(map(tuple, spots))
             if list(s) not in ([0, 0], [1000, 1000])]
    snr = int(rng.choice([-10, 0, 10, 20]))
    if change == "spot_blocked" and not spots:
        spots = [(rng.integers(1, 10, size=2) * 100).tolist()]
    name = f"family{index:02d}_{change}"
    nominal = _scenario(f"{name}_nominal", snr, clusters[0] + clusters[1], spots)
    true = copy.deepcopy(nominal)
    true["name"] = f"{name}_true"
    which = int(rng.integers(2))
    if change == "moved":
        angle = rng.uniform(0, 2 * np.pi)
        shift = rng.uniform(300, 500) * np.array([np.cos(angle), np.sin(angle)])
        moved = np.clip(np.array(clusters[which]) + shift, 0, 1000).round(-1).tolist()
        true["users_m"] = clusters[1 - which] + moved
    elif change == "added":
        true["users_m"] = nominal["users_m"] + _cluster(rng, int(rng.integers(4, 9)))
    elif change == "removed":
        true["users_m"] = clusters[1 - which]
    elif change == "buildings":
        centre = np.array(clusters[which]).mean(axis=0)
        true["obstacles"] = [_building(centre + rng.integers(-2, 3, size=2) * 50, rng)
                             for _ in range(int(rng.integers(1, 3)))]
    elif change == "snr":
        shift = int(rng.integers(6, 16)) * (1 if rng.random() < 0.5 else -1)
        true["channel"]["cell_edge_snr_db"] = snr + shift
    else:
        model = MissionModel(scenario_from_dict(nominal))
        result, _ = optimal_mission(model)
        rested = [p for p, landed in zip(result.trajectory[1:], result.landed) if landed]
        spot = np.array(rested[0] if rested else spots[0], dtype=float)
        users = np.array(nominal["users_m"], dtype=float)
        towards = users.mean(axis=0) - spot
        towards = towards / max(np.linalg.norm(towards), 1.0)
        true["obstacles"] = [_building(spot + 60 * towards, rng)]
        true["obstacles"][0]["height_m"] = 200
    return name, nominal, true


def draw_family(count: int, seed: int, max_nominal_ratio: float = 0.97) -> dict:
    """``count`` pairs, the kinds of change in turn, each drawn at random.

    A pair whose nominal plan already collects ``max_nominal_ratio`` of the true optimum
    (nothing to learn) is drawn again.
    """
    rng = np.random.default_rng(seed)
    pairs = {}
    while len(pairs) < count:
        change = CHANGES[len(pairs) % len(CHANGES)]
        name, nominal, true = draw_pair(rng, len(pairs) + 1, change)
        _, plan = optimal_mission(MissionModel(scenario_from_dict(nominal)))
        world = World(scenario_from_dict(true))
        if fly_mission(world, plan.best_action).ratio < max_nominal_ratio:
            pairs[name] = (nominal, true)
    return pairs


def nominal_weights(name: str, nominal: dict, cache: Path, time_limit_s: float = 600.0) -> Path:
    """Weights trained on the nominal scenario (the trainer, stopped at 99%), cached."""
    folder = cache / name
    if not (folder / "policy.pt").is_file():
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "nominal.yaml").write_text(yaml.safe_dump(nominal))
        code = cli_main(["train", "--scenario", str(folder / "nominal.yaml"), "--out",
                         str(folder), "--episodes", "6000", "--time-limit", str(time_limit_s),
                         "--stop-ratio", "0.99", "--seed", "0", "--no-progress"])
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
            beta: float | None = None, replan: bool = True,
            dicts: tuple[dict, dict] | None = None, rule: dict | None = None) -> dict:
    """One adaptation run, scored like ``uav-ls-rl adapt --json``.

    ``dicts``: the (nominal, true) scenario dictionaries (default: ``PAIRS[pair]``);
    ``rule``: :class:`AdaptConfig` fields other than their defaults.
    """
    nominal_dict, true_dict = dicts if dicts is not None else PAIRS[pair]
    nominal, true = scenario_from_dict(nominal_dict), scenario_from_dict(true_dict)
    check_compatible(nominal, true)
    policy = QPolicy.load(weights, nominal)
    world = World(true, seed=seed)
    cfg = AdaptConfig(**{**(rule or {}), "method": method, "seed": seed + 1,
                         "replan_in_mission": replan})
    if beta is not None:
        cfg = dataclasses.replace(cfg, beta=beta)
    alone = make_learner(nominal, policy.network, policy.metadata,
                         dataclasses.replace(cfg, replan_in_mission=False))
    mission1_no_replan = fly_mission(World(true, seed=seed), alone.policy(), alone.observe)
    learner = make_learner(nominal, policy.network, policy.metadata, cfg)
    start = time.perf_counter()
    flown, final = adapt_in_world(learner, world, missions)
    wall = time.perf_counter() - start
    _, plan = optimal_mission(MissionModel(nominal))
    ratios = [f.ratio for f in flown]
    check = learner.kept_check
    return {"pair": pair, "method": method, "beta": cfg.beta, "seed": seed, "ratios": ratios,
            "replan": replan, "returned_all": all(f.result.returned for f in flown),
            "nominal_plan_ratio": fly_mission(world, plan.best_action).ratio,
            "nominal_weights_ratio": fly_mission(world, policy.act).ratio,
            "mission1_no_replan_ratio": mission1_no_replan.ratio,
            "final_ratio": final.ratio, "final_returned": final.result.returned,
            "kept": check.to_json() if check is not None else None,
            "missions_to_90": first_mission_at(ratios, 0.90),
            "missions_to_95": first_mission_at(ratios, 0.95),
            "replans_mission_1": learner.log[0].get("replans", 0),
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


def _row(run: dict) -> str:
    r, kept = run["ratios"], run["kept"] or {}
    first = next((k + 1 for k, x in enumerate(r) if x >= 0.95), None)
    stages = " ".join(f"{st['stage']} {st['steps']}" for st in kept.get("stages", [])[1:])
    return (f"| {run['pair']} | {run['seed']} | {100 * run['nominal_plan_ratio']:.1f}% | "
            f"{100 * run['nominal_weights_ratio']:.1f}% | "
            f"{100 * run['mission1_no_replan_ratio']:.1f}% | {100 * r[0]:.1f}% | {first} | "
            f"{' '.join(f'{100 * x:.0f}' for x in r)} | {100 * run['final_ratio']:.1f}% | "
            f"{100 * (run['final_ratio'] - r[-1]):+.1f} | "
            f"{100 * kept.get('share_of_plan', 0):.1f}% ({stages or 'as it was'}) | "
            f"{'yes' if kept.get('within_tolerance') else 'NO'} | {run['wall_s']} |")


def main() -> int:
    """Run the selected pairs, methods and seeds; print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", nargs="*", default=[], choices=list(PAIRS))
    parser.add_argument("--family", type=int, default=12, metavar="N",
                        help="pairs drawn at random from the family (0: none)")
    parser.add_argument("--family-seed", type=int, default=2026)
    parser.add_argument("--family-pick", type=int, nargs="+", metavar="I",
                        help="run only these pairs of the family (1-based), e.g. to split "
                             "the bench over processes")
    parser.add_argument("--methods", nargs="+", default=["model"],
                        choices=("model", "dqn", "live"))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--missions", type=int, default=10)
    parser.add_argument("--no-replan", action="store_true",
                        help="no in-mission re-planning (between missions only)")
    parser.add_argument("--beta", type=float, help="optimism of the model-based methods")
    parser.add_argument("--first-mission-only", action="store_true",
                        help="only mission 1 with and without in-mission re-planning against "
                             "the nominal plan (no weights trained: mission 1 flies the plan)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="an AdaptConfig field other than its default, e.g. "
                             "probe_in_mission=false or point_sd=0.5 (repeatable)")
    parser.add_argument("--diagnose", type=int, metavar="STEPS",
                        help="only the nominal route's first contradiction and the upper "
                             "bound of an immediate re-plan after each of its first STEPS "
                             "steps (first seed)")
    parser.add_argument("--train-time", type=float, default=60.0,
                        help="seconds of training for each nominal weights")
    parser.add_argument("--cache", type=Path, default=Path("runs/bench_adapt"))
    parser.add_argument("--json", type=Path, help="append every run here, one JSON a line")
    parser.add_argument("--plot-dir", type=Path, help="write one curve PNG per pair here")
    parser.add_argument("--write-pairs", type=Path,
                        help="only write the pairs as NAME_nominal.yaml / NAME_true.yaml here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    pairs = {name: PAIRS[name] for name in args.pairs}
    family = list(draw_family(args.family, args.family_seed).items()) if args.family else []
    pairs.update(family if not args.family_pick else
                 [family[i - 1] for i in args.family_pick if 1 <= i <= len(family)])
    if args.write_pairs:
        args.write_pairs.mkdir(parents=True, exist_ok=True)
        if not args.pairs:   # every named pair with the family
            pairs = {**PAIRS, **pairs}
        for name, (nominal, true) in pairs.items():
            (args.write_pairs / f"{name}_nominal.yaml").write_text(yaml.safe_dump(nominal))
            (args.write_pairs / f"{name}_true.yaml").write_text(yaml.safe_dump(true))
        return 0
    rule = {}
    fields = {f.name for f in dataclasses.fields(AdaptConfig)}
    for item in args.set:
        key, _, value = item.partition("=")
        if key not in fields or not value:
            parser.error(f"--set {item}: expected FIELD=VALUE with an AdaptConfig field")
        rule[key] = yaml.safe_load(value)
    if args.diagnose:
        return diagnose(pairs, args.seeds[0], args.diagnose, rule)
    if args.first_mission_only:
        return first_missions(pairs, args.seeds, rule=rule)
    runs = []
    print("| pair | seed | nominal plan | nominal weights | mission 1 without re-planning | "
          "mission 1 | first mission >= 95% | missions | final kept network | kept - last "
          "mission | kept network's share of the plan (fit stages, steps) | within 1% | "
          "wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for pair, (nominal, true) in pairs.items():
        weights = nominal_weights(pair, nominal, args.cache, args.train_time)
        for method in args.methods:
            for seed in args.seeds:
                run = run_one(pair, method, seed, args.missions, weights, args.beta,
                              replan=not args.no_replan, dicts=(nominal, true), rule=rule)
                runs.append(run)
                print(_row(run), flush=True)
                if args.json:
                    with args.json.open("a") as sink:
                        sink.write(json.dumps(run) + "\n")
    print(summary(runs))
    if args.plot_dir:
        plot_curves(runs, args.plot_dir)
    return 0


def first_missions(pairs: dict, seeds: list[int], rule: dict | None = None) -> int:
    """Mission 1 only, per pair and seed: the plan of the prior, re-planned or not.

    ``rule``: :class:`AdaptConfig` fields other than their defaults.
    """
    print("| pair | nominal plan | mission 1 without re-planning | mission 1 with re-planning "
          "(per seed) | re-plans (per seed) |")
    print("|---|---|---|---|---|")
    runs = []
    for pair, (nominal_dict, true_dict) in pairs.items():
        nominal, true = scenario_from_dict(nominal_dict), scenario_from_dict(true_dict)
        model = MissionModel(nominal)
        network = new_state(model, DEFAULT, 0).q_network     # unused: mission 1 flies the plan
        _, plan = optimal_mission(model)
        plan_ratio = fly_mission(World(true), plan.best_action).ratio
        flown = {}
        for replan in (False, True):
            for seed in seeds:
                learner = make_learner(nominal, network, {"encoding": "onehot"},
                                       AdaptConfig(**{**(rule or {}), "seed": seed + 1,
                                                      "replan_in_mission": replan}))
                mission = fly_mission(World(true, seed=seed), learner.policy(), learner.observe)
                flown[replan, seed] = (mission.ratio, learner.end_mission()["replans"])
        runs += [{"pair": pair, "ratios": [flown[True, s][0]], "nominal_plan_ratio": plan_ratio}
                 for s in seeds]
        print(f"| {pair} | {100 * plan_ratio:.1f}% | "
              f"{' / '.join(f'{100 * flown[False, s][0]:.1f}' for s in seeds)}% | "
              f"{' / '.join(f'{100 * flown[True, s][0]:.1f}' for s in seeds)}% | "
              f"{' / '.join(str(flown[True, s][1]) for s in seeds)} |", flush=True)
    print(summary(runs))
    return 0


def _fly_rest(model: MissionModel, plan, point: int, spent: int) -> float:
    """Expected data (``model``'s rates) of flying ``plan`` from ``(point, spent)`` to the end."""
    total = 0.0
    while not model.energy.exhausted(spent):
        mask = model.shield_mask(point, spent)
        action = plan.best_action(point, spent)
        action = action if mask[action] else int(np.argmax(mask))
        nxt, nxt_spent, _, _ = model.step(point, spent, action)
        point, spent = int(nxt), int(nxt_spent)
        total += float(model.collected(point))
    return total


def diagnose(pairs: dict, seed: int, steps: int, rule: dict | None = None) -> int:
    """Where mission 1 could re-plan: the nominal route's first contradiction and upper bounds.

    Flies the nominal plan in the true world (fading seed ``seed``) and, after each of its
    first ``steps`` steps, feeds the measurements so far to a fresh belief and scores an
    immediate re-plan there (then flown to the end without further re-plans) on the mean
    map and on the cautious map of the in-mission rule, against the true world's best from
    the same state (the oracle: what any re-plan there could reach at most).
    """
    print("| pair | nominal plan | first contradiction (step, point, z) | re-plan there "
          "(mean / cautious) | best immediate re-plan, mean map (step) | best, cautious map "
          "(step) | oracle from the first contradiction | last step the oracle beats the "
          "nominal plan by 0.5 points |")
    print("|---|---|---|---|---|---|---|---|")
    cfg = AdaptConfig(seed=seed + 1, **(rule or {}))
    for pair, (nominal_dict, true_dict) in pairs.items():
        model = MissionModel(scenario_from_dict(nominal_dict))
        world = World(scenario_from_dict(true_dict), seed=seed)
        truth, optimum = world.model, world.optimal_data
        nominal_plan, true_plan = solve(model), solve(world.model)
        flown: list[tuple] = []
        base = fly_mission(world, nominal_plan.best_action,
                           lambda *step: flown.append(step)).ratio
        belief = RateBelief(model, cfg)
        surprise = InMissionSurprise(belief, model.rates.expected_sum_rate,
                                     dataclasses.replace(cfg, replan_gap_steps=0))
        collected, first, at_first, oracle_first, last_open = 0.0, None, None, None, None
        best = {"mean": (0.0, 0), "cautious": (0.0, 0)}
        for t, (_, _, _, point, spent, rate) in enumerate(flown[:steps], 1):
            belief.add(np.array([point]), np.array([rate]))
            collected += float(truth.collected(point))
            contradicted = surprise.add(point, rate, t)
            maps = {"mean": belief.rate_map(),
                    "cautious": belief.cautious_map(cfg.replan_caution)[0]}
            shares = {name: (collected + _fly_rest(truth, solve(model_with_rates(model, m)),
                                                   point, spent)) / optimum
                      for name, m in maps.items()}
            oracle = (collected + _fly_rest(truth, true_plan, point, spent)) / optimum
            if oracle > base + 0.005:
                last_open = t
            for name, share in shares.items():
                if share > best[name][0] + 1e-9:
                    best[name] = (share, t)
            if contradicted and first is None:
                n = surprise.count[point]
                z = (np.log(surprise.total[point] / n / model.rates.expected_sum_rate[point])
                     / np.sqrt((belief.log_var_prior[point] if n == 1 else
                                belief.cv2_prior[point] / n) + belief.nugget))
                first = f"{t}, ({model.grid_ix[point]}, {model.grid_iy[point]}), {z:+.1f}"
                at_first, oracle_first = shares, oracle
        print(f"| {pair} | {100 * base:.1f}% | {first or 'none'} | "
              + (f"{100 * at_first['mean']:.1f} / {100 * at_first['cautious']:.1f}%"
                 if at_first else "-")
              + f" | {100 * best['mean'][0]:.1f}% ({best['mean'][1]}) | "
              f"{100 * best['cautious'][0]:.1f}% ({best['cautious'][1]}) | "
              + (f"{100 * oracle_first:.1f}%" if oracle_first is not None else "-")
              + f" | {last_open or 'none'} |", flush=True)
    return 0


def summary(runs: list[dict]) -> str:
    """Pairs on which mission 1 (mean of the seeds) beats the nominal plan, and the mean gain."""
    gains = []
    for pair in dict.fromkeys(r["pair"] for r in runs):
        chosen = [r for r in runs if r["pair"] == pair]
        gains.append(np.mean([r["ratios"][0] - r["nominal_plan_ratio"] for r in chosen]))
    if not gains:
        return "no runs"
    wins = sum(g > 1e-4 for g in gains)
    return (f"mission 1 beats the nominal plan on {wins} of {len(gains)} pairs (by more than "
            f"0.01 points); mean gain {100 * np.mean(gains):+.1f} points")


if __name__ == "__main__":
    sys.exit(main())
