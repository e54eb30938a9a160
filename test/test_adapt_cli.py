# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl adapt`` on bad values, unusable outputs and stop signals (real processes)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import write_scenario
from nodes_support import interrupt_when
from test_adapt import NOMINAL, TRUE, untrained_weights

from uav_ls_rl.cli import main
from uav_ls_rl.limits import MAX_ADAPT_MISSIONS
from uav_ls_rl.scenario import scenario_from_dict

#: Generous bound for a loaded machine; the waits end as soon as their event happens.
EVENT_TIMEOUT_S = 300.0


@pytest.fixture
def pair(tmp_path):
    nominal = write_scenario(tmp_path, NOMINAL, "nominal.yaml")
    true = write_scenario(tmp_path, TRUE, "true.yaml")
    return nominal, true, untrained_weights(tmp_path / "w.pt", scenario_from_dict(NOMINAL))


def _adapt(pair, *extra: str) -> list[str]:
    nominal, true, weights = pair
    return ["adapt", "--scenario", str(nominal), "--world", str(true), "--weights",
            str(weights), *extra]


@pytest.mark.parametrize("extra, fragment", [
    (["--missions", "2", "--seed", "-1"], "--seed must be in 0..2**63-1"),
    (["--missions", "2", "--seed", str(2 ** 64)], "--seed must be in 0..2**63-1"),
    (["--missions", "2", "--seed", "9" * 400], "an integer of about"),
    (["--missions", "0"], f"--missions must be in 1..{MAX_ADAPT_MISSIONS:,}"),
    (["--missions", str(MAX_ADAPT_MISSIONS + 1)], "--missions must be in"),
    (["--missions", "-5"], "--missions must be in"),
    ([], "--missions K is required"),
])
def test_bad_values_are_one_line_and_exit_2(pair, tmp_path, capsys, extra, fragment):
    out = tmp_path / "out"
    code = main(_adapt(pair, *extra, "--out", str(out)))
    captured = capsys.readouterr()
    assert code == 2
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0] and "Traceback" not in captured.err
    assert "mission 1" not in captured.out and not out.exists()


@pytest.mark.parametrize("name", ["policy.pt", "adapt.png", "adapt_checkpoint.pt"])
def test_each_output_is_checked_before_any_mission(pair, tmp_path, capsys, name):
    out = tmp_path / "out"
    (out / name).mkdir(parents=True)        # a folder where the file must go
    code = main(_adapt(pair, "--missions", "2", "--out", str(out)))
    captured = capsys.readouterr()
    assert code == 2
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and "is a folder" in err[0]
    assert captured.out == ""               # not one mission flown
    assert sorted(p.name for p in out.iterdir()) == [name]


def _start(pair, out: Path, missions: int) -> subprocess.Popen:
    script = Path(sys.executable).parent / "uav-ls-rl"
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "uav_ls_rl.cli"]
    return subprocess.Popen(cmd + _adapt(pair, "--missions", str(missions), "--seed", "3",
                                         "--out", str(out)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stop_signal_saves_the_learner_and_resume_flies_what_an_uninterrupted_run_flies(
        pair, tmp_path, capsys, signum, code):
    out = tmp_path / "out"
    missions = 5000        # far more than fly before the signal lands
    proc = _start(pair, out, missions)

    def first_mission_flown():
        line = proc.stdout.readline()
        assert line.startswith(f"mission 1/{missions}"), proc.communicate()[1][-2000:]

    stdout, stderr = interrupt_when(proc, first_mission_flown, signum, EVENT_TIMEOUT_S)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and "--resume" in stderr
    saved = torch.load(out / "adapt_checkpoint.pt", weights_only=True)
    flown = len(saved["flown"])
    assert 1 <= flown < missions and len(saved["measured"]) == flown
    assert (out / "policy.pt").is_file() and not (out / ".lock").exists()
    # Resume to flown + 2 missions; the same run uninterrupted flies the same missions.
    total = flown + 2
    assert main(["adapt", "--scenario", str(pair[0]), "--world", str(pair[1]), "--resume",
                 str(out), "--missions", str(total), "--json"]) == 0
    resumed = json.loads(capsys.readouterr().out)
    assert main(_adapt(pair, "--missions", str(total), "--seed", "3", "--json")) == 0
    straight = json.loads(capsys.readouterr().out)
    assert len(resumed["missions"]) == total
    assert resumed["missions"] == straight["missions"]
    assert resumed["final"]["ratio"] == pytest.approx(straight["final"]["ratio"], rel=1e-12)


def test_resume_refuses_another_world_or_seed(pair, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(_adapt(pair, "--missions", "1", "--seed", "3", "--out", str(out))) == 0
    capsys.readouterr()
    other = write_scenario(tmp_path, dict(TRUE, name="another_world", obstacles=[]),
                           "other.yaml")
    for extra, fragment in ((["--world", str(other)], "another --world"),
                            (["--world", str(pair[1]), "--seed", "4"], "--seed 4 does not")):
        code = main(["adapt", "--scenario", str(pair[0]), *extra, "--resume", str(out),
                     "--missions", "2"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and fragment in err[0]
