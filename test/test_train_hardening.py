# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``train --config/--set`` within bounds, one network rule, finite runs, every output checked."""

from __future__ import annotations

import dataclasses
import os
import resource
import time

import pytest
import torch
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from uav_ls_rl import dqn, limits
from uav_ls_rl.cli import build_parser, main
from uav_ls_rl.commands import train
from uav_ls_rl.env import BatchedMissionEnv, observation_size
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.policy import QNetwork, QPolicy, parameter_count, save_policy
from uav_ls_rl.replay import NStepAccumulator
from uav_ls_rl.train_config import field_names


def _fails(capsys, argv, match, code=2):
    capsys.readouterr()
    assert main(argv) == code
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "\n" not in err and err.startswith(f"uav-ls-rl {argv[0]}: error:"), err
    assert match in err, err
    return err


def _train(path, out, *extra):
    return ["train", "--scenario", str(path), "--out", str(out), "--no-progress", *extra]


# --- --config goes through the one file reader ----------------------------------------------

def test_config_files_are_read_by_the_one_reader(tiny, tmp_path, capsys):
    path, _ = tiny
    out = tmp_path / "never"
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    huge = tmp_path / "huge.yaml"
    huge.write_text("num_envs: 4\n" + "#" * limits.MAX_FILE_BYTES)
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text('a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x", "x"]\n' + "".join(
        f"{k}: &{k} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, k in zip("abcdefg", "bcdefgh")))
    for config, fragment in [(fifo, "not a regular file"), ("/dev/zero", "not a regular file"),
                             (huge, "above the limit"), (tmp_path, "not a regular file"),
                             (bomb, "YAML nodes")]:
        start = time.monotonic()
        _fails(capsys, _train(path, out, "--config", str(config)), fragment)
        assert time.monotonic() - start < 10
    _fails(capsys, _train(path, out, "--set", "hidden=&a [1, *a]"), "hidden: must be a")
    flow_bomb = "[&a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1], " + ", ".join(
        f"&{k} [{', '.join([f'*{p}'] * 10)}]" for p, k in zip("abcdef", "bcdefg")) + "]"
    _fails(capsys, _train(path, out, "--set", f"hidden={flow_bomb}"), "YAML nodes")
    _fails(capsys, _train(path, out, "--set", "num_envs=1" + "0" * 5000), "too long to read")
    assert not out.exists()


# --- every integer hyperparameter has a range ----------------------------------------------

def test_every_integer_hyperparameter_has_a_range():
    ints = [f.name for f in dataclasses.fields(dqn.DqnConfig)
            if type(getattr(dqn.DEFAULT, f.name)) is int]
    assert sorted(ints) == sorted(limits.TRAINING_INT_RANGES)
    for preset in (dqn.DEFAULT, dqn.PAPER, dqn.FINE):
        for name, (low, high) in limits.TRAINING_INT_RANGES.items():
            assert low <= getattr(preset, name) <= high, (preset.preset, name)


@pytest.mark.parametrize("name", sorted(limits.TRAINING_INT_RANGES))
def test_integers_outside_their_range_are_refused_by_name(tiny, tmp_path, capsys, name):
    path, _ = tiny
    low, high = limits.TRAINING_INT_RANGES[name]
    for value in (low - 1, high + 1, 10 ** 400):
        _fails(capsys, _train(path, tmp_path / "never", "--set", f"{name}={value}"),
               f"{name}: must be in {low:,}..{high:,}")
    assert not (tmp_path / "never").exists()


def test_the_memory_estimate_names_the_key_before_anything_is_written(tiny, tmp_path, capsys):
    path, _ = tiny
    out = tmp_path / "never"
    err = _fails(capsys, _train(path, out, "--set", "hidden=[2000, 2000, 2000]", "--set",
                                "batch_size=65536"), "batch_size: implies about")
    assert "of training memory, above the limit 4.0 GiB" in err
    _fails(capsys, _train(path, out, "--set", "learning_starts=5000", "--set",
                          "buffer_size=4000"), "learning_starts: 5,000 is above buffer_size")
    assert not out.exists(), "no folder, no TensorBoard file"


@pytest.mark.parametrize("name,value", [("reward_divisor", "1e-300"),
                                        ("off_grid_penalty", "1e308"),
                                        ("failed_return_penalty", "1e31"),
                                        ("landing_bonus", "3e38")])
def test_rewards_that_would_overflow_are_refused_at_start(tiny, tmp_path, capsys, name, value):
    path, _ = tiny
    _fails(capsys, _train(path, tmp_path / "never", "--set", f"{name}={value}"),
           f"{name}: gives a reward of")
    assert not (tmp_path / "never").exists()


def test_a_checkpoint_that_resume_could_not_read_is_refused(tiny):
    _, scenario = tiny
    model = MissionModel(scenario)
    obs = observation_size(model, "onehot")
    cfg = dataclasses.replace(dqn.DEFAULT, buffer_size=10_000_000, hidden=(4096, 3990))
    parameters = parameter_count(obs, cfg.hidden)
    assert 4 * parameters <= limits.MAX_WEIGHTS_BYTES - limits.WEIGHTS_METADATA_BYTES
    with pytest.raises(UserError, match="buffer_size: implies a checkpoint of about"):
        limits.check_training_memory(cfg, obs, parameters, 3)
    limits.check_training_memory(dataclasses.replace(cfg, buffer_size=1_000_000), obs,
                                 parameters, 3)


def test_a_resumed_checkpoint_with_an_out_of_range_config_is_refused(tiny, tmp_path, capsys):
    path, _ = tiny
    out = tmp_path / "run"
    assert main(_train(path, out, "--episodes", "40")) == 0
    saved = torch.load(out / "checkpoint.pt", weights_only=True)
    saved["config"]["buffer_size"] = 10 ** 12
    torch.save(saved, out / "checkpoint.pt")
    _fails(capsys, ["train", "--scenario", str(path), "--resume", str(out), "--episodes",
                    "80"], "buffer_size: must be in")


# --- one rule for what a network may be ----------------------------------------------------

@pytest.mark.parametrize("hidden", [[5000], [10] * 9, [4096, 4096], [0, 10]])
def test_the_trainer_refuses_every_network_the_loader_refuses(tiny, tmp_path, capsys, hidden):
    path, scenario = tiny
    out = tmp_path / "never"
    err = _fails(capsys, _train(path, out, "--set", f"hidden={hidden}"), "hidden")
    assert not out.exists()
    # The loader's refusal of a file that claims this shape gives the same reason.
    weights = tmp_path / "w.pt"
    save_policy(weights, QNetwork(27, (4,)), {"scenario_hash": scenario.content_hash,
                                              "encoding": "onehot", "shield": True})
    payload = torch.load(weights, weights_only=True)
    payload["metadata"]["hidden"] = hidden
    torch.save(payload, weights)
    with pytest.raises(UserError, match="corrupt weights file") as refused:
        QPolicy.load(weights, scenario)
    if 0 not in hidden:   # the trainer's range check comes first for a zero width
        reason = str(refused.value).split("(", 1)[1].split(")")[0]
        assert reason.split(" need ")[0] in err


def test_the_largest_admitted_network_trains_and_loads(tiny, tmp_path):
    path, scenario = tiny
    out = tmp_path / "big"
    assert main(_train(path, out, "--episodes", "1", "--set", "hidden=[4096, 3900]",
                       "--set", "num_envs=1", "--set", "learning_starts=100000")) == 0
    policy = QPolicy.load(out / "policy.pt", scenario)
    assert policy.network.hidden == (4096, 3900)


# --- a diverged run stops; nothing NaN is saved or reported --------------------------------

_DIVERGE = ("--set", "learning_rate=1e300", "--set", "learning_starts=200", "--set",
            "eval_every_episodes=20", "--episodes", "400")


def test_a_diverged_run_stops_and_keeps_the_last_finite_checkpoint(tiny, tmp_path, capsys):
    path, scenario = tiny
    out = tmp_path / "diverged"
    err = _fails(capsys, _train(path, out, *_DIVERGE, "--checkpoint-every", "0.001"),
                 "training diverged after", code=1)
    assert "is the last finite checkpoint" in err
    assert capsys.readouterr().out == ""
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith("events.")) == [
        "checkpoint.pt"]
    saved = torch.load(out / "checkpoint.pt", weights_only=True)
    for key in ("q_network", "target_network"):
        assert all(torch.isfinite(t).all() for t in saved["state"][key].values())
    assert f"({saved['state']['episodes']} missions)" in err


def test_a_run_that_diverges_before_any_checkpoint_writes_no_weights(tiny, tmp_path, capsys):
    path, _ = tiny
    out = tmp_path / "diverged"
    err = _fails(capsys, _train(path, out, *_DIVERGE), "training diverged after", code=1)
    assert "the loss is nan" in err and "no checkpoint had been written" in err
    assert "%" not in err
    assert [p.name for p in out.iterdir() if not p.name.startswith("events.")] == []


@pytest.mark.parametrize("which", ["q_network", "target_network"])
def test_weights_that_are_not_finite_are_never_flown_or_saved(tiny, which):
    _, scenario = tiny
    model = MissionModel(scenario)
    state = dqn.new_state(model, dqn.DEFAULT, 0)
    with torch.no_grad():
        getattr(state, which).layers[0].weight[0, 0] = float("nan")
    with pytest.raises(dqn.TrainingDiverged, match="layers.0.weight holds NaN"):
        dqn.check_finite(model, dqn.DEFAULT, state)
    if which == "q_network":   # the greedy check flies the network only
        with pytest.raises(dqn.TrainingDiverged):
            dqn.greedy_check(model, dqn.DEFAULT, state, 100.0, 0.0)
        assert state.greedy == [] and state.best_state is None
    else:
        dqn.greedy_check(model, dqn.DEFAULT, state, 100.0, 0.0)
        assert len(state.greedy) == 1


# --- every output inside --out is checked before the work ----------------------------------

@pytest.mark.parametrize("name", train.OUTPUTS)
def test_a_folder_in_the_place_of_an_output_file_is_refused_at_start(tiny, tmp_path, capsys,
                                                                     name):
    path, _ = tiny
    out = tmp_path / "run"
    (out / name).mkdir(parents=True)
    start = time.monotonic()
    _fails(capsys, _train(path, out, "--episodes", "100000"), f"--out file {name} is a folder")
    assert time.monotonic() - start < 20
    assert sorted(p.name for p in out.iterdir()) == [name]


# --- random --set: a valid run start or one line, quickly, in bounded memory ---------------

_KEYS = st.one_of(st.sampled_from(field_names()),
                  st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12))
