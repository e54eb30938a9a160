# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl demo``: one mission flown by the three ROS 2 nodes as separate processes.

It starts ``uav_sim_node``, ``channel_node`` and ``policy_node`` on a private
``ROS_DOMAIN_ID`` (in ``--namespace``, if given), follows the mission from an observer
node of its own, and prints the collected data, the share of the optimum, landed steps
and whether the UAV returned; then it draws the trajectory. ``--record FILE.mcap`` also
writes every topic to an MCAP file (``mission_recorder``, in process); ``--report
FILE.json`` writes the printed figures as one JSON object (:func:`mission_figures`), for
programs (every form of the demo takes it: one mission, ``--learn``, a fleet). The processes
and the observer come from :mod:`uav_ls_rl.nodes.harness`, imported only in
:func:`run`: the command line and the core import no ROS.
"""

from __future__ import annotations

import argparse
import re
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from uav_ls_rl.domains import DEMO_DOMAINS, claim_domain
from uav_ls_rl.errors import UserError
from uav_ls_rl.files import check_writable
from uav_ls_rl.limits import quoted as limits_quoted
from uav_ls_rl.units import j_to_wh


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", default="paper_fig3_snr10",
                        help="scenario YAML file, or a shipped name (default: %(default)s)")
    parser.add_argument("--weights", help="weights file or train output folder (default: "
                        "the shipped weights trained for the scenario; a fleet scenario: "
                        "its plan)")
    parser.add_argument("--planner", help="a fleet scenario without --weights: the joint "
                        "plan its nodes follow, priority or joint (default: priority)")
    parser.add_argument("--out", default="out/demo_mission.png", metavar="PNG",
                        help="trajectory figure (default: %(default)s)")
    parser.add_argument("--record", metavar="FILE.mcap",
                        help="also record every topic of the mission to this MCAP file")
    parser.add_argument("--namespace", default="", metavar="NS",
                        help="ROS namespace of the nodes, e.g. /uav1 (default: the root)")
    parser.add_argument("--sampled", action="store_true",
                        help="channel_node samples fading (default: expected rates, the "
                        "numbers 'evaluate' and the optimum use)")
    parser.add_argument("--seed", type=int, default=0, help="fading seed with --sampled")
    parser.add_argument("--no-shield", action="store_true", help="fly without the shield")
    parser.add_argument("--step-period", type=float, default=0.0, metavar="S",
                        help="uav_sim_node step_period_s: 0 steps at once, > 0 in real time")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: a free one "
                        f"in {DEMO_DOMAINS.start}..{DEMO_DOMAINS.stop - 1})")
    parser.add_argument("--timeout", type=float, default=300.0, metavar="S",
                        help="give up when the mission is not over after this long")
    parser.add_argument("--learn", action="store_true",
                        help="fly --missions missions, policy_node learning from the "
                        "measured sum rates (channel_node runs --world, sampled fading)")
    parser.add_argument("--world", metavar="TRUE",
                        help="with --learn: the scenario channel_node runs (default: "
                        "--scenario)")
    parser.add_argument("--missions", type=int, default=1, metavar="K",
                        help="with --learn: missions to fly one after the other")
    parser.add_argument("--save-weights", metavar="PT",
                        help="with --learn: where policy_node saves the adapted weights")
    parser.add_argument("--json", action="store_true",
                        help="with --learn: print the per-mission figures as JSON")
    parser.add_argument("--report", metavar="FILE.json",
                        help="also write the figures the demo prints to this file as JSON "
                        "(any demo: one mission, --learn, a fleet)")


#: Largest ``--seed``: channel_node's ``seed`` and policy_node's ``learn_seed`` (the seed
#: plus one) are at most 2**31 - 1.
MAX_SEED = 2 ** 31 - 2
#: Longest ``--timeout`` (s).
MAX_TIMEOUT_S = 86_400.0


def _check(args: argparse.Namespace) -> None:
    """Refuse every bad value of the command line before any node starts."""
    from uav_ls_rl.limits import MAX_DEMO_MISSIONS
    if args.domain_id is not None and not 0 <= args.domain_id <= 101:
        raise UserError(f"--domain-id {args.domain_id}: must be in 0..101")
    if not 0 <= args.step_period <= 60:
        raise UserError(f"--step-period {args.step_period:g}: must be in 0..60 s")
    if not 0 <= args.seed <= MAX_SEED:
        raise UserError(f"--seed must be in 0..{MAX_SEED:,}, got {limits_quoted(args.seed)}")
    if not 0 < args.timeout <= MAX_TIMEOUT_S:
        raise UserError(f"--timeout {args.timeout:g}: must be in (0, {MAX_TIMEOUT_S:g}] s")
    if not args.learn and (args.world or args.missions != 1 or args.save_weights
                           or args.json):
        raise UserError("--world, --missions, --save-weights and --json need --learn")
    one_mission = {"--record": args.record is not None,
                   "--namespace": bool(args.namespace.strip("/")),
                   "--sampled": args.sampled, "--no-shield": args.no_shield,
                   "--step-period": args.step_period != 0}
    ignored = [option for option, given in one_mission.items() if given]
    if args.learn and ignored:
        raise UserError(f"{ignored[0]} applies to the one-mission demo, not to --learn")
    if not 1 <= args.missions <= MAX_DEMO_MISSIONS:
        raise UserError(f"--missions must be in 1..{MAX_DEMO_MISSIONS:,}, got "
                        f"{limits_quoted(args.missions)}")
    if args.record is not None and not args.record.endswith(".mcap"):
        raise UserError(f"--record {args.record}: the file name must end in .mcap")
    if args.namespace.strip("/"):
        if not all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", part)
                   for part in args.namespace.strip("/").split("/")):
            raise UserError(f"--namespace {args.namespace}: names of letters, digits and _ "
                            "(not starting with a digit) between /")
        args.namespace = "/" + args.namespace.strip("/")
    else:
        args.namespace = ""
    check_writable(args.out, "--out plot")
    if args.record is not None:
        check_writable(args.record, "--record file")
    if args.save_weights is not None:
        check_writable(args.save_weights, "--save-weights file")
    if args.report is not None:
        check_writable(args.report, "--report file")


def run(args: argparse.Namespace) -> int:
    """Fly the mission, print the figures, draw the PNG; always tear the nodes down."""
    from uav_ls_rl.mission import MissionModel, fly
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.policy import QPolicy, resolve_weights
    from uav_ls_rl.scenario import load_scenario, resolve_scenario_path

    _check(args)
    scenario_path = resolve_scenario_path(args.scenario).resolve()
    from uav_ls_rl.commands.fleet_demo import fleet_size, run_fleet
    if fleet_size(scenario_path) > 1:
        return run_fleet(args, scenario_path)
    if args.planner is not None:
        raise UserError("--planner applies to a fleet scenario; one UAV flies its weights")
    if args.learn:
        from uav_ls_rl.commands.demo_learn import run_learning
        return run_learning(args, scenario_path)
    scenario = load_scenario(scenario_path)
    # refuse bad weights before any node starts
    policy = QPolicy.load(resolve_weights(args.weights), scenario)
    model = MissionModel(scenario)
    shield = not args.no_shield
    optimum = optimal_mission(model)[0].collected_data
    reference = fly(model, lambda p, s: policy.act(p, s, shield=shield))
    claim = None if args.domain_id is not None else claim_domain(DEMO_DOMAINS)
    domain = args.domain_id if claim is None else claim.domain_id
    params = {"scenario": scenario_path}
    node_params = {
        "uav_sim_node": {**params, "step_period_s": float(args.step_period)},
        "channel_node": {**params, "expected": not args.sampled, "seed": args.seed},
        "policy_node": {**params, "weights": Path(policy.path).resolve(), "shield": shield,
                        "state_timeout_s": max(5.0, 3.0 * args.step_period)},
    }
    from uav_ls_rl.nodes.harness import NODES
    where = f" in namespace {args.namespace}" if args.namespace else ""
    print(f"demo: {scenario.name} on ROS_DOMAIN_ID {domain}{where}: starting "
          f"{', '.join(NODES)} as separate processes", flush=True)

    previous_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    log_dir = Path(tempfile.mkdtemp(prefix="uav_ls_rl_demo_"))
    ok = False
    try:
        result, expected, elapsed, policy_report, recorded = _fly(args, model, domain,
                                                                  node_params, log_dir)
        ok = True
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        if ok:
            shutil.rmtree(log_dir, ignore_errors=True)
        else:
            print(f"demo: node logs kept in {log_dir}", file=sys.stderr)

    from uav_ls_rl.commands.optimal import describe, share_of_optimum
    from uav_ls_rl.commands.run_outputs import write_json_report
    from uav_ls_rl.plots import plot_mission
    figures = mission_figures(args, scenario.name, result, expected, optimum,
                              reference.collected_data, elapsed, policy_report, recorded)
    print(describe(scenario.name, result))
    print(f"  collected data  {result.collected_data:.3f} bit/Hz, tallied from step_sum_rate "
          f"({'sampled fading' if args.sampled else 'expected rates'})")
    share = share_of_optimum(figures["ratio"] or 0.0, optimum, 1)
    print(f"  expected data   {expected:.3f} bit/Hz of this trajectory = {share}"
          f"{'' if result.returned else ' (a failed mission)'}")
    if not args.sampled:
        print(f"  evaluate        {reference.collected_data:.3f} bit/Hz in process "
              f"(relative difference {figures['relative_difference']:.1e})")
    print(f"  landed steps    {result.landed_steps} of {result.steps}")
    print(f"  returned        {'yes' if result.returned else 'NO'}")
    if figures["policy_node"]:
        print(f"  policy_node     {figures['policy_node']}")
    if elapsed > 0:
        print(f"  closed loop     {figures['steps_per_s']:.0f} steps/s over DDS "
              f"({result.steps} steps in {elapsed:.2f} s)")
    if recorded is not None:
        print(f"  recorded        {recorded[1]} messages to {recorded[0]}")
    plot_mission(model, result, args.out,
                 title=f"{scenario.name}: mission flown by the ROS 2 nodes")
    print(f"  trajectory      {args.out}")
    if args.report is not None:
        write_json_report(args.report, figures)
        print(f"  report          {args.report}")
    return 0 if result.returned else 1


def mission_figures(args: argparse.Namespace, name: str, result, expected: float,
                    optimum: float, evaluated: float, elapsed: float, policy_report,
                    recorded) -> dict:
    """The one-mission demo's figures, as ``--report`` writes them and the demo prints them.

    ``collected_data`` (and the trajectory, actions and steps) is the tally over DDS;
    ``expected_data`` the expected rates on the trajectory flown, ``ratio`` its share of
    ``optimal_data`` (0 for a mission that did not return, None when the optimum is 0);
    ``evaluate_data`` the same weights flown in process (``relative_difference`` to the
    tally: expected rates only, else None); ``mission_report`` the values of
    ``policy_node``'s ``~/mission_report`` (strings, as on the wire; None if none came).
    """
    from uav_ls_rl.nodes.mission_report import report_values
    rel = abs(result.collected_data - evaluated) / max(abs(evaluated), 1e-12)
    return {
        "scenario": name, "rates": "sampled" if args.sampled else "expected",
        "seed": args.seed, "shield": not args.no_shield, "namespace": args.namespace,
        **result.to_json(), "expected_data": expected, "optimal_data": optimum,
        "ratio": replace(result, collected_data=expected).ratio_to(optimum)
        if optimum > 0 else None,
        "evaluate_data": evaluated, "relative_difference": None if args.sampled else rel,
        "policy_node": policy_report.message if policy_report is not None else "",
        "mission_report": report_values(policy_report) if policy_report is not None else None,
        "elapsed_s": elapsed,
        "steps_per_s": (result.steps - 1) / elapsed if elapsed > 0 else None,
        "record": None if recorded is None else {
            "file": str(recorded[0]), "messages": recorded[1]},
        "trajectory_png": str(args.out),
    }


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _recorder_factory(args):
    """The in-process ``mission_recorder`` of ``--record``, if asked for."""
    if args.record is None:
        return []
    from uav_ls_rl.nodes.mission_recorder import recorder_factory
    return [recorder_factory(args.record, args.namespace)]


def _fly(args, model, domain, node_params, log_dir):
    """Start the nodes, follow the mission to its end, stop the nodes."""
    from uav_ls_rl.nodes.harness import (FOLLOWED_TOPICS, NodeFailed, NodeGroup, Observing,
                                         start_mission)
    observing = Observing(domain, model, topics=FOLLOWED_TOPICS, namespace=args.namespace,
                          extra=_recorder_factory(args))
    with observing as (observer, _):
        recorders = observing.extra_nodes
        try:
            with NodeGroup(domain, log_dir, namespace=args.namespace) as group:
                deadline = time.monotonic() + args.timeout
                start_mission(group, observer, node_params, deadline, also=recorders)
                progress = _Progress(model)
                done_at = None
                while True:
                    time.sleep(0.05)
                    progress.show(observer)
                    if observer.done:
                        done_at = done_at or time.monotonic()
                        settled = (observer.tally.complete and observer.reports
                                   and all(r.finished for r in recorders))
                        if settled or time.monotonic() - done_at > 3.0:
                            break
                    else:
                        group.check_alive()
                    if time.monotonic() > deadline:
                        raise NodeFailed(f"the mission did not end within {args.timeout:g} s "
                                         f"({len(observer.states)} states seen)")
                progress.close()
                policy_report = observer.reports.get(1)
                codes = group.stop()
        except BaseException:
            for recorder in recorders:   # no file of a mission that did not end
                recorder.finish(commit=False)
            raise
        for recorder in recorders:
            recorder.finish()
        bad = {name: code for name, code in codes.items() if code != 0}
        if bad:
            print(f"demo: nodes exited with {bad} on shutdown", file=sys.stderr)
        result, expected, elapsed = observer.result()
        recorded = (args.record, recorders[0].recording.count) if recorders else None
        return result, expected, elapsed, policy_report, recorded


class _Progress:
    """One updating line on a terminal, a line per quarter of the battery otherwise."""

    def __init__(self, model):
        self.full_wh = j_to_wh(model.energy.battery_j)
        self.tty = sys.stderr.isatty()
        self.shown = -1
        self.quarter = -1

    def show(self, observer) -> None:
        """Report the latest state, if it is new."""
        steps = len(observer.states) - 1
        if steps == self.shown:
            return
        self.shown = steps
        state = observer.states[-1][1]
        line = (f"step {steps:4d}  ({state.x_m:5.0f}, {state.y_m:5.0f}) m  "
                f"{'landed' if state.landed else 'flying'}  battery {state.battery_wh:6.2f} Wh"
                f"  collected {observer.tally.collected:9.2f} bit/Hz")
        quarter = int(4 * (1.0 - state.battery_wh / self.full_wh))
        if self.tty:
            print("\r" + line, end="", file=sys.stderr, flush=True)
        elif quarter != self.quarter or state.done:
            print(line, file=sys.stderr, flush=True)
        self.quarter = quarter

    def close(self) -> None:
        """End the updating line."""
        if self.tty and self.shown >= 0:
            print(file=sys.stderr)
