# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Sweep methods on a real local Ray: kept train weights, ``evaluate``/``adapt`` of them, ``sb3``.

A first sweep trains (its rows keep their weights under ``DIR/weights``); a second one
evaluates and adapts those weights and trains an SB3 agent. Every budget is in episodes,
missions or env steps, so the rows do not depend on the machine's load.
"""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from test_families import TINY_FAMILY
from test_sweep import sweep_without

from uav_ls_rl.cli import main
from uav_ls_rl.scenario import load_scenario

SWEEP = [sys.executable, "-m", "uav_ls_rl.cli", "sweep", "--no-progress", "--num-cpus", "2"]
EPISODES = 300
CHANGES = ["snr", "spot_blocked"]
SB3 = {"timesteps": 128, "envs": 2, "n_steps": 64}


def _rows(out: Path) -> list[dict]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def _sweep(spec: Path, out: Path) -> str:
    done = subprocess.run(SWEEP + ["--spec", str(spec), "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def _cli_json(argv, capsys) -> dict:
    capsys.readouterr()
    main(argv)
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """Sweep 1: train on 2 scenarios. Sweep 2: evaluate and adapt its weights, and sb3."""
    folder = tmp_path_factory.mktemp("methods")
    (folder / "tiny_test.yaml").write_text(yaml.safe_dump(TINY_FAMILY))
    families = [{"file": "tiny_test.yaml", "count": 2}]
    first = folder / "train.yaml"
    first.write_text(yaml.safe_dump({"families": families,
                                     "methods": [{"train": {"episodes": EPISODES}}],
                                     "seeds": [0]}))
    trained = folder / "trained"
    first_stdout = _sweep(first, trained)
    second = folder / "use.yaml"
    second.write_text(yaml.safe_dump({"families": families, "seeds": [0], "methods": [
        {"evaluate": {"sweep": "trained"}},
        {"adapt": {"sweep": "trained", "missions": 1, "learner": "live", "change": CHANGES}},
        {"sb3": SB3}]}))
    used = folder / "used"
    _sweep(second, used)
    return folder, first, trained, first_stdout, used


def test_train_rows_keep_their_weights_and_evaluate_flies_them_as_the_row(studies, capsys):
    _, _, trained, stdout, _ = studies
    assert "2 runs, 0 already in" in stdout
    rows = _rows(trained)
    assert len(rows) == 2 and {r["status"] for r in rows} == {"ok"}
    for row in rows:
        assert row["weights_file"] == f"weights/{row['run_id']}.pt"
        evaluated = _cli_json(["evaluate", "--scenario",
                               str(trained / "scenarios" / f"{row['scenario_hash']}.yaml"),
                               "--weights", str(trained / row["weights_file"]), "--json"],
                              capsys)
        assert float(row["collected_data"]) == evaluated["collected_data"]
        assert float(row["ratio"]) == evaluated["ratio"]
    assert not [p for p in (trained / "weights").iterdir() if p.name.startswith(".")]


def test_a_later_sweep_evaluates_the_kept_weights_row_for_row(studies):
    _, _, trained, _, used = studies
    train = {r["scenario_hash"]: r for r in _rows(trained)}
    evaluated = [r for r in _rows(used) if r["method"] == "evaluate"]
    assert len(evaluated) == 2 and {r["status"] for r in evaluated} == {"ok"}
    for row in evaluated:
        assert row["collected_data"] == train[row["scenario_hash"]]["collected_data"]
        assert row["optimum"] == train[row["scenario_hash"]]["optimum"]


def test_adapt_rows_match_uav_ls_rl_adapt_in_their_drawn_true_world(studies, capsys):
    _, _, trained, _, used = studies
    train = {r["scenario_hash"]: r for r in _rows(trained)}
    rows = sorted((r for r in _rows(used) if r["method"] == "adapt"),
                  key=lambda r: int(r["index"]))
    assert [r["change"] for r in rows] == CHANGES       # the listed changes in turn
    for row in rows:
        assert row["status"] == "ok", row["error"]
        nominal_file = used / "scenarios" / f"{row['scenario_hash']}.yaml"
        world_file = used / "scenarios" / f"{row['world_hash']}.yaml"
        nominal, world = load_scenario(str(nominal_file)), load_scenario(str(world_file))
        assert world.content_hash == row["world_hash"] != row["scenario_hash"]
        changed = {k for k, v in nominal.to_dict().items() if world.to_dict()[k] != v}
        assert changed == ({"name", "channel"} if row["change"] == "snr"
                           else {"name", "obstacles"})
        adapted = _cli_json(["adapt", "--scenario", str(nominal_file), "--world",
                             str(world_file), "--weights",
                             str(trained / train[row["scenario_hash"]]["weights_file"]),
                             "--missions", "1", "--seed", "0", "--method", "live", "--json"],
                            capsys)
        assert float(row["optimum"]) == adapted["optimal"]
        assert float(row["nominal_ratio"]) == adapted["nominal_plan_ratio"]
        assert json.loads(row["mission_ratios"]) == [m["ratio"] for m in adapted["missions"]]
        assert float(row["mission_1_ratio"]) == adapted["missions"][0]["ratio"]
        assert float(row["collected_data"]) == adapted["final"]["collected_data"]
        assert float(row["ratio"]) == adapted["final"]["ratio"]
        assert (row["error"] == "") == adapted["final"]["adapted"]
        assert int(row["episodes"]) == 1 and int(row["env_steps"]) > 0


def test_sb3_rows_fly_the_trained_agent_against_the_optimum(studies):
    _, _, _, _, used = studies
    rows = [r for r in _rows(used) if r["method"] == "sb3"]
    assert len(rows) == 2
    for row in rows:
        assert row["status"] == "ok", row["error"]
        assert int(row["env_steps"]) >= SB3["timesteps"] and row["stopped"] == "timesteps"
        assert json.loads(row["options"])["algorithm"] == "maskable_ppo"
        ratio = float(row["collected_data"]) / float(row["optimum"])
        assert float(row["ratio"]) == (ratio if row["returned"] == "true" else 0.0)
        assert 0 <= float(row["ratio"]) <= 1 + 1e-9


def test_a_rerun_does_no_work_and_a_lost_weights_file_is_trained_again(studies):
    _, first, trained, _, _ = studies
    before = (trained / "results.csv").read_text()
    files = {p.name: p.stat().st_mtime_ns for p in (trained / "weights").iterdir()}
    stdout = _sweep(first, trained)
    assert "2 runs, 2 already in" in stdout and "ran 0 runs" in stdout
    assert (trained / "results.csv").read_text() == before
    assert {p.name: p.stat().st_mtime_ns for p in (trained / "weights").iterdir()} == files
    lost = _rows(trained)[0]
    (trained / lost["weights_file"]).unlink()
    stdout = _sweep(first, trained)
    assert "2 runs, 1 already in" in stdout and "ran 1 runs" in stdout
    rows = {r["run_id"]: r for r in _rows(trained)}
    assert len(rows) == 2 and (trained / lost["weights_file"]).is_file()
    assert rows[lost["run_id"]]["collected_data"] == lost["collected_data"]   # same seed


def test_without_sb3_an_sb3_sweep_says_how_to_install_it(tmp_path):
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(
        {"families": [{"name": "paper_random", "count": 1}], "methods": ["sb3"]}))
    done = sweep_without("stable_baselines3", tmp_path / "sweep.yaml", tmp_path / "out")
    assert done.returncode == 2
    assert done.stdout.splitlines()[-1] == "0"   # optimal ran
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uav-ls-rl sweep: error: ")
    assert lines[0].endswith("sweep.yaml: method sb3 needs Stable-Baselines3 and sb3-contrib: "
                             "pip install '.[sweep]' (or pip install 'uav_ls_rl[sweep]')")
    assert not (tmp_path / "out").exists()


def test_a_table_of_the_first_version_is_read_on_with_empty_new_columns(tmp_path):
    from uav_ls_rl.sweep.runs import COLUMNS
    from uav_ls_rl.sweep.table import MIN_COLUMNS, read_rows, write_table

    first = COLUMNS[:MIN_COLUMNS]
    assert first[-1] == "finished_utc"
    cells = {"run_id": "abc", "family": "paper_random", "index": "3", "method": "optimal",
             "status": "ok", "ratio": "1.0", "returned": "true"}
    (tmp_path / "results.csv").write_text(",".join(first) + "\n"
                                          + ",".join(cells.get(c, "") for c in first) + "\n")
    rows = read_rows(tmp_path)
    assert len(rows) == 1 and rows[0]["index"] == 3 and rows[0]["returned"] is True
    assert {rows[0][c] for c in COLUMNS[MIN_COLUMNS:]} == {None, ""}   # as empty cells
    write_table(tmp_path, rows)   # rewritten with every column, read back the same
    assert read_rows(tmp_path) == rows
    with open(tmp_path / "results.csv", newline="") as f:
        assert tuple(next(csv.reader(f))) == COLUMNS
    (tmp_path / "results.csv").write_text("run_id,family,nonsense\n")
    with pytest.raises(Exception, match="not a sweep results table of this version"):
        read_rows(tmp_path)
