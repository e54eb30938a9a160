# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Checkpoints: every TrainState field is saved and restored; earlier formats still resume.

``test/data/checkpoint_format1.pt`` is a checkpoint of the TINY scenario written by the
format-1 writer (counters in a mapping of their own), kept to hold that format readable.
"""

from __future__ import annotations

import dataclasses
import io
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY

from uav_ls_rl import checkpoint, dqn
from uav_ls_rl.cli import main
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import scenario_from_dict

FORMAT_1 = Path(__file__).parent / "data" / "checkpoint_format1.pt"


@pytest.fixture(scope="module")
def model():
    return MissionModel(scenario_from_dict(TINY))


def _small():
    return dataclasses.replace(dqn.DEFAULT, num_envs=4, hidden=(8,), buffer_size=600,
                               learning_starts=64, batch_size=16, eval_every_episodes=10)


def _through_bytes(saved: dict) -> dict:
    data = io.BytesIO()
    torch.save(saved, data)
    data.seek(0)
    return torch.load(data, weights_only=True)


def _same(a, b) -> bool:
    """Equal values of one TrainState field (networks, buffers and generators by content)."""
    if isinstance(a, torch.nn.Module):
        return all(torch.equal(a.state_dict()[k], v) for k, v in b.state_dict().items())
    if isinstance(a, torch.optim.Optimizer):
        return str(a.state_dict()) == str(b.state_dict())
    if isinstance(a, checkpoint.ReplayBuffer):
        return a.size == b.size and a.cursor == b.cursor and all(
            np.array_equal(getattr(a, k)[:a.size], getattr(b, k)[:b.size])
            for k in ("point", "spent", "action", "ret", "discount"))
    if isinstance(a, np.random.Generator):
        return a.bit_generator.state == b.bit_generator.state
    if isinstance(a, dict) and a and isinstance(next(iter(a.values())), torch.Tensor):
        return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    return str(a) == str(b)    # str: nan losses in the rows


def q_sum(network) -> float:
    return float(sum(p.detach().double().sum() for p in network.parameters()))


def test_every_field_of_the_state_round_trips(model):
    optimal, _ = optimal_mission(model)
    cfg = _small()
    state = dqn.new_state(model, cfg, 2)
    dqn.train(model, cfg, state, optimal_data=optimal.collected_data, episodes=20)
    state.stages.append((5, 0, 0.0, 1.0))
    saved = _through_bytes(checkpoint.checkpoint_dict(state, cfg, "hash"))
    names = [f.name for f in dataclasses.fields(checkpoint.TrainState)]
    assert list(saved["state"]) == names
    cfg2, again = checkpoint.state_from_checkpoint(model, saved)
    assert cfg2 == cfg
    differ = [n for n in names if not _same(getattr(state, n), getattr(again, n))]
    assert differ == []
    again.episodes += 1     # and the check above would see a field that did not come back
    assert not _same(state.episodes, again.episodes)


def test_a_format_1_checkpoint_resumes_as_it_was_written(model):
    raw = torch.load(FORMAT_1, weights_only=True)
    assert raw["format_version"] == 1 and "counters" in raw
    cfg, old = checkpoint.state_from_checkpoint(model, raw)
    assert cfg == _small()
    assert {k: getattr(old, k) for k in raw["counters"]} == raw["counters"]
    assert old.best_score == raw["counters"]["best_ratio"] and old.stages == []
    assert str(old.metrics) == str([tuple(r) for r in raw["metrics"]])
    assert _same(old.buffer, checkpoint.ReplayBuffer.from_state_dict(raw["buffer"]))
    # Written again in format 2 and read back, it continues exactly as the format-1 one.
    saved = _through_bytes(checkpoint.checkpoint_dict(old, cfg, raw["scenario_hash"]))
    _, new = checkpoint.state_from_checkpoint(model, saved)
    runs, target = [], old.episodes + 12
    for state, source in ((old, raw), (new, saved)):
        torch.set_rng_state(source["torch_rng"])
        dqn.train(model, cfg, state, optimal_data=1.0, episodes=target)
        runs.append(([r[:2] + r[3:7] for r in state.metrics],       # all but the wall-clock
                     [r[:2] + r[3:] for r in state.greedy], state.gradient_steps,
                     q_sum(state.q_network)))
    assert runs[0] == runs[1] and len(old.metrics) >= len(raw["metrics"]) + 12


def test_the_command_resumes_a_format_1_checkpoint(tiny, tmp_path):
    path, _ = tiny
    out = tmp_path / "run"
    out.mkdir()
    shutil.copy(FORMAT_1, out / "checkpoint.pt")
    before = torch.load(FORMAT_1, weights_only=True)["counters"]["episodes"]
    assert main(["train", "--scenario", str(path), "--resume", str(out), "--episodes",
                 str(before + 10), "--no-progress"]) == 0
    saved = torch.load(out / "checkpoint.pt", weights_only=True)
    assert saved["format_version"] == checkpoint.FORMAT_VERSION
    assert saved["state"]["episodes"] >= before + 10
    assert [row[0] for row in saved["state"]["metrics"]] == list(
        range(1, saved["state"]["episodes"] + 1))


def test_a_newer_format_is_refused_in_one_line(tiny, tmp_path, capsys):
    path, _ = tiny
    out = tmp_path / "run"
    out.mkdir()
    torch.save(dict(torch.load(FORMAT_1, weights_only=True), format_version=3),
               out / "checkpoint.pt")
    capsys.readouterr()
    assert main(["train", "--scenario", str(path), "--resume", str(out), "--episodes", "40",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "checkpoint format 3 is not one this version" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint.pt"]
