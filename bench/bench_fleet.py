# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The fleet learner against the planner and its bound, on fleets of two on 11 x 11 grids.

For each layout (default: the three in ``bench/fleets/``): the prioritised planner's mission
and the Lagrangian upper bound (``uav_ls_rl.fleet_priority``), the exact joint optimum where
it fits its limit, then a fleet Q-network trained from scratch (``uav_ls_rl.fleet_learn``)
until its greedy mission reaches ``--stop-ratio`` of the planner's figure or the time limit;
prints a markdown table (docs/fleet.md). ``--out DIR`` also writes each layout's fleet
weights and the plot of its greedy mission.

    python bench/bench_fleet.py --time-limit 300
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from uav_ls_rl import limits
from uav_ls_rl.fleet import FleetModel
from uav_ls_rl.fleet_learn import (FLEET_DEFAULT, FleetPolicy, new_fleet_state,
                                   save_fleet_policy, train_fleet)
from uav_ls_rl.fleet_planner import joint_plan_states, optimal_fleet_mission
from uav_ls_rl.fleet_priority import plan_fleet
from uav_ls_rl.scenario import load_fleet

LAYOUTS = Path(__file__).resolve().parent / "fleets"


def run_one(path: Path, time_limit_s: float, stop_ratio: float, seed: int,
            out: Path | None) -> dict:
    """Plan, bound, (solve,) train and fly one layout; the row of the table."""
    fleet = load_fleet(path)
    model = FleetModel(fleet)
    start = time.perf_counter()
    planned = plan_fleet(model)
    plan_s = time.perf_counter() - start
    exact = None
    if fleet.size == 2 and joint_plan_states(model) <= limits.MAX_FLEET_PLAN_STATES:
        exact = optimal_fleet_mission(model)[0].collected_data
    planner = planned.result.collected_data
    state = new_fleet_state(model, FLEET_DEFAULT, seed)
    reason = train_fleet(model, FLEET_DEFAULT, state, reference_data=planner,
                         reference=planned.result,
                         time_limit_s=time_limit_s, stop_ratio=stop_ratio,
                         progress=lambda st, eps, ratio: print(
                             f"  {fleet.name}: {st.episodes} missions, {st.wall_s:.0f} s, "
                             f"eps {eps:.3f}, greedy {100 * ratio:.1f}% of the planner, best "
                             f"{100 * st.best_ratio:.1f}%", flush=True))
    network = state.q_network
    network.load_state_dict(state.best_state)
    policy = FleetPolicy(network, model, {})
    result = policy.mission()
    if out is not None:
        from uav_ls_rl.plots import plot_fleet_mission
        out.mkdir(parents=True, exist_ok=True)
        save_fleet_policy(out / f"{fleet.name}.pt", network, fleet, FLEET_DEFAULT,
                          {"seed": seed, "episodes": state.episodes, "wall_s": state.wall_s})
        plot_fleet_mission(model.models, result, out / f"{fleet.name}.png",
                           title=f"{fleet.name}: learned fleet policy, "
                                 f"{100 * result.ratio_to(planner):.1f}% of the planner")
    return {"name": fleet.name, "exact": exact, "planner": planner,
            "bound": planned.upper_bound, "gap": planned.gap, "plan_s": plan_s,
            "learned": result.collected_data, "returned": result.returned,
            "ratio": result.ratio_to(planner), "episodes": state.episodes,
            "train_s": state.wall_s, "stopped": reason}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("layouts", nargs="*", type=Path,
                        default=sorted(LAYOUTS.glob("*.yaml")), help="fleet scenario files")
    parser.add_argument("--time-limit", type=float, default=300.0,
                        help="training seconds per layout (default %(default)g)")
    parser.add_argument("--stop-ratio", type=float, default=0.99,
                        help="stop once the greedy mission reaches this share of the planner")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="write weights and plots here")
    args = parser.parse_args()
    rows = [run_one(path, args.time_limit, args.stop_ratio, args.seed, args.out)
            for path in args.layouts]
    print("| layout | exact optimum | planner | upper bound | gap planner-bound | learned "
          "(greedy) | learned / planner | every UAV returned | missions | training |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        exact = f"{r['exact']:,.1f}" if r["exact"] is not None else "beyond the limit"
        print(f"| {r['name']} | {exact} | {r['planner']:,.1f} | {r['bound']:,.1f} | "
              f"{100 * r['gap']:.2f} % | {r['learned']:,.1f} | {100 * r['ratio']:.2f} % | "
              f"{'yes' if r['returned'] else 'NO'} | {r['episodes']:,} | "
              f"{r['train_s']:.0f} s ({r['stopped']}) |")


if __name__ == "__main__":
    main()
