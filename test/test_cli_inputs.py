# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Every option of every subcommand: user files read by the one reader, outputs checked.

Also: one-line argparse errors, the demo's own values, booleans and an optimum of 0.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import time

import pytest
import torch
from conftest import TINY, write_scenario

from uav_ls_rl import cli
from uav_ls_rl.cli import build_parser, main
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.policy import QNetwork, QPolicy, save_policy
from uav_ls_rl.scenario import scenario_from_dict

#: Every option that takes a value, by what it is: a user file read (with the file name
#: looked for when the value is a folder), an output file, an output folder, or a value.
INPUTS = {("optimal", "--scenario"): None, ("plot", "--scenario"): None,
          ("plan", "--scenario"): None, ("sweep", "--spec"): None,
          ("train", "--scenario"): None, ("train", "--config"): None,
          ("train", "--resume"): "checkpoint.pt",
          ("evaluate", "--scenario"): None, ("evaluate", "--weights"): "policy.pt",
          ("demo", "--scenario"): None, ("demo", "--weights"): "policy.pt",
          ("demo", "--world"): None,
          ("adapt", "--scenario"): None, ("adapt", "--world"): None,
          ("adapt", "--weights"): "policy.pt", ("adapt", "--resume"): "adapt_checkpoint.pt"}
OUTPUT_FILES = {("optimal", "--plot"), ("plan", "--plot"), ("evaluate", "--plot"),
                ("plot", "--out"),
                ("demo", "--out"), ("demo", "--record"), ("demo", "--save-weights"),
                ("demo", "--report")}
OUTPUT_FOLDERS = {("train", "--out"), ("adapt", "--out"), ("sweep", "--out")}
#: Outputs whose command checks them itself, after its missions (none left).
CHECKED_BY_THEIR_COMMAND: set = set()
VALUES = {"--episodes", "--time-limit", "--stop-ratio", "--seed", "--preset", "--set",
          "--checkpoint-every", "--namespace", "--step-period", "--domain-id", "--timeout",
          "--missions", "--method", "--address", "--num-cpus", "--planner"}
#: Seconds a refusal may take in process (a blocked read would take for ever).
HANG_S = 60


def _options():
    """``(command, option)`` of every option of every subcommand that takes a value."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command, subparser in sub.choices.items():
        for action in subparser._actions:
            if action.option_strings and action.nargs != 0:
                yield command, max(action.option_strings, key=len)


@contextlib.contextmanager
def _no_hang(seconds=HANG_S):
    def hung(signum, frame):
        raise AssertionError(f"no answer within {seconds} s: a blocking read?")
    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _one_line_exit_2(capsys, argv, fragments):
    capsys.readouterr()
    with _no_hang():
        code = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2, (argv, captured)
    assert "\n" not in err and err.startswith(f"uav-ls-rl {argv[0]}: error:"), err
    assert any(f in err for f in fragments), (argv, err)
    return captured


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A tiny scenario, weights for it, and the bases each subcommand runs with."""
    folder = tmp_path_factory.mktemp("cli")
    scenario = write_scenario(folder, TINY, "tiny.yaml")
    weights = folder / "w.pt"
    spec = folder / "sweep.yaml"
    spec.write_text("families: [{name: paper_random, count: 1}]\nmethods: [optimal]\n"
                    "seeds: [0]\n")
    model = MissionModel(scenario_from_dict(TINY))
    save_policy(weights, QNetwork(model.num_points + 2, (8,)),
                {"scenario_hash": model.scenario.content_hash, "encoding": "onehot",
                 "shield": True})
    s, w, out = str(scenario), str(weights), folder / "outputs"
    bases = {
        "optimal": ["optimal", "--scenario", s],
        "plan": ["plan", "--scenario", s],
        "sweep": ["sweep", "--spec", str(spec), "--out", str(out / "sweep")],
        "plot": ["plot", "--scenario", s, "--out", str(out / "p.png")],
        "train": ["train", "--scenario", s, "--out", str(out / "run"), "--episodes", "100000",
                  "--no-progress"],
        "evaluate": ["evaluate", "--scenario", s, "--weights", w],
        "demo": ["demo", "--scenario", s, "--weights", w, "--out", str(out / "d.png")],
        "demo --learn": ["demo", "--learn", "--scenario", s, "--weights", w, "--out",
                         str(out / "d.png")],
        "adapt": ["adapt", "--scenario", s, "--world", s, "--weights", w, "--missions", "1"],
    }
    return folder, bases


