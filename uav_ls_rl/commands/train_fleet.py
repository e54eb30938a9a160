# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl train`` on a fleet scenario: the fleet learner of :mod:`uav_ls_rl.fleet_learn`.

Writes, each atomically, ``DIR/checkpoint.pt`` (the single trainer's checkpoint of the
run's state, ``kind: fleet``: everything ``--resume DIR`` needs; also written every
``--checkpoint-every`` seconds, and always first), ``DIR/policy.pt`` (fleet weights,
``kind: fleet``, with the best greedy fleet mission), ``DIR/metrics.csv``,
``DIR/greedy.csv``, ``DIR/learning_curve.png`` and ``DIR/trajectory.png`` (every UAV's
greedy path in its own colour). Greedy missions are scored against the exact joint optimum
where it fits its limit, else against the prioritised planner. ``--config`` and ``--set``
change the fleet learner's configuration (:mod:`uav_ls_rl.fleet_config`), ``--print-config``
prints it; ``--preset`` is a single-UAV option and is refused in one line. Ctrl-C or
SIGTERM stops training at the next consistent point, writes the outputs and exits 130 or
143.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Callable

from uav_ls_rl.errors import UserError

#: The files a fleet run writes into its folder, in writing order.
FLEET_OUTPUTS = ("checkpoint.pt", "policy.pt", "metrics.csv", "greedy.csv",
                 "learning_curve.png", "trajectory.png")
#: Options of ``train`` that a fleet run does not take, with their flag.
SINGLE_UAV_OPTIONS = (("preset", "--preset"),)


def refuse_single_uav_options(args: argparse.Namespace, fleet) -> None:
    """One line naming the first single-UAV option given for a fleet."""
    for name, flag in SINGLE_UAV_OPTIONS:
        if getattr(args, name, None):
            raise UserError(f"{flag} is a single-UAV option; scenario '{fleet.name}' is a fleet "
                            f"of {fleet.size}, trained with the fleet learner's configuration "
                            "(docs/fleet.md)")


def run_fleet(args: argparse.Namespace, fleet, default_time_limit_s: float,
              config_layers: Callable[[argparse.Namespace], list],
              load_checkpoint: Callable[[Path, Any], dict]) -> int:
    """Check options and outputs, lock the folder, train the fleet, write.

    ``default_time_limit_s`` is the budget when neither ``--episodes`` nor ``--time-limit``
    is given; ``config_layers(args)`` reads ``--config`` and ``--set``,
    ``load_checkpoint(folder, scenario)`` reads and checks a run's checkpoint: ``train``'s
    own, so that a fleet's options are read as a single UAV's.
    """
    from uav_ls_rl.fleet_config import build_fleet_config
    from uav_ls_rl.train_config import config_yaml

    refuse_single_uav_options(args, fleet)
    cfg = build_fleet_config(config_layers(args)) \
        if args.resume is None or args.print_config else None
    if args.print_config:
        print(config_yaml(cfg), end="")
        return 0
    from uav_ls_rl.files import check_writable, folder_lock
    from uav_ls_rl.fleet import FleetModel
    from uav_ls_rl.fleet_learn import check_learnable   # torch from here on
    from uav_ls_rl.interrupts import StopRequests

    model = FleetModel(fleet)
    check_learnable(model)
    out = Path(args.out if args.out is not None else args.resume)
    check_writable(out, "--out folder", folder=True)
    for name in FLEET_OUTPUTS:
        check_writable(out / name, f"--out file {name}")
    with folder_lock(out, "the --out folder"), StopRequests("uav-ls-rl train") as stops:
        return _train(args, out, stops, model, cfg, default_time_limit_s, load_checkpoint)


def resume_fleet(model, folder: Path, load_checkpoint):
    """Configuration, state and seed of a fleet run's checkpoint, or a one-line UserError."""
    from uav_ls_rl.fleet_learn import fleet_state_from_checkpoint

    saved = load_checkpoint(folder, model.fleet)
    path = folder / "checkpoint.pt"
    if saved.get("kind") != "fleet":
        raise UserError(f"{path}: a single-UAV checkpoint; scenario '{model.fleet.name}' is a "
                        f"fleet of {model.size}")
    try:
        cfg, state = fleet_state_from_checkpoint(model, saved)
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as exc:
        reason = f"missing key {exc}" if isinstance(exc, KeyError) else (
            str(exc).splitlines()[0][:100] if str(exc) else exc.__class__.__name__)
        raise UserError(f"{path}: corrupt checkpoint ({reason})") from None
    return cfg, state, int(saved.get("seed", 0))


