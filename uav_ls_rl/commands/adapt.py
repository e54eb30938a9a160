# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl adapt``: fly missions in a true world, learning from the measured sum rates.

The learner starts from weights trained on the nominal scenario and sees only its own
states, actions and measured sum rates; the true world (``--world``) scores every mission
with expected rates against its exact optimum. ``--out DIR`` writes, each atomically,
``DIR/adapt_checkpoint.pt`` (everything ``--resume DIR`` needs), the adapted
``DIR/policy.pt`` (only if the kept network flies what was learned: otherwise one line on
stderr says so and the exit status is 1) and ``DIR/adapt.png``. SIGINT or SIGTERM stops
at the end of the mission being flown, writes them and exits 130 or 143.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from uav_ls_rl.errors import UserError

#: The files ``--out DIR`` receives, checkpoint first.
CHECKPOINT_NAME = "adapt_checkpoint.pt"
OUTPUT_NAMES = (CHECKPOINT_NAME, "policy.pt", "adapt.png")
#: Exit status when the kept network does not fly what was learned.
NOT_ADAPTED_EXIT = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", required=True, metavar="NOMINAL",
                        help="the scenario the weights were trained on (the learner's prior)")
    parser.add_argument("--world", required=True, metavar="TRUE",
                        help="the scenario the missions are flown in (only users, obstacles "
                             "and channel may differ)")
    parser.add_argument("--weights", metavar="W",
                        help="weights trained on NOMINAL, or a train output folder "
                             "(default: the shipped weights for NOMINAL)")
    parser.add_argument("--missions", type=int, metavar="K",
                        help="learning missions to fly in the true world (in total, counted "
                             "over resumes; default with --resume: the resumed run's)")
    parser.add_argument("--seed", type=int, default=None,
                        help="seed of fading and learner (default 0, or the resumed run's)")
    parser.add_argument("--method", default=None, choices=("model", "dqn", "live"),
                        help="model: corrected rate map + fitted Q (default); dqn: the "
                             "trainer on the corrected map; live: model-free fine-tuning")
    parser.add_argument("--out", metavar="DIR",
                        help=f"write DIR/{', DIR/'.join(OUTPUT_NAMES)} "
                             f"(default: the --resume folder)")
    parser.add_argument("--resume", metavar="DIR",
                        help=f"continue the run whose {CHECKPOINT_NAME} is in DIR")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def _check_outputs(out: Path | None) -> None:
    from uav_ls_rl.files import check_writable
    if out is None:
        return
    check_writable(out, "--out folder", folder=True)
    for name in OUTPUT_NAMES:
        check_writable(out / name, f"--out file {name}")


def _start(args: argparse.Namespace):
    """The run to fly: a fresh one, or the resumed one; and the missions it must reach."""
    from uav_ls_rl.adapt.run import AdaptRun, resume
    from uav_ls_rl.files import load_torch_file
    from uav_ls_rl.limits import MAX_CHECKPOINT_BYTES, check_adapt_missions
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.policy import QPolicy, resolve_weights
    from uav_ls_rl.scenario import load_scenario

    nominal = load_scenario(args.scenario)
    true = load_scenario(args.world)
    if args.missions is not None:
        check_adapt_missions(args.missions, MissionModel(nominal))
    if args.resume is None:
        from uav_ls_rl.adapt import check_compatible
        check_compatible(nominal, true)
        policy = QPolicy.load(resolve_weights(args.weights), nominal)
        seed = 0 if args.seed is None else args.seed
        return AdaptRun(nominal, true, policy, args.method or "model", seed), args.missions
    path = Path(args.resume) / CHECKPOINT_NAME
    if not path.is_file():
        raise UserError(f"{path}: no adaptation checkpoint to resume from")
    saved = load_torch_file(path, "adaptation checkpoint", MAX_CHECKPOINT_BYTES)
    run = resume(saved, path, nominal, true)
    for option, given, kept in (("--method", args.method, run.method),
                                ("--seed", args.seed, run.seed)):
        if given is not None and given != kept:
            raise UserError(f"{option} {given} does not match the resumed run's {kept}")
    missions = args.missions if args.missions is not None else int(saved.get("missions", 0))
    if missions < len(run.flown):
        raise UserError(f"--missions {missions} is fewer than the {len(run.flown)} missions "
                        f"the resumed run has flown")
    return run, missions


