# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl demo --learn``: missions one after the other, the policy learning over DDS.

``uav_sim_node`` and ``policy_node`` run the nominal scenario, ``channel_node`` the true
world (``--world``) with sampled fading; ``policy_node -p learn:=true`` adapts after each
mission and saves its weights. Once the policy reports it has learned, the demo starts the
next mission through the simulator's ``~/start_mission`` service. Each mission is scored
like ``uav-ls-rl adapt`` (expected rates of the true world on the trajectory flown,
against its optimum), and the final greedy mission is flown in process with the weights
the node saved.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from uav_ls_rl.domains import DEMO_DOMAINS, claim_domain


def run_learning(args, nominal_path: Path) -> int:
    """Fly ``args.missions`` learning missions; print the per-mission share of the optimum."""
    import json

    from uav_ls_rl.adapt import check_compatible
    from uav_ls_rl.policy import POLICY_FILE, QPolicy, resolve_weights
    from uav_ls_rl.scenario import load_scenario, resolve_scenario_path
    from uav_ls_rl.adapt.world import World, fly_mission

    nominal = load_scenario(nominal_path)
    world_path = resolve_scenario_path(args.world or nominal_path).resolve()
    true = load_scenario(world_path)
    check_compatible(nominal, true)
    policy = QPolicy.load(resolve_weights(args.weights), nominal)
    world = World(true)
    save = Path(args.save_weights or Path(tempfile.mkdtemp(prefix="uav_ls_rl_learn_"))
                / POLICY_FILE).resolve()
    claim = None if args.domain_id is not None else claim_domain(DEMO_DOMAINS)
    domain = args.domain_id if claim is None else claim.domain_id
    node_params = {
        "uav_sim_node": {"scenario": nominal_path},
        "channel_node": {"scenario": world_path, "expected": False, "seed": args.seed},
        "policy_node": {"scenario": nominal_path, "weights": Path(policy.path).resolve(),
                        "learn": True, "learn_seed": args.seed + 1, "save_weights": save},
    }
    if not args.json:
        print(f"demo: {nominal.name} flown in {true.name} on ROS_DOMAIN_ID {domain}, "
              f"{args.missions} missions, policy_node learning", flush=True)
    log_dir = Path(tempfile.mkdtemp(prefix="uav_ls_rl_demo_"))
    try:
        from uav_ls_rl.nodes.learning_run import fly_missions
        flown, reports = fly_missions(world, domain, node_params, log_dir, args.missions,
                                      args.timeout, progress=not args.json)
    except BaseException:
        print(f"demo: node logs kept in {log_dir}", file=sys.stderr)
        raise
    shutil.rmtree(log_dir, ignore_errors=True)
    from uav_ls_rl.nodes.mission_report import report_values
    from uav_ls_rl.policy import read_metadata
    saved_missions = (read_metadata(save).get("adapted", {}).get("missions")
                      if save.is_file() else None)
    if saved_missions != args.missions:   # the node kept its rule: no unadapted weights
        print(f"demo: policy_node saved no weights adapted after mission {args.missions} "
              f"(saved: {saved_missions or 'none'}); see its 'NOT ADAPTED' line",
              file=sys.stderr)
    final = fly_mission(world, QPolicy.load(save, nominal).act) if save.is_file() else None
    out = {"scenario": nominal.name, "world": true.name, "seed": args.seed,
           "optimal": world.optimal_data,
           "missions": [{"mission": k + 1, **f.to_json(), "policy_node": r.message,
                         "mission_report": report_values(r)}
                        for k, (f, r) in enumerate(zip(flown, reports))],
           "final": final.to_json() if final is not None else None,
           "final_adapted": saved_missions == args.missions, "weights": str(save)}
    if args.report is not None:
        from uav_ls_rl.commands.run_outputs import write_json_report
        write_json_report(args.report, out)
    if args.json:
        print(json.dumps(out))
    else:
        from uav_ls_rl.commands.optimal import share_of_optimum
        for k, f in enumerate(flown):
            print(f"mission {k + 1}: {f.result.collected_data:.1f} bit/Hz expected, "
                  f"{share_of_optimum(f.ratio, world.optimal_data, 1)}, "
                  f"{'returned' if f.result.returned else 'DID NOT RETURN'}")
        if final is not None:
            print(f"final greedy mission with the saved weights: "
                  f"{share_of_optimum(final.ratio, world.optimal_data, 1)} ({save})")
    returned = all(f.result.returned for f in flown)
    return 0 if returned and saved_missions == args.missions else 1
