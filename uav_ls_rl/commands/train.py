# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl train``: train the Q-network policy of a scenario (see :mod:`uav_ls_rl.dqn`).

Writes, each atomically, ``DIR/policy.pt`` (the weights with the best greedy mission, plus
metadata), ``DIR/metrics.csv``, ``DIR/greedy.csv``, ``DIR/learning_curve.png``,
``DIR/trajectory.png`` and ``DIR/checkpoint.pt`` (everything ``--resume DIR`` needs; also
written every ``--checkpoint-every`` seconds, and always first, so that it is never older
than the others), and TensorBoard event files in ``DIR`` as training goes. A fleet
scenario (``uavs:``) trains the fleet learner (:mod:`uav_ls_rl.commands.train_fleet`). Ctrl-C
or SIGTERM stops training at the next consistent point, writes all of them and exits 130 or 143; a
second signal does not cut the writing short. ``DIR/.lock`` keeps a second run out of the
folder while this one runs. Every ``DqnConfig`` field can be set with ``--config FILE.yaml``
and ``--set FIELD=VALUE`` (applied in that order over the preset).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_ls_rl.errors import UserError

#: Budget when neither ``--episodes`` nor ``--time-limit`` is given.
DEFAULT_TIME_LIMIT_S = 300.0
#: Seconds between periodic checkpoints: a killed run loses at most this much training.
DEFAULT_CHECKPOINT_EVERY_S = 120.0
#: The files a run writes into its folder (besides TensorBoard events), in writing order.
OUTPUTS = ("checkpoint.pt", "policy.pt", "metrics.csv", "greedy.csv", "learning_curve.png",
           "trajectory.png")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", required=True,
                        help="scenario YAML file, or a shipped name such as paper_fig3_snr10")
    parser.add_argument("--out", metavar="DIR",
                        help="output folder (default: the --resume folder)")
    parser.add_argument("--episodes", type=int, metavar="N",
                        help="stop after N finished missions in total (counted over resumes)")
    parser.add_argument("--time-limit", type=float, metavar="S",
                        help=f"stop after S seconds of this run (default "
                             f"{DEFAULT_TIME_LIMIT_S:g} when --episodes is not given)")
    parser.add_argument("--stop-ratio", type=float, metavar="R",
                        help="stop once the greedy mission collects R x the optimum (e.g. 0.995)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--preset", choices=("default", "paper", "fine"), default=None,
                        help="'default': our best configuration; 'paper': the paper's "
                             "Algorithm 1 as written; 'fine': for grids finer than the "
                             "paper's (default: 'fine' from 21 x 21 grid points up, else "
                             "'default'; or the resumed run's)")
    parser.add_argument("--resume", metavar="DIR",
                        help="continue the run whose checkpoint.pt is in DIR")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--config", metavar="FILE.yaml",
                        help="YAML mapping of DqnConfig fields to values, over the preset")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        dest="assignments",
                        help="set one DqnConfig field (repeatable, after --config; the value "
                             "is read as YAML: --set hidden=[64,64] --set shield=false)")
    parser.add_argument("--print-config", action="store_true",
                        help="print the resulting configuration as YAML and exit")
    parser.add_argument("--checkpoint-every", type=float, metavar="S",
                        default=DEFAULT_CHECKPOINT_EVERY_S,
                        help="write checkpoint.pt every S seconds of training "
                             "(default %(default)g)")


def _check_args(args: argparse.Namespace) -> None:
    from uav_ls_rl.limits import check_seed

    if args.out is None and args.resume is None:
        raise UserError("--out DIR is required (or --resume DIR)")
    if args.episodes is not None and args.episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {args.episodes}")
    if args.time_limit is not None and not args.time_limit > 0:
        raise UserError(f"--time-limit must be positive, got {args.time_limit:g}")
    if args.stop_ratio is not None and not 0 < args.stop_ratio <= 1:
        raise UserError(f"--stop-ratio must be in (0, 1], got {args.stop_ratio:g}")
    check_seed(args.seed)
    if not 0 < args.checkpoint_every <= 86_400:
        raise UserError(f"--checkpoint-every must be in (0, 86400] s, got "
                        f"{args.checkpoint_every:g}")