_VALUES = st.one_of(
    st.integers(-3, 70_000).map(str), st.integers(-10 ** 30, 10 ** 30).map(str),
    st.sampled_from(["0", "1", "4096", "10000000", "true", "false", "no", "null", "", "~",
                     "1e300", "1e-300", "-1e300", ".inf", ".nan", "0.5", "1.0", "2",
                     "onehot", "fourier", "paper", "fine", "default", "pixels", "[]",
                     "[4096, 4096]", "[4096, 3900]", "[1]", "[0]", "[-3]", "[1.5]",
                     "{a: 1}", "&a [*a]", "[", "1" + "0" * 5000]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.lists(st.integers(-5, 6000), max_size=10).map(str),
    st.text(max_size=20))


def _typed_value(name):
    """Values of the field's own type, in and around its range."""
    default = getattr(dqn.DEFAULT, name)
    if isinstance(default, bool):
        return st.sampled_from(["true", "false", "no", "1"])
    if isinstance(default, int):
        low, high = limits.TRAINING_INT_RANGES[name]
        return st.one_of(st.integers(low - 1, min(high, 5000)),
                         st.integers(low, high + 1)).map(str)
    if isinstance(default, float):
        return st.floats(-0.1, 1e4).map(repr)
    if isinstance(default, tuple):
        return st.lists(st.integers(0, 4200), min_size=1, max_size=9).map(str)
    return st.sampled_from(["onehot", "paper", "fourier", "default", "fine", "x"])


_TYPED = st.sampled_from(field_names()).flatmap(
    lambda name: st.tuples(st.just(name), _typed_value(name)))
_ASSIGNMENTS = st.lists(st.one_of(_TYPED, _TYPED, st.tuples(_KEYS, _VALUES)), min_size=1,
                        max_size=3)
MAX_RUN_START_CPU_S = 2.0
MAX_RSS_GROWTH_KB = 2 * 1024 * 1024


def _start(model, cfg):
    """What a run allocates when it starts."""
    state = dqn.new_state(model, cfg, 0)
    BatchedMissionEnv(model, cfg.num_envs, rates="sampled", encoding=cfg.encoding,
                      rewards=dqn.reward_config(model, cfg), seed=0)
    NStepAccumulator(cfg.num_envs, cfg.n_step, cfg.gamma)
    return state


@pytest.fixture(scope="module")
def warm(tiny):
    """One run start first: the first use of torch's optimizer and the rate tables is slow."""
    model = MissionModel(tiny[1])
    _start(model, dqn.DEFAULT)
    return model


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(assignments=_ASSIGNMENTS)
def test_random_assignments_start_a_run_or_are_refused_in_one_line(tiny, warm, tmp_path,
                                                                   assignments):
    path, _ = tiny
    model = warm
    before_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    argv = ["train", "--scenario", str(path), "--out", str(tmp_path / "run")]
    for key, value in assignments:
        argv += ["--set", f"{key}={value}"]
    start = time.process_time()
    args = build_parser().parse_args(argv)
    try:
        cfg = train.start_config(args, model)
    except UserError as exc:
        message = str(exc)
        assert message and "\n" not in message and len(message) < 400, message
        event("refused")
    else:
        event("started")
        state = _start(model, cfg)
        assert state.buffer.capacity == cfg.buffer_size
        del state
    assert time.process_time() - start < MAX_RUN_START_CPU_S, assignments
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before_kb
    assert grown < MAX_RSS_GROWTH_KB, assignments
    assert not (tmp_path / "run").exists()