def _argv(bases, command, option, value):
    base = bases["demo --learn" if (command, option) in {("demo", "--world"),
                                                         ("demo", "--save-weights")}
                 else command]
    argv = list(base)
    if option in argv:
        argv[argv.index(option) + 1] = str(value)
    else:
        argv += [option, str(value)]
    return argv


def test_every_option_is_classified():
    unclassified = [(c, o) for c, o in _options() if (c, o) not in INPUTS
                    and (c, o) not in OUTPUT_FILES and (c, o) not in OUTPUT_FOLDERS
                    and o not in VALUES]
    assert unclassified == [], "say what these options are: input, output or value"
    assert set(INPUTS) | OUTPUT_FILES | OUTPUT_FOLDERS <= set(_options())


def _specials(folder, suffix=""):
    """A FIFO and /dev/zero (the device itself, or a link to it with ``suffix``)."""
    fifo = folder / f"fifo{suffix}"
    os.mkfifo(fifo)
    if not suffix:
        return [fifo, "/dev/zero"]
    zero = folder / f"zero{suffix}"
    zero.symlink_to("/dev/zero")
    return [fifo, zero]


@pytest.mark.parametrize("command,option", sorted(INPUTS))
def test_every_user_file_goes_through_the_one_reader(files, tmp_path, capsys, command, option):
    folder, bases = files
    inside = INPUTS[(command, option)]
    for special in _specials(tmp_path):
        value = special
        if inside is not None:   # the folder form: the special file where the file goes
            value = tmp_path / f"dir_{os.path.basename(special)}"
            value.mkdir()
            (value / inside).symlink_to(special)
        start = time.monotonic()
        _one_line_exit_2(capsys, _argv(bases, command, option, value), ["not a regular file"])
        assert time.monotonic() - start < HANG_S
    assert not (folder / "outputs").exists(), "a refused run leaves no folder behind"


@pytest.mark.parametrize("command,option",
                         sorted((OUTPUT_FILES | OUTPUT_FOLDERS) - CHECKED_BY_THEIR_COMMAND))
def test_every_unwritable_output_is_refused_in_one_line(files, tmp_path, capsys, command,
                                                        option):
    folder, bases = files
    is_folder = (command, option) in OUTPUT_FOLDERS
    values = _specials(tmp_path, ".mcap")
    if not is_folder:
        values.append(tmp_path / "folder.mcap")
        values[-1].mkdir()
    for value in values:
        captured = _one_line_exit_2(capsys, _argv(bases, command, option, value),
                                    ["not a regular file", "is a folder", "not a folder"])
        assert captured.out == "", "refused before any work"
    assert not (folder / "outputs").exists()


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_argparse_errors_are_one_line_for_every_subcommand(capsys, command):
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    actions = sub.choices[command]._actions
    cases = [[command, "--no-such-option"], [command, "--scenario"]]
    for action in actions:
        if action.type in (int, float):
            cases += [[command, action.option_strings[0], "x"],
                      [command, action.option_strings[0], "9" * 5000]]
        elif action.choices:
            cases.append([command, action.option_strings[0], "no-such-choice"])
    if any(a.required for a in actions):
        cases.append([command])
    for argv in cases:   # argparse's refusal, or the command's own (a float of 5000 nines)
        capsys.readouterr()
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        err = capsys.readouterr().err
        assert code == 2, argv
        assert err.count("\n") == 1 and err.startswith(f"uav-ls-rl {command}: error:"), err
        assert len(err) <= cli.MAX_ERROR_CHARS + 60


@pytest.mark.parametrize("extra,fragment", [
    (["--seed", "-1"], "--seed must be in"), (["--seed", str(2 ** 31)], "--seed must be in"),
    (["--seed", str(10 ** 30)], "--seed must be in"), (["--timeout", "0"], "--timeout"),
    (["--timeout", "nan"], "--timeout"),
    (["--learn", "--missions", "0"], "--missions must be in"),
    (["--learn", "--missions", "1000000"], "--missions must be in"),
    (["--learn", "--save-weights", "/proc/no/such/policy.pt"], "cannot write"),
    (["--learn", "--record", "x.mcap"], "--record applies to the one-mission demo"),
    (["--learn", "--step-period", "0.1"], "--step-period applies"),
    (["--missions", "3"], "need --learn"),
])
def test_demo_refuses_its_own_bad_values_before_any_node_starts(files, tmp_path, capsys,
                                                                extra, fragment):
    _, bases = files
    argv = [a for a in bases["demo"]] + extra
    start = time.monotonic()
    captured = _one_line_exit_2(capsys, argv, [fragment])
    assert captured.out == "", "nothing started, nothing printed"
    assert time.monotonic() - start < 30


