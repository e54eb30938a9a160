# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl demo --scenario FLEET.yaml``: a fleet flown by its ROS 2 nodes over DDS.

It starts ``reservation_node`` and ``fleet_channel_node`` in the root namespace and, for
each UAV ``k``, ``uav_sim_node`` and ``fleet_policy_node`` in ``/uav<k>``, each a
separate process on a private ``ROS_DOMAIN_ID``; follows the fleet with an observer of its
own (:class:`uav_ls_rl.nodes.fleet_observer.FleetObserver`), then prints each UAV's and
the fleet's tally beside the same decider's mission flown in process
(:func:`uav_ls_rl.fleet.fly_fleet`) and whether separation held at every joint step; it
draws every UAV's path. The decider is the ``--planner``'s plan or, with ``--weights``,
the learned fleet policy, compared with :meth:`uav_ls_rl.fleet_learn.FleetPolicy.mission`
(what ``evaluate`` flies). Exit 0 only if every UAV returned, separation never broke and,
with expected rates, the tallies equal the in-process mission.
"""

from __future__ import annotations

import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

from uav_ls_rl.errors import UserError

#: Relative difference below which the tally over DDS equals the mission in process.
TALLY_TOLERANCE = 1e-9
#: The fleet's planner in the demo unless ``--planner`` names another.
PLANNER = "priority"


def fleet_size(scenario_path) -> int:
    """How many UAVs the scenario file flies."""
    from uav_ls_rl.scenario import load_fleet
    return load_fleet(scenario_path).size


def _refuse_single_options(args) -> None:
    single = {"--record": args.record is not None,
              "--namespace": bool(args.namespace), "--no-shield": args.no_shield,
              "--step-period": args.step_period != 0, "--learn": args.learn}
    given = [option for option, on in single.items() if on]
    if given:
        raise UserError(f"{given[0]} applies to a one-UAV demo; a fleet flies a plan or "
                        "fleet weights, one namespace per UAV")
    if args.weights is not None and args.planner is not None:
        raise UserError("--planner: a fleet given --weights flies its learned policy, "
                        "not a plan")


def run_fleet(args, scenario_path: Path) -> int:
    """Fly the fleet, print the figures, draw the PNG; always tear the nodes down."""
    from uav_ls_rl.domains import claim_domain, DEMO_DOMAINS
    from uav_ls_rl.fleet import FleetModel, fly_fleet
    from uav_ls_rl.fleet_deciders import decider_for
    from uav_ls_rl.scenario import load_fleet

    _refuse_single_options(args)
    fleet = load_fleet(scenario_path)
    model = FleetModel(fleet)
    # refuse bad weights or a plan that cannot be made before any node starts
    decider = decider_for(model, args.planner or PLANNER, args.weights)
    if args.weights is not None:
        args.weights = Path(decider.policy.path).resolve()
        reference = decider.policy.mission()
        flown = f"evaluate's greedy mission of {args.weights}"
    else:
        reference = fly_fleet(model, decider.act)
        flown = f"fly_fleet of the same {args.planner or PLANNER} plan"
    claim = None if args.domain_id is not None else claim_domain(DEMO_DOMAINS)
    domain = args.domain_id if claim is None else claim.domain_id
    print(f"demo: fleet {fleet.name} of {fleet.size} UAVs on ROS_DOMAIN_ID {domain}: "
          f"reservation_node, fleet_channel_node, then uav_sim_node and fleet_policy_node "
          f"in /uav1 .. /uav{fleet.size}", flush=True)
    previous_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    log_dir = Path(tempfile.mkdtemp(prefix="uav_ls_rl_fleet_demo_"))
    ok = False
    try:
        observed, broken, checked, lines, elapsed = _fly(args, model, scenario_path, domain,
                                                         log_dir)
        ok = True
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        if ok:
            shutil.rmtree(log_dir, ignore_errors=True)
        else:
            print(f"demo: node logs kept in {log_dir}", file=sys.stderr)
    return _report(args, model, observed, (reference, flown), broken, checked, lines,
                   elapsed)


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-12)


def _report(args, model, observed, reference, broken, checked, lines, elapsed) -> int:
    from uav_ls_rl.plots import plot_fleet_mission
    reference, flown = reference
    source = "sampled fading" if args.sampled else "expected rates"
    worst = _rel(observed.collected_data, reference.collected_data)
    for u, (seen, ref) in enumerate(zip(observed.uavs, reference.uavs)):
        worst = max(worst, _rel(seen.collected_data, ref.collected_data))
        print(f"  uav{u + 1}  collected {seen.collected_data:10.3f} bit/Hz over {seen.steps} "
              f"steps, {seen.landed_steps} landed, returned {'yes' if seen.returned else 'NO'}"
              f"; in process {ref.collected_data:.3f}")
        if lines[u]:
            print(f"        fleet_policy_node: {lines[u]}")
    print(f"  fleet collected data  {observed.collected_data:.3f} bit/Hz, tallied from "
          f"/fleet/step_sum_rate ({source})")
    print(f"  in process            {reference.collected_data:.3f} bit/Hz, {flown}"
          + ("" if args.sampled else f" (largest relative difference {worst:.1e})"))
    held = f"held at all {checked} joint steps" if not broken else f"BROKEN at {broken[:10]}"
    print(f"  separation            {held}")
    print(f"  returned              {'yes' if observed.returned else 'NO'}")
    if elapsed > 0:
        print(f"  closed loop           {observed.steps / elapsed:.0f} joint steps/s over DDS")
    plot_fleet_mission(model.models, observed, args.out,
                       title=f"{model.fleet.name}: fleet flown by the ROS 2 nodes")
    print(f"  trajectories          {args.out}")
    matches = args.sampled or worst <= TALLY_TOLERANCE
    if args.report is not None:
        from uav_ls_rl.commands.run_outputs import write_json_report
        write_json_report(args.report, {
            "scenario": model.fleet.name, "size": model.size,
            "rates": "sampled" if args.sampled else "expected", "seed": args.seed,
            **observed.to_json(), "in_process": reference.to_json(), "in_process_flown": flown,
            "largest_relative_difference": None if args.sampled else worst,
            "tally_matches": matches, "separation_checked_steps": checked,
            "separation_broken_steps": list(broken), "fleet_policy_node": list(lines),
            "joint_steps_per_s": observed.steps / elapsed if elapsed > 0 else None,
            "trajectory_png": str(args.out)})
        print(f"  report                {args.report}")
    if not matches:
        print("demo: the tally over DDS differs from the mission in process", file=sys.stderr)
    return 0 if observed.returned and not broken and matches else 1


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _fly(args, model, scenario_path, domain, log_dir):
    """Start the nodes one after the other, follow the fleet to its end, stop them."""
    from uav_ls_rl.nodes.fleet_observer import FleetObserving
    from uav_ls_rl.nodes.fleet_wire import FLEET_ANSWERS, uav_namespace
    from uav_ls_rl.nodes.harness import NodeFailed, NodeGroup, wait_until

    scenario = str(scenario_path)
    groups = []
    with FleetObserving(domain, model) as observer:
        try:
            root = NodeGroup(domain, _subdir(log_dir, "root"))
            groups.append(root)
            deadline = time.monotonic() + args.timeout
            root.start("reservation_node", {"scenario": scenario})
            wait_until(root, deadline, "reservation_node did not come up",
                       observer.reserve.service_is_ready)
            root.start("fleet_channel_node", {"scenario": scenario,
                                              "expected": not args.sampled, "seed": args.seed})
            wait_until(root, deadline, "fleet_channel_node did not come up",
                       lambda: observer.matched(FLEET_ANSWERS))
            for u in range(model.size):
                ns = uav_namespace(u)
                group = NodeGroup(domain, _subdir(log_dir, ns.strip("/")), namespace=ns)
                groups.append(group)
                group.start("uav_sim_node", {"scenario": scenario, "uav": u + 1})
                wait_until(group, deadline, f"{ns}/uav_sim_node did not come up",
                           lambda u=u, ns=ns: observer.steps.states[u]
                           and observer.matched(f"{ns}/step_sum_rate"))
            decided = ({"weights": str(args.weights)} if args.weights is not None
                       else {"planner": args.planner or PLANNER})
            for u, group in enumerate(groups[1:]):
                group.start("fleet_policy_node", {"scenario": scenario, "uav": u + 1,
                                                  "min_subscribers": 2, **decided})
            first = None
            while not (observer.done and observer.complete and all(observer.reports)):
                for group in groups:
                    group.check_alive()
                if first is None and observer.checked:
                    first = time.monotonic()
                if time.monotonic() > deadline:
                    raise NodeFailed(f"the fleet's mission did not end within "
                                     f"{args.timeout:g} s ({observer.checked} joint steps seen)")
                time.sleep(0.05)
            elapsed = time.monotonic() - first if first else 0.0
            lines = [report.message for report in observer.reports]
        finally:
            for group in reversed(groups):
                group.stop()
        return observer.result(), list(observer.broken), observer.checked, lines, elapsed


def _subdir(log_dir: Path, name: str) -> Path:
    path = log_dir / name
    path.mkdir(parents=True, exist_ok=True)
    return path
