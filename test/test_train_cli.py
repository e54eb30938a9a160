# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Tests of ``uav-ls-rl train`` and ``uav-ls-rl evaluate``: outputs, resume, Ctrl-C, bad input."""

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml
from conftest import TINY

from uav_ls_rl import dqn
from uav_ls_rl.cli import main
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.policy import read_metadata
from uav_ls_rl.scenario import load_scenario


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny scenario file and a short default training run on it."""
    folder = tmp_path_factory.mktemp("run")
    scenario_file = folder / "tiny.yaml"
    scenario_file.write_text(yaml.safe_dump(TINY))
    out = folder / "out"
    code = main(["train", "--scenario", str(scenario_file), "--out", str(out),
                 "--episodes", "3000", "--stop-ratio", "0.99", "--seed", "1",
                 "--no-progress"])
    assert code == 0
    return scenario_file, out


def test_train_writes_every_output(trained):
    scenario_file, out = trained
    for name in ("policy.pt", "metrics.csv", "greedy.csv", "learning_curve.png",
                 "trajectory.png", "checkpoint.pt"):
        assert (out / name).stat().st_size > 0, name
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "temporary files left"
    with open(out / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert {"episode", "collected_data", "epsilon", "loss", "steps"} <= set(rows[0])
    assert [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    epsilons = [float(r["epsilon"]) for r in rows]
    assert epsilons[0] > epsilons[-1]
    meta = read_metadata(out / "policy.pt")
    scenario = load_scenario(scenario_file)
    assert meta["scenario_hash"] == scenario.content_hash
    assert (meta["encoding"], meta["shield"], meta["preset"]) == ("onehot", True, "default")
    assert meta["hidden"] == [100, 100] and meta["obs_size"] == 27
    assert meta["versions"]["torch"] == torch.__version__
    assert meta["config"] == dqn.DEFAULT.to_dict()
    assert meta["training"]["episodes"] == len(rows)
    assert meta["training"]["stopped"] == "ratio" and meta["training"]["ratio"] >= 0.99


def test_training_writes_tensorboard_scalars_matching_the_csv_tables(trained):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _, out = trained
    events = EventAccumulator(str(out))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"episode/collected_data", "episode/steps", "greedy/ratio", "greedy/collected_data",
            "train/loss", "train/epsilon", "train/env_steps_per_s"} <= tags
    with open(out / "metrics.csv", newline="") as f:
        metrics = list(csv.DictReader(f))
    with open(out / "greedy.csv", newline="") as f:
        greedy = list(csv.DictReader(f))
    episode_data = events.Scalars("episode/collected_data")
    assert [e.step for e in episode_data] == [int(r["env_steps"]) for r in metrics]
    assert [e.value for e in episode_data] == pytest.approx(
        [float(r["collected_data"]) for r in metrics], rel=1e-6)
    ratios = events.Scalars("greedy/ratio")
    assert [e.value for e in ratios] == pytest.approx([float(r["ratio"]) for r in greedy],
                                                      rel=1e-6)
    assert ratios[-1].value >= 0.99
    assert all(e.value > 0 for e in events.Scalars("train/env_steps_per_s"))
    assert len(events.Scalars("train/loss")) == sum(r["loss"] != "nan" for r in metrics)


def test_every_config_field_is_settable_from_file_and_command_line(trained, tmp_path, capsys):
    scenario_file, _ = trained
    config = tmp_path / "run.yaml"
    config.write_text("num_envs: 4\nhidden: [16, 8]\nn_step: 4\nshield: false\n")
    out = tmp_path / "configured"
    assert main(["train", "--scenario", str(scenario_file), "--out", str(out), "--episodes",
                 "60", "--config", str(config), "--set", "n_step=2", "--set",
                 "learning_rate=5e-4", "--no-progress"]) == 0
    meta = read_metadata(out / "policy.pt")
    expected = dict(dqn.DEFAULT.to_dict(), num_envs=4, hidden=[16, 8], n_step=2, shield=False,
                    learning_rate=5e-4)
    assert meta["config"] == expected          # --set applies after the file
    assert meta["hidden"] == [16, 8] and meta["shield"] is False
    # The printed configuration reads back as a config file and gives the same run setup.
    capsys.readouterr()
    assert main(["train", "--scenario", str(scenario_file), "--preset", "paper",
                 "--set", "batch_size=48", "--print-config"]) == 0
    printed = tmp_path / "printed.yaml"
    printed.write_text(capsys.readouterr().out)
    assert yaml.safe_load(printed.read_text()) == dict(dqn.PAPER.to_dict(), batch_size=48)
    assert main(["train", "--scenario", str(scenario_file), "--config", str(printed),
                 "--print-config"]) == 0
    assert yaml.safe_load(capsys.readouterr().out) == dict(dqn.PAPER.to_dict(), batch_size=48)


def test_bad_config_is_one_line_and_exit_2(trained, tmp_path, capsys):
    scenario_file, out = trained
    target = tmp_path / "never"
    base = ["train", "--scenario", str(scenario_file), "--out", str(target)]
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("num_envs: 4\nlearning_rat: 0.1\n")
    _fails(capsys, base + ["--config", str(unknown)], "unknown field 'learning_rat'")
    broken = tmp_path / "broken.yaml"
    broken.write_text("num_envs: [4\n")
    _fails(capsys, base + ["--config", str(broken)], "not valid YAML")
    listing = tmp_path / "list.yaml"
    listing.write_text("- num_envs\n")
    _fails(capsys, base + ["--config", str(listing)], "must be a mapping")
    _fails(capsys, base + ["--config", str(tmp_path / "none.yaml")], "no such config file")
    _fails(capsys, base + ["--set", "num_envs"], "expected FIELD=VALUE")
    _fails(capsys, base + ["--set", "num_envs=4.5"], "num_envs: must be an integer")
    _fails(capsys, base + ["--set", "shield=maybe"], "shield: must be true or false")
    _fails(capsys, base + ["--set", "gamma=0"], "gamma: must be in (0, 1]")
    _fails(capsys, base + ["--set", "hidden=[]"], "non-empty list of positive integers")
    _fails(capsys, base + ["--set", "encoding=pixels"], "encoding: must be one of")
    _fails(capsys, base + ["--preset", "default", "--set", "preset=paper"], "contradicts")
    _fails(capsys, ["train", "--scenario", str(scenario_file), "--resume", str(out),
                    "--set", "n_step=2"], "cannot change a resumed run")
    assert not target.exists(), "nothing may be written on bad input"


def test_evaluate_reports_the_greedy_mission_against_the_optimum(trained, capsys):
    scenario_file, out = trained
    capsys.readouterr()
    assert main(["evaluate", "--scenario", str(scenario_file), "--weights",
                 str(out / "policy.pt"), "--json", "--episodes", "30"]) == 0
    report = json.loads(capsys.readouterr().out)
    optimal, _ = optimal_mission(MissionModel(load_scenario(scenario_file)))
    assert report["optimal"] == pytest.approx(optimal.collected_data)
    assert report["ratio"] == pytest.approx(report["collected_data"] / optimal.collected_data)
    assert report["ratio"] <= 1 + 1e-9
    assert report["trajectory"][0] == [0, 0]
    assert report["returned"] is True and report["trajectory"][-1] == [400, 400]
    stays_on_spot = sum(1 for a, p in zip(report["actions"], report["trajectory"][1:])
                        if a == 0 and p == [100, 300])
    assert report["landed_steps"] == stays_on_spot > 0
    sampled = report["sampled"]
    assert sampled["episodes"] == 30 and sampled["std"] > 0
    assert sampled["returned_fraction"] == 1.0
    assert 0.5 * report["collected_data"] < sampled["mean"] < 1.5 * report["collected_data"]
    # A train folder works as --weights too, and the text report names the ratio.
    assert main(["evaluate", "--scenario", str(scenario_file), "--weights", str(out)]) == 0
    assert "% of the optimum" in capsys.readouterr().out


def test_resume_continues_the_run(trained, tmp_path):
    scenario_file, out = trained
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("checkpoint.pt",):
        (copy / name).write_bytes((out / name).read_bytes())
    before = read_metadata(out / "policy.pt")["training"]
    total = before["episodes"] + 100
    assert main(["train", "--scenario", str(scenario_file), "--resume", str(copy),
                 "--episodes", str(total), "--no-progress"]) == 0
    after = read_metadata(copy / "policy.pt")["training"]
    assert after["episodes"] >= total
    assert after["env_steps"] > before["env_steps"]
    with open(copy / "metrics.csv") as f:
        episodes = [int(r["episode"]) for r in csv.DictReader(f)]
    assert episodes == list(range(1, len(episodes) + 1)) and len(episodes) >= total


def _fails(capsys, argv, match):
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"uav-ls-rl {argv[0]}: error:"), err
    assert match in err, err


def test_bad_input_is_one_line_and_exit_2(trained, tmp_path, capsys):
    scenario_file, out = trained
    target = tmp_path / "never"
    base = ["train", "--scenario", str(scenario_file), "--out", str(target)]
    _fails(capsys, base + ["--episodes", "0"], "--episodes must be at least 1")
    _fails(capsys, base + ["--time-limit", "-3"], "--time-limit must be positive")
    _fails(capsys, ["train", "--scenario", str(scenario_file)], "--out DIR is required")
    _fails(capsys, ["train", "--scenario", str(tmp_path / "none.yaml"), "--out", str(target)],
           "no such scenario file")
    _fails(capsys, ["train", "--scenario", str(scenario_file), "--resume", str(tmp_path)],
           "no checkpoint to resume from")
    _fails(capsys, ["train", "--scenario", str(scenario_file), "--resume", str(out),
                    "--out", str(target), "--preset", "paper"], "does not match the resumed")
    _fails(capsys, ["train", "--scenario", "paper_fig3_snr10", "--resume", str(out),
                    "--out", str(target)], "checkpoint is for another scenario")
    assert not target.exists(), "nothing may be written on bad input"

    _fails(capsys, ["evaluate", "--scenario", "paper_fig3_snr10", "--weights",
                    str(out / "policy.pt")], "trained for scenario 'tiny'")
    _fails(capsys, ["evaluate", "--scenario", str(scenario_file)], "no shipped weights")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x80\x02garbage")
    _fails(capsys, ["evaluate", "--scenario", str(scenario_file), "--weights", str(corrupt)],
           "not a readable weights file")
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.ones(2)}, foreign)
    _fails(capsys, ["evaluate", "--scenario", str(scenario_file), "--weights", str(foreign)],
           "foreign torch file")


def test_paper_preset_trains_the_four_input_network(trained, tmp_path, capsys):
    scenario_file, _ = trained
    out = tmp_path / "paper"
    assert main(["train", "--scenario", str(scenario_file), "--out", str(out), "--preset",
                 "paper", "--episodes", "60", "--no-progress"]) == 0
    meta = read_metadata(out / "policy.pt")
    assert (meta["encoding"], meta["shield"], meta["obs_size"]) == ("paper", False, 4)
    assert meta["config"]["n_step"] == 1 and meta["config"]["landing_bonus"] > 0
    capsys.readouterr()
    assert main(["evaluate", "--scenario", str(scenario_file), "--weights", str(out),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["shield"] is False   # as trained


def test_ctrl_c_saves_a_checkpoint_that_resumes(trained, tmp_path):
    scenario_file, _ = trained
    out = tmp_path / "interrupted"
    cmd = [sys.executable, "-m", "uav_ls_rl.cli", "train", "--scenario", str(scenario_file),
           "--out", str(out), "--episodes", "1000000"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            text=True)
    try:
        seen = ""
        while "greedy=" not in seen:     # the bar shows a greedy check: episodes are done
            char = proc.stderr.read(1)
            assert char, f"trainer exited early: {seen}"
            seen += char
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stdout
    assert "interrupted: continue with" in stdout
    saved = torch.load(out / "checkpoint.pt", weights_only=True)
    done = saved["state"]["episodes"]
    assert done > 0 and (out / "policy.pt").is_file()
    assert main(["train", "--scenario", str(scenario_file), "--resume", str(out),
                 "--episodes", str(done + 40), "--no-progress"]) == 0
    assert read_metadata(out / "policy.pt")["training"]["episodes"] >= done + 40


def _cell_value(text):
    value = yaml.safe_load(text)
    return float(value) if isinstance(value, str) and value[:1].isdigit() else value


def test_the_documented_config_table_is_the_dataclass():
    docs = Path(__file__).resolve().parent.parent / "docs" / "training.md"
    rows = {}
    for line in docs.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0].startswith("`") and cells[0].endswith("`"):
            name = cells[0].strip("`")
            if name in dqn.DEFAULT.to_dict():
                rows[name] = (_cell_value(cells[1]), _cell_value(cells[2]))
    assert list(rows) == [f.name for f in dataclasses.fields(dqn.DqnConfig)]
    for name, (default, paper) in rows.items():
        assert default == dqn.DEFAULT.to_dict()[name], name
        assert paper == dqn.PAPER.to_dict()[name], name