def _train(args: argparse.Namespace, out: Path, stops, model, cfg, default_time_limit_s,
           load_checkpoint) -> int:
    from tqdm import tqdm

    from uav_ls_rl.budgets import checkpointing
    from uav_ls_rl.commands.run_outputs import interrupted_exit, write_training_tables
    from uav_ls_rl.errors import RunFailed
    from uav_ls_rl.fleet_learn import (FleetPolicy, TrainingDiverged, new_fleet_state,
                                       reference_mission, save_fleet_checkpoint,
                                       save_fleet_policy, train_fleet)
    from uav_ls_rl.plots import plot_fleet_mission

    fleet = model.fleet
    checkpoint_path = out / "checkpoint.pt"
    kept = None   # missions of the newest checkpoint on disk
    if args.resume is not None:
        cfg, state, seed = resume_fleet(model, Path(args.resume), load_checkpoint)
        if Path(args.resume).resolve() == out.resolve():
            kept = state.episodes
    else:
        state, seed = new_fleet_state(model, cfg, args.seed), args.seed
    kind, reference = reference_mission(model)
    label = "the optimum" if kind == "optimal" else "the planner"
    time_limit = args.time_limit
    if time_limit is None and args.episodes is None:
        time_limit = default_time_limit_s
    bar = tqdm(total=args.episodes, initial=state.episodes, unit="ep", dynamic_ncols=True,
               disable=args.no_progress, desc=f"train fleet of {fleet.size}")

    def progress(st, epsilon, ratio):
        bar.update(st.episodes - bar.n)
        bar.set_postfix_str(f"eps={epsilon:.3f} greedy={100 * ratio:.1f}% of {label} "
                            f"best={100 * st.best_ratio:.1f}%")

    def save_checkpoint(st):
        nonlocal kept
        save_fleet_checkpoint(checkpoint_path, st, cfg, fleet, seed)
        kept = st.episodes

    between_steps = checkpointing(stops, args.checkpoint_every, save_checkpoint)

    try:
        reason = "interrupted" if stops.reason else train_fleet(
            model, cfg, state, reference_data=reference.collected_data,
            reference=reference, episodes=args.episodes,
            time_limit_s=time_limit, stop_ratio=args.stop_ratio, progress=progress,
            between_steps=between_steps)
    except TrainingDiverged as exc:
        bar.close()
        where = (f"{checkpoint_path} ({kept} missions) is the last checkpoint"
                 if kept is not None else "no checkpoint had been written")
        raise RunFailed(f"{exc}; nothing more was written and {where}") from None
    bar.update(state.episodes - bar.n)
    bar.close()

    # The checkpoint first: whatever stops the writing, it is never older than the rest.
    save_checkpoint(state)
    network = state.q_network
    network.load_state_dict(state.best_state)
    result = FleetPolicy(network, model, {}).mission()
    ratio = result.ratio_to(reference.collected_data)
    save_fleet_policy(out / "policy.pt", network, fleet, cfg, {
        "seed": int(seed), "episodes": state.episodes, "env_steps": state.env_steps,
        "gradient_steps": state.gradient_steps, "wall_s": state.wall_s, "stopped": reason,
        "greedy_collected_data": result.collected_data, "greedy_returned": result.returned,
        "reference": kind, "reference_data": reference.collected_data, "ratio": ratio})
    write_training_tables(out, state, reference.collected_data,
                          f"{fleet.name}: fleet learner (missions from the starts, "
                          f"{cfg.rates} fading; dashed: {label})")
    plot_fleet_mission(model.models, result, out / "trajectory.png",
                       title=f"{fleet.name}: greedy fleet policy, {100 * ratio:.1f}% of {label}")
    status = "every UAV returned" if result.returned else "NOT EVERY UAV RETURNED"
    print(f"{fleet.name}: a fleet of {fleet.size}, {state.episodes} episodes, "
          f"{state.env_steps} env steps in {state.wall_s:.1f} s (stopped: {reason}); greedy "
          f"fleet mission collects {result.collected_data:.1f} bit/Hz, {100 * ratio:.2f}% of "
          f"{label} {reference.collected_data:.3f} bit/Hz, {status}")
    print(f"wrote {out}/{', '.join(FLEET_OUTPUTS)}")
    return interrupted_exit(args, out, reason, stops)
