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

import random
import shutil
import sys
import tempfile
import time
from pathlib import Path

from uav_ls_rl.errors import UserError


def run_learning(args, nominal_path: Path) -> int:
    """Fly ``args.missions`` learning missions; print the per-mission share of the optimum."""
    import json

    from uav_ls_rl.adapt import check_compatible
    from uav_ls_rl.commands.demo import DEMO_DOMAINS
    from uav_ls_rl.policy import QPolicy
    from uav_ls_rl.scenario import load_scenario, resolve_scenario_path
    from uav_ls_rl.world import World, fly_mission

    if args.missions < 1:
        raise UserError(f"--missions must be at least 1, got {args.missions}")
    nominal = load_scenario(nominal_path)
    world_path = resolve_scenario_path(args.world or nominal_path).resolve()
    true = load_scenario(world_path)
    check_compatible(nominal, true)
    weights = args.weights
    if weights is not None and Path(weights).is_dir():
        weights = Path(weights) / "policy.pt"
    policy = QPolicy.load(weights, nominal)
    world = World(true)
    save = Path(args.save_weights or Path(tempfile.mkdtemp(prefix="uav_ls_rl_learn_"))
                / "policy.pt").resolve()
    domain = args.domain_id if args.domain_id is not None else random.choice(DEMO_DOMAINS)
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
        flown, policy_lines = _fly_missions(args, world, domain, node_params, log_dir)
    except BaseException:
        print(f"demo: node logs kept in {log_dir}", file=sys.stderr)
        raise
    shutil.rmtree(log_dir, ignore_errors=True)
    final = fly_mission(world, QPolicy.load(save, nominal).act)
    out = {"scenario": nominal.name, "world": true.name, "seed": args.seed,
           "optimal": world.optimal_data,
           "missions": [{"mission": k + 1, **f.to_json(), "policy_node": line}
                        for k, (f, line) in enumerate(zip(flown, policy_lines))],
           "final": final.to_json(), "weights": str(save)}
    if args.json:
        print(json.dumps(out))
    else:
        for k, f in enumerate(flown):
            print(f"mission {k + 1}: {f.result.collected_data:.1f} bit/Hz expected, "
                  f"{100 * f.ratio:.1f}% of the optimum, "
                  f"{'returned' if f.result.returned else 'DID NOT RETURN'}")
        print(f"final greedy mission with the saved weights: {100 * final.ratio:.1f}% of the "
              f"optimum {world.optimal_data:.1f} bit/Hz ({save})")
    return 0 if all(f.result.returned for f in flown) else 1


def _policy_lines(group, text: str) -> list[str]:
    """The policy node's log lines that contain ``text``, what follows it."""
    for node in group.nodes:
        if node.name == "policy_node":
            return [line.split(text, 1)[1].strip() for line in node.output().splitlines()
                    if text in line]
    return []


def _fly_missions(args, world, domain, node_params, log_dir):
    """Start the nodes, fly the missions, start each next one once the policy has learned."""
    from std_srvs.srv import Trigger

    from uav_ls_rl.mission import MissionResult
    from uav_ls_rl.nodes.harness import (FOLLOWED_TOPICS, NodeFailed, NodeGroup, Observing,
                                         start_mission, wait_until)
    from uav_ls_rl.nodes.messages import grid_point
    from uav_ls_rl.world import Flown

    model = world.model
    flown, policy_lines = [], []
    with Observing(domain, model, topics=FOLLOWED_TOPICS) as (observer, _):
        client = observer.create_client(Trigger, "/uav_sim_node/start_mission")
        with NodeGroup(domain, log_dir) as group:
            deadline = time.monotonic() + args.timeout
            start_mission(group, observer, node_params, deadline)
            first = 0
            for k in range(1, args.missions + 1):
                wait_until(group, deadline, f"mission {k} did not end and get learned from",
                           lambda: observer.done and len(observer.states) > first
                           and len(_policy_lines(group, "adapted after mission")) >= k)
                states = [s for _, s in observer.states[first:]]
                points = [grid_point(model, s.x_m, s.y_m) for s in states]
                data = float(sum(model.collected(p) for p in points[1:]))
                result = MissionResult(data, [[s.x_m, s.y_m] for s in states], [],
                                       [s.landed for s in states[1:]],
                                       points[-1] == model.final)
                flown.append(Flown(result, world.ratio(result)))
                policy_lines.append(_policy_lines(group, "mission done:")[k - 1])
                if not args.json:
                    print(f"  mission {k}: {100 * flown[-1].ratio:.1f}% of the optimum",
                          flush=True)
                if k == args.missions:
                    break
                first = len(observer.states)
                if not client.wait_for_service(timeout_sec=10.0):
                    raise NodeFailed("uav_sim_node offers no ~/start_mission service")
                future = client.call_async(Trigger.Request())
                wait_until(group, deadline, "~/start_mission did not answer", future.done)
                if not future.result().success:
                    raise NodeFailed(f"~/start_mission refused: {future.result().message}")
    return flown, policy_lines