@pytest.mark.parametrize("key,value", [("shield", "no"), ("shield", 1), ("dueling", "yes"),
                                       ("shield", None)])
def test_booleans_of_the_weights_metadata_must_be_real_booleans(files, tmp_path, key, value):
    folder, _ = files
    payload = torch.load(folder / "w.pt", weights_only=True)
    payload["metadata"][key] = value
    torch.save(payload, tmp_path / "w.pt")
    with pytest.raises(UserError, match=f"{key} must be true or false"):
        QPolicy.load(tmp_path / "w.pt", scenario_from_dict(TINY))


def test_an_optimum_of_zero_is_reported_as_such(tmp_path, capsys):
    empty = dict(TINY, name="empty", users_m=[])
    path = write_scenario(tmp_path, empty, "empty.yaml")
    model = MissionModel(scenario_from_dict(empty))
    weights = tmp_path / "w.pt"
    save_policy(weights, QNetwork(model.num_points + 2, (8,)),
                {"scenario_hash": model.scenario.content_hash, "encoding": "onehot",
                 "shield": True})
    capsys.readouterr()
    assert main(["evaluate", "--scenario", str(path), "--weights", str(weights)]) == 0
    text = capsys.readouterr().out
    assert "the optimum collects 0 bit/Hz" in text and "% of the optimum" not in text
    assert main(["evaluate", "--scenario", str(path), "--weights", str(weights),
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["optimal"] == 0 and report["ratio"] is None
    assert main(["train", "--scenario", str(path), "--out", str(tmp_path / "run"),
                 "--episodes", "10", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "the optimum collects 0 bit/Hz" in text and "% of the optimum" not in text


@pytest.mark.parametrize("extra", [["--record", "x.mcap"],
                                   ["--namespace", "uav1"], ["--no-shield"],
                                   ["--step-period", "0.1"], ["--learn"]])
def test_the_fleet_demo_refuses_the_one_uav_options(capsys, tmp_path, extra):
    """Before any node starts: one line, exit 2, nothing printed or written."""
    fleet = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fleet_two.yaml")
    argv = ["demo", "--scenario", fleet, "--out", str(tmp_path / "f.png"), *extra]
    captured = _one_line_exit_2(capsys, argv, [f"{extra[0]} applies to a one-UAV demo"])
    assert captured.out == "" and not (tmp_path / "f.png").exists()


@pytest.fixture(scope="module")
def crossing_weights(tmp_path_factory):
    """Untrained fleet weights of another fleet than ``fleet_two`` (the 3 x 3 crossing)."""
    from test_fleet_learn import CROSSING

    from uav_ls_rl.fleet import FleetModel
    from uav_ls_rl.fleet_env import FleetObservation
    from uav_ls_rl.fleet_learn import FLEET_DEFAULT, save_fleet_policy
    from uav_ls_rl.scenario import fleet_from_dict
    fleet = fleet_from_dict(CROSSING)
    path = tmp_path_factory.mktemp("fleet_weights") / "crossing.pt"
    network = QNetwork(FleetObservation(FleetModel(fleet)).obs_size, (8,))
    save_fleet_policy(path, network, fleet, FLEET_DEFAULT, {"episodes": 0})
    return path


def test_the_fleet_demo_refuses_bad_weights_and_planners(files, crossing_weights, capsys,
                                                         tmp_path):
    """Single-UAV weights, another fleet's, a plan beside weights, an unknown plan: one line."""
    _, bases = files
    single = bases["demo"][bases["demo"].index("--weights") + 1]
    fleet = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fleet_two.yaml")
    base = ["demo", "--scenario", fleet, "--out", str(tmp_path / "f.png")]
    for extra, message in [
            (["--weights", single], "single-UAV weights; scenario 'fleet_two' is a fleet of 2"),
            (["--weights", str(crossing_weights)], "trained for scenario 'crossing'"),
            (["--weights", str(crossing_weights), "--planner", "joint"],
             "--planner: a fleet given --weights flies its learned policy"),
            (["--planner", "best"], "planner 'best': must be one of priority, joint")]:
        captured = _one_line_exit_2(capsys, base + extra, [message])
        assert captured.out == "" and not (tmp_path / "f.png").exists()
    _one_line_exit_2(capsys, bases["demo"] + ["--planner", "joint"],
                     ["--planner applies to a fleet scenario"])