def load_checkpoint(folder: Path, scenario) -> dict:
    """The checkpoint of a run folder, checked against the scenario (UserError otherwise)."""
    from uav_ls_rl.files import load_torch_file
    from uav_ls_rl.limits import MAX_CHECKPOINT_BYTES

    path = folder / "checkpoint.pt"
    if not path.exists():
        raise UserError(f"{path}: no checkpoint to resume from")
    saved = load_torch_file(path, "training checkpoint", MAX_CHECKPOINT_BYTES)
    if not isinstance(saved, dict) or saved.get("format") != "uav_ls_rl.checkpoint":
        raise UserError(f"{path}: not a uav_ls_rl training checkpoint")
    if saved.get("scenario_hash") != scenario.content_hash:
        raise UserError(f"{path}: checkpoint is for another scenario (hash "
                        f"{str(saved.get('scenario_hash'))[:12]}), not '{scenario.name}' "
                        f"(hash {scenario.content_hash[:12]})")
    return saved


def config_layers(args: argparse.Namespace) -> list[tuple[str, dict]]:
    """The ``--config`` file and the ``--set`` assignments, in the order they apply."""
    from uav_ls_rl.train_config import parse_assignments, read_config_file

    layers = []
    if args.config is not None:
        layers.append((str(args.config), read_config_file(args.config)))
    if args.assignments:
        layers.append(("--set", parse_assignments(args.assignments)))
    return layers


def start_config(args: argparse.Namespace, model):
    """The configuration of a new run from the command line, checked for ``model``.

    Preset, ``--config`` and ``--set`` (:func:`config_layers`), then every range, the
    network rule and the memory estimate (:func:`train_config.check_training`): all before
    anything is allocated or written.
    """
    from uav_ls_rl.train_config import build_config, check_training

    layers = config_layers(args)
    cfg = build_config(chosen_preset(args, layers, model), layers)
    check_training(cfg, model)
    return cfg


def resume_state(model, saved: dict, path: Path):
    """``dqn.state_from_checkpoint``, a checkpoint that lacks or garbles a key a UserError.

    Its configuration is checked as a new run's is, before anything is allocated.
    """
    from uav_ls_rl import dqn
    from uav_ls_rl.train_config import build_config, check_training, field_names

    values = saved.get("config")
    if not isinstance(values, dict):
        raise UserError(f"{path}: corrupt checkpoint (no configuration)")
    known = {k: v for k, v in values.items() if k in field_names()}
    check_training(build_config(None, [(f"{path}", known)]), model)
    try:
        return dqn.state_from_checkpoint(model, saved)
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as exc:
        reason = f"missing key {exc}" if isinstance(exc, KeyError) else (
            str(exc).splitlines()[0][:100] if str(exc) else exc.__class__.__name__)
        raise UserError(f"{path}: corrupt checkpoint ({reason})") from None


def chosen_preset(args: argparse.Namespace, layers: list[tuple[str, dict]], model):
    """``--preset``, else a layer's ``preset:`` (None here), else the one for the grid size."""
    from uav_ls_rl.train_config import auto_preset
    if args.preset is None and not any("preset" in values for _, values in layers):
        return auto_preset(model)
    return args.preset


def run(args: argparse.Namespace) -> int:
    """Check options, configuration and every output, lock the folder, train, write."""
    from uav_ls_rl.files import check_writable, folder_lock
    from uav_ls_rl.interrupts import StopRequests
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.scenario import load_fleet
    from uav_ls_rl.train_config import config_yaml

    if not args.print_config:
        _check_args(args)
    if args.resume is not None and (args.assignments or args.config is not None):
        raise UserError("--config and --set cannot change a resumed run (it keeps the "
                        "configuration in its checkpoint)")
    fleet = load_fleet(args.scenario)
    if fleet.size > 1:
        from uav_ls_rl.commands.train_fleet import run_fleet
        return run_fleet(args, fleet, DEFAULT_TIME_LIMIT_S, config_layers,
                         load_checkpoint)
    scenario = fleet.members[0]
    model = MissionModel(scenario)
    cfg = start_config(args, model) if args.resume is None or args.print_config else None
    if args.print_config:
        print(config_yaml(cfg), end="")
        return 0
    out = Path(args.out if args.out is not None else args.resume)
    check_writable(out, "--out folder", folder=True)
    for name in OUTPUTS:
        check_writable(out / name, f"--out file {name}")
    with folder_lock(out, "the --out folder"), StopRequests("uav-ls-rl train") as stops:
        return _train(args, out, stops, model, cfg)