def run(args: argparse.Namespace) -> int:
    """Check every output, load, fly and learn (stoppable), write, report."""
    from uav_ls_rl.files import folder_lock
    from uav_ls_rl.interrupts import StopRequests
    from uav_ls_rl.limits import check_seed

    if args.missions is None and args.resume is None:
        raise UserError("--missions K is required (or --resume DIR)")
    if args.seed is not None:
        check_seed(args.seed)
    out = Path(args.out) if args.out else (Path(args.resume) if args.resume else None)
    _check_outputs(out)
    import torch

    torch.set_num_threads(1)
    adapt_run, missions = _start(args)
    lock = folder_lock(out, "the --out folder") if out is not None else contextlib.nullcontext()
    with lock, StopRequests("uav-ls-rl adapt") as stops:
        return _fly(args, adapt_run, missions, out, stops)


def _fly(args: argparse.Namespace, adapt_run, missions: int, out: Path | None, stops) -> int:
    import torch

    from uav_ls_rl.files import atomic_path
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.policy import save_policy
    from uav_ls_rl.adapt.world import fly_expected, fly_mission

    world, learner = adapt_run.world, adapt_run.learner
    nominal, true = adapt_run.nominal, adapt_run.true
    while len(adapt_run.flown) < missions and stops.reason is None:
        flown = adapt_run.fly_next()
        if not args.json:
            status = "returned" if flown.result.returned else "DID NOT RETURN"
            print(f"mission {len(adapt_run.flown)}/{missions}: "
                  f"{flown.result.collected_data:.1f} bit/Hz, {100 * flown.ratio:.1f}% of the "
                  f"optimum, {status}", flush=True)
    interrupted = len(adapt_run.flown) < missions
    checkpoint = adapt_run.checkpoint()      # before the kept network is fitted
    checkpoint["missions"] = missions
    if out is not None:
        with atomic_path(out / CHECKPOINT_NAME) as tmp:
            torch.save(checkpoint, tmp)
    if not args.json and adapt_run.flown:
        print("fitting the kept Q-network to the learned plan ...", flush=True)
    final = fly_expected(world, learner.final_policy())
    check = learner.kept_check
    _, nominal_plan = optimal_mission(MissionModel(nominal))
    nominal_ratio = fly_mission(world, nominal_plan.best_action).ratio
    flown = adapt_run.flown
    problem = "no mission was flown" if check is None else check.problem()
    result = {"scenario": nominal.name, "world": true.name, "method": adapt_run.method,
              "seed": adapt_run.seed, "optimal": world.optimal_data,
              "nominal_plan_ratio": nominal_ratio, "interrupted": interrupted,
              "missions": [{"mission": k + 1, **f.to_json()} for k, f in enumerate(flown)],
              "final": {**final.to_json(), "adapted": problem is None,
                        "kept": None if check is None else check.to_json()}}
    if out is not None:
        if problem is None:
            meta = {**adapt_run.start_metadata, "encoding": check.encoding}
            meta["adapted"] = {"world_name": true.name, "world_hash": true.content_hash,
                               "method": adapt_run.method, "missions": len(flown),
                               "seed": adapt_run.seed, "final_ratio": final.ratio,
                               "kept_share_of_plan": check.share}
            save_policy(out / "policy.pt", learner.fit_network(), meta)
        from uav_ls_rl.plots import plot_adaptation
        plot_adaptation({f"adapting ({adapt_run.method})": [f.ratio for f in flown]},
                        nominal_ratio, out / "adapt.png",
                        title=f"{nominal.name} flown in {true.name}: final greedy "
                              f"{100 * final.ratio:.1f}% of the optimum")
    if args.json:
        print(json.dumps(result))
    else:
        print(f"final greedy mission: {final.result.collected_data:.1f} bit/Hz, "
              f"{100 * final.ratio:.1f}% of the optimum {world.optimal_data:.1f} bit/Hz "
              f"(nominal plan: {100 * nominal_ratio:.1f}%), "
              f"{'returned' if final.result.returned else 'DID NOT RETURN'}"
              + ("" if check is None else
                 f"; kept network {100 * check.share:.1f}% of the plan it was fitted to"))
        if out is not None and problem is None:
            print(f"adapted weights written to {out / 'policy.pt'}")
    if interrupted:
        where = (f"continue with 'uav-ls-rl adapt --scenario {args.scenario} --world "
                 f"{args.world} --resume {out}'" if out is not None else
                 "nothing saved (no --out)")
        print(f"uav-ls-rl adapt: interrupted after {len(flown)} of {missions} missions; "
              f"{where}", file=sys.stderr)
    if problem is not None:
        print(f"uav-ls-rl adapt: not adapted: {problem}"
              + (f"; {out / 'policy.pt'} not written" if out is not None else ""),
              file=sys.stderr)
    if stops.exit_code is not None:
        return stops.exit_code
    return 0 if problem is None else NOT_ADAPTED_EXIT
