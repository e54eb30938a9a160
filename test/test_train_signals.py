# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Signals and kills during training: real signals to a real ``uav-ls-rl train`` process.

Every case ends in a run that ``--resume`` continues, with a checkpoint never older than
``metrics.csv`` and ``policy.pt``. The waits are for events (a checkpoint on disk, a line
on stderr, the process ending), never for a length of time.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml
from conftest import TINY
from nodes_support import interrupt_when, wait_for

from uav_ls_rl.cli import main
from uav_ls_rl.policy import read_metadata

#: Generous bounds for a loaded machine; each wait ends as soon as its event happens.
EVENT_TIMEOUT_S = 120.0


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    return path


def _train(scenario: Path, out: Path, *extra: str) -> subprocess.Popen:
    script = Path(sys.executable).parent / "uav-ls-rl"
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "uav_ls_rl.cli"]
    return subprocess.Popen(
        cmd + ["train", "--scenario", str(scenario), "--out", str(out), "--episodes",
               "100000000", "--time-limit", "3600", "--checkpoint-every", "0.05",
               "--no-progress", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _checkpoint_episodes(out: Path) -> int:
    try:
        return int(torch.load(out / "checkpoint.pt", weights_only=True)["state"]["episodes"])
    except (FileNotFoundError, EOFError, RuntimeError):
        return 0


def _wait_training(out: Path, proc: subprocess.Popen, episodes: int = 1) -> int:
    """Wait until a periodic checkpoint with at least ``episodes`` episodes is on disk."""
    def ready() -> int:
        assert proc.poll() is None, f"train ended early: {proc.communicate()[1][-2000:]}"
        done = _checkpoint_episodes(out)
        return done if done >= episodes else 0
    return wait_for(ready, EVENT_TIMEOUT_S, "a periodic checkpoint", step=0.05)


def _wait_stderr(proc: subprocess.Popen, fragment: str) -> str:
    seen = ""
    while fragment not in seen:
        line = proc.stderr.readline()
        assert line, f"train ended before printing {fragment!r}: {seen}"
        seen += line
    return seen


def _assert_consistent_and_resumable(scenario: Path, out: Path) -> None:
    """Checkpoint not older than metrics.csv and policy.pt; --resume continues the run."""
    episodes = _checkpoint_episodes(out)
    assert episodes > 0
    with open(out / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows and int(rows[-1]["episode"]) <= episodes
    assert read_metadata(out / "policy.pt")["training"]["episodes"] <= episodes
    assert not (out / ".lock").exists()
    assert main(["train", "--scenario", str(scenario), "--resume", str(out), "--episodes",
                 str(episodes + 20), "--no-progress"]) == 0
    assert read_metadata(out / "policy.pt")["training"]["episodes"] >= episodes + 20


@pytest.mark.parametrize("signum,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stop_signal_saves_everything_and_exits_128_plus_signal(
        tiny, tmp_path, signum, code):
    out = tmp_path / "run"
    proc = _train(tiny, out)

    def training():
        assert _wait_training(out, proc) > 0

    stdout, stderr = interrupt_when(proc, training, signum, EVENT_TIMEOUT_S)
    assert proc.returncode == code, stderr
    assert "interrupted: continue with" in stdout and "Traceback" not in stderr
    _assert_consistent_and_resumable(tiny, out)


@pytest.mark.parametrize("first,storm", [(signal.SIGINT, signal.SIGINT),
                                         (signal.SIGTERM, signal.SIGINT),
                                         (signal.SIGINT, signal.SIGTERM)])
def test_more_signals_while_saving_do_not_corrupt_the_run(tiny, tmp_path, first, storm):
    """After the first signal, signals keep coming until the process ends."""
    out = tmp_path / "run"
    proc = _train(tiny, out)
    sent = 0
    try:
        _wait_training(out, proc)
        proc.send_signal(first)
        _wait_stderr(proc, "stopping at the next consistent point")
        while True:
            try:
                proc.send_signal(storm)
                sent += 1
                proc.wait(timeout=0.005)
                break
            except subprocess.TimeoutExpired:
                continue
        stdout, stderr = proc.communicate(timeout=EVENT_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert sent > 1
    assert proc.returncode == 128 + first, stderr
    assert "Traceback" not in stderr
    _assert_consistent_and_resumable(tiny, out)


def test_a_killed_run_resumes_from_its_periodic_checkpoint(tiny, tmp_path):
    out = tmp_path / "run"
    proc = _train(tiny, out)
    try:
        first = _wait_training(out, proc, episodes=1)
        later = _wait_training(out, proc, episodes=first + 1)   # checkpoints keep coming
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=EVENT_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert later > first
    assert (out / ".lock").exists()   # left behind by the dead run: taken over below
    episodes = _checkpoint_episodes(out)
    assert main(["train", "--scenario", str(tiny), "--resume", str(out), "--episodes",
                 str(episodes + 20), "--no-progress"]) == 0
    assert read_metadata(out / "policy.pt")["training"]["episodes"] >= episodes + 20


def test_a_second_run_into_the_same_folder_is_refused(tiny, tmp_path, capsys):
    out = tmp_path / "run"
    proc = _train(tiny, out)
    try:
        _wait_training(out, proc)
        capsys.readouterr()
        assert main(["train", "--scenario", str(tiny), "--out", str(out), "--episodes", "5",
                     "--no-progress"]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "in use by another run" in err and str(proc.pid) in err
        second = _train(tiny, out)
        _, second_err = second.communicate(timeout=EVENT_TIMEOUT_S)
        assert second.returncode == 2 and f"PID {proc.pid}" in second_err
        assert proc.poll() is None   # the first run goes on
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=EVENT_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143
    _assert_consistent_and_resumable(tiny, out)