def _train(args: argparse.Namespace, out: Path, stops, model, cfg) -> int:
    from tqdm import tqdm

    from uav_ls_rl import curriculum, dqn
    from uav_ls_rl.budgets import checkpointing
    from uav_ls_rl.commands.run_outputs import interrupted_exit, write_training_tables
    from uav_ls_rl.commands.optimal import share_of_optimum
    from uav_ls_rl.errors import RunFailed
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.plots import plot_mission
    from uav_ls_rl.policy import QNetwork, save_policy

    scenario = model.scenario
    checkpoint_path = out / "checkpoint.pt"
    kept = None   # missions of the newest checkpoint on disk, all of whose weights are finite
    if args.resume is not None:
        saved = load_checkpoint(Path(args.resume), scenario)
        cfg, state = resume_state(model, saved, Path(args.resume) / "checkpoint.pt")
        if args.preset is not None and args.preset != cfg.preset:
            raise UserError(f"--preset {args.preset} does not match the resumed run's "
                            f"preset '{cfg.preset}'")
        seed = int(saved.get("seed", args.seed))
        if Path(args.resume).resolve() == out.resolve():
            kept = state.episodes
    else:
        state = dqn.new_state(model, cfg, args.seed)
        seed = args.seed
    optimal, _ = optimal_mission(model)
    time_limit = args.time_limit
    if time_limit is None and args.episodes is None:
        time_limit = DEFAULT_TIME_LIMIT_S

    bar = tqdm(total=args.episodes, initial=state.episodes, unit="ep", dynamic_ncols=True,
               disable=args.no_progress, desc=f"train {cfg.preset}")

    from uav_ls_rl.training_log import TensorBoardLog
    board = TensorBoardLog(out, dqn.METRIC_COLUMNS, dqn.GREEDY_COLUMNS, state)

    def progress(st, epsilon, ratio, stage=None):
        if stage is None:
            board.update(st)
            bar.update(st.episodes - bar.n)
            where = ""
        else:   # a coarse stage of the curriculum: its own counters, its own optimum
            bar.update(state.episodes + st.episodes - bar.n)
            where = f"stage {stage}x{stage} "
        bar.set_postfix_str(f"{where}eps={epsilon:.3f} greedy={100 * ratio:.1f}% of opt "
                            f"best={100 * st.best_ratio:.1f}%")

    def save_checkpoint(st):
        """The checkpoint, only of finite weights: a diverged run keeps the last good one."""
        nonlocal kept
        dqn.check_finite(model, cfg, st)
        dqn.save_checkpoint(checkpoint_path, st, cfg, scenario.content_hash, seed)
        kept = st.episodes

    between_steps = checkpointing(stops, args.checkpoint_every, save_checkpoint)

    try:
        reason = "interrupted" if stops.reason else curriculum.train(
            model, cfg, state, optimal_data=optimal.collected_data, episodes=args.episodes,
            time_limit_s=time_limit, stop_ratio=args.stop_ratio, progress=progress,
            between_steps=between_steps)
        dqn.check_finite(model, cfg, state)
    except dqn.TrainingDiverged as exc:
        bar.close()
        board.close(state)
        where = (f"{checkpoint_path} ({kept} missions) is the last finite checkpoint"
                 if kept is not None else "no checkpoint had been written")
        raise RunFailed(f"{exc}; nothing more was written and {where}; try a lower "
                        f"learning_rate or a larger reward_divisor") from None
    bar.update(state.episodes - bar.n)
    bar.close()
    board.close(state)

    # Outputs: best greedy weights, metrics, figures, checkpoint.
    network = QNetwork(state.q_network.obs_size, cfg.hidden, dueling=cfg.dueling)
    network.load_state_dict(state.best_state or dqn.q_state(state.q_network))
    result = dqn.greedy_mission(model, network, cfg.encoding, cfg.shield)
    ratio = result.ratio_to(optimal.collected_data)
    # The checkpoint first: whatever stops the writing, it is never older than the rest.
    save_checkpoint(state)
    metadata = dqn.policy_metadata(model, cfg, state, seed, reason, result,
                                   optimal.collected_data)
    save_policy(out / "policy.pt", network, metadata)
    write_training_tables(out, state, optimal.collected_data,
                          f"{scenario.name}: {cfg.preset} preset (missions from the start, "
                          f"sampled fading)")
    plot_mission(model, result, out / "trajectory.png",
                 title=f"{scenario.name}: greedy policy, "
                       f"{share_of_optimum(ratio, optimal.collected_data, 1)}")

    status = "returned" if result.returned else "DID NOT RETURN"
    print(f"{scenario.name}: {state.episodes} episodes, {state.env_steps} env steps in "
          f"{state.wall_s:.1f} s (stopped: {reason}); greedy mission collects "
          f"{result.collected_data:.1f} bit/Hz, "
          f"{share_of_optimum(ratio, optimal.collected_data)}, landed "
          f"{result.landed_steps} steps, {status}")
    first = state.first_ratio_99_s
    if first is not None:
        print(f"greedy first reached 99% of the optimum after {first:.1f} s, "
              f"{state.first_ratio_99_episode} episodes")
    print(f"wrote {out}/{', '.join(OUTPUTS)}, TensorBoard events")
    return interrupted_exit(args, out, reason, stops)
