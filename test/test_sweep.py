# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl sweep`` on a real Ray: rows match one-by-one runs, node loss, resume, Ctrl-C.

Every Ray here is small (two CPUs, a 100 MB object store, no dashboard) and every budget
is in episodes, so the rows do not depend on the machine's load.
"""

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml
from test_families import TINY_FAMILY

from uav_ls_rl.cli import main
from uav_ls_rl.families import family_from_dict

TINY_B = {**TINY_FAMILY, "name": "tiny_b", "seed": 9, "grid": {"size_m": 300, "cell_m": 100},
          "uav": {**TINY_FAMILY["uav"], "final_m": [300, 300], "battery_wh": 6}}
EPISODES = 300
#: Runs of a few seconds even on a fast machine, so that Ctrl-C or a node's death comes
#: while some still run.
LONGER = 3000
SWEEP = [sys.executable, "-m", "uav_ls_rl.cli", "sweep", "--no-progress"]


#: A family whose every scenario is infeasible: the battery lasts less than one step.
BROKEN = {**TINY_FAMILY, "name": "broken", "uav": {**TINY_FAMILY["uav"], "battery_wh": 0.5}}


def _write_families(folder: Path) -> None:
    for family in (TINY_FAMILY, TINY_B, BROKEN):
        (folder / f"{family['name']}.yaml").write_text(yaml.safe_dump(family))


def _spec(folder: Path, methods, count=3, broken=0) -> Path:
    _write_families(folder)
    path = folder / "sweep.yaml"
    families = [{"file": "tiny_test.yaml", "count": count},
                {"file": "tiny_b.yaml", "count": count}]
    path.write_text(yaml.safe_dump({
        "families": families + ([{"file": "broken.yaml", "count": broken}] if broken else []),
        "methods": methods, "seeds": [0]}))
    return path


def _csv_rows(out: Path) -> list[dict]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def _consistent(out: Path) -> list[dict]:
    """The CSV and Parquet tables hold the same rows, each run once, no temporary files."""
    rows = _csv_rows(out)
    parquet = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["run_id"] for r in rows] == [r["run_id"] for r in parquet]
    assert len({r["run_id"] for r in rows}) == len(rows)
    assert not [p for p in out.iterdir() if p.name.startswith(".") and p.name != ".lock"]
    return rows


def _cli_json(argv, capsys) -> dict:
    capsys.readouterr()
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """Weights trained one by one with ``uav-ls-rl train``, then one sweep: train, evaluate.

    The sweep also holds one scenario of :data:`BROKEN`, whose two runs fail.
    """
    folder = tmp_path_factory.mktemp("sweep")
    _write_families(folder)
    weights = folder / "weights"
    one_by_one = {}
    for data in (TINY_FAMILY, TINY_B):
        family = family_from_dict(data)
        for index in range(3):
            scenario = family.scenario(index)
            path = folder / f"{scenario.name}.yaml"
            from uav_ls_rl.scenario import dump_scenario
            path.write_text(dump_scenario(scenario))
            out = weights / scenario.content_hash
            assert main(["train", "--scenario", str(path), "--out", str(out), "--episodes",
                         str(EPISODES), "--seed", "0", "--no-progress"]) == 0
            one_by_one[(family.name, index)] = (path, out)
    spec = _spec(folder, [{"train": {"episodes": EPISODES}},
                          {"evaluate": {"weights": "weights"}}], broken=1)
    out = folder / "out"
    done = subprocess.run(SWEEP + ["--spec", str(spec), "--out", str(out), "--num-cpus", "2"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return spec, out, one_by_one, done.stdout


def test_a_sweep_matches_train_and_evaluate_run_one_by_one_row_for_row(swept, capsys):
    spec, out, one_by_one, stdout = swept
    assert "14 runs, 0 already in" in stdout
    rows = [r for r in _consistent(out) if r["family"] != "broken"]
    assert len(rows) == 12 and {r["status"] for r in rows} == {"ok"}
    assert sorted((r["family"], r["index"], r["method"]) for r in rows) == sorted(
        (f, str(i), m) for f, i in one_by_one for m in ("train", "evaluate"))
    for row in rows:
        path, weights = one_by_one[(row["family"], int(row["index"]))]
        # The scenario file the sweep wrote is the one trained on, and a plain scenario file.
        saved = out / "scenarios" / f"{row['scenario_hash']}.yaml"
        optimal = _cli_json(["optimal", "--scenario", str(saved), "--json"], capsys)
        evaluated = _cli_json(["evaluate", "--scenario", str(saved), "--weights",
                               str(weights), "--json"], capsys)
        assert saved.read_text() == path.read_text()
        assert float(row["optimum"]) == optimal["collected_data"]
        assert float(row["collected_data"]) == evaluated["collected_data"]
        assert float(row["ratio"]) == evaluated["ratio"]
        assert row["returned"] == ("true" if evaluated["returned"] else "false")
        if row["method"] == "train":
            assert int(row["episodes"]) >= EPISODES and int(row["env_steps"]) > 0
            assert float(row["env_steps_per_s"]) > 0 and float(row["peak_rss_mb"]) > 0
    for name in ("ratio_by_method.png", "time_to_99_cdf.png", "ratio_vs_grid.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"


def test_a_rerun_of_a_finished_sweep_does_no_work(swept):
    spec, out, _, _ = swept
    before = (out / "results.csv").read_text()
    done = subprocess.run(SWEEP + ["--spec", str(spec), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "14 runs, 14 already in" in done.stdout and "0 to run" in done.stdout
    assert "ran 0 runs" in done.stdout
    assert (out / "results.csv").read_text() == before


def _wait_for_rows(out: Path, process, at_least: int) -> int:
    """Block until the table holds ``at_least`` rows (an event in the folder), or fail."""
    while True:
        if (out / "results.csv").exists():
            rows = len(_csv_rows(out))
            if rows >= at_least:
                return rows
        assert process.poll() is None, process.communicate()[1][-2000:]
        time.sleep(0.2)


def test_sigint_leaves_a_consistent_table_and_a_rerun_completes_it(tmp_path):
    spec = _spec(tmp_path, [{"train": {"episodes": LONGER}}], count=2)
    out = tmp_path / "out"
    argv = SWEEP + ["--spec", str(spec), "--out", str(out), "--num-cpus", "1"]
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    _wait_for_rows(out, process, 1)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr[-2000:]
    assert "rerun the same command" in stdout
    first = _consistent(out)
    assert 1 <= len(first) < 4 and {r["status"] for r in first} == {"ok"}
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"4 runs, {len(first)} already in" in done.stdout
    rows = _consistent(out)
    assert len(rows) == 4 and {r["status"] for r in rows} == {"ok"}
    assert rows[:len(first)] == first   # the rows written before Ctrl-C are kept as they were


def test_killing_a_worker_node_mid_sweep_still_gives_every_row_exactly_once(tmp_path):
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={
        "num_cpus": 1, "object_store_memory": 80 * 1024 * 1024, "include_dashboard": False})
    try:
        worker = cluster.add_node(num_cpus=1, object_store_memory=80 * 1024 * 1024)
        cluster.wait_for_nodes()
        spec = _spec(tmp_path, [{"train": {"episodes": LONGER}}], count=3)
        out = tmp_path / "out"
        process = subprocess.Popen(
            SWEEP + ["--spec", str(spec), "--out", str(out), "--address", cluster.address],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        at_kill = _wait_for_rows(out, process, 1)
        cluster.remove_node(worker, allow_graceful=False)
        stdout, stderr = process.communicate(timeout=600)
        assert process.returncode == 0, stderr[-2000:]
    finally:
        cluster.shutdown()
    assert at_kill < 6
    rows = _consistent(out)
    assert len(rows) == 6 and {r["status"] for r in rows} == {"ok"}
    assert sorted((r["family"], r["index"]) for r in rows) == sorted(
        (f, str(i)) for f in ("tiny_test", "tiny_b") for i in range(3))


def sweep_without(module: str, spec: Path, out: Path) -> subprocess.CompletedProcess:
    """``optimal`` then ``sweep`` in a Python where ``module`` cannot be imported."""
    code = (f"import sys; sys.modules[{module!r}] = None; from uav_ls_rl.cli import main; "
            "print(main(['optimal', '--scenario', 'paper_fig3_snr10']), flush=True); "
            f"sys.exit(main(['sweep', '--spec', {str(spec)!r}, '--out', {str(out)!r}]))")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)


def test_without_ray_sweep_says_how_to_install_and_the_rest_works(tmp_path):
    spec = _spec(tmp_path, ["optimal"])
    done = sweep_without("ray", spec, tmp_path / "out")
    assert done.returncode == 2
    assert done.stdout.splitlines()[-1] == "0"   # optimal ran
    assert done.stderr.strip().splitlines() == [
        "uav-ls-rl sweep: error: Ray is not installed: pip install '.[sweep]' "
        "(or pip install 'uav_ls_rl[sweep]')"]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("spec, message", [
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"adapt": {"change": "earthquake"}}]}, "methods[0].adapt.change: must be"),
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"adapt": {"learner": "oracle"}}]}, "methods[0].adapt.learner: must be"),
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"adapt": {"weights": "w.pt", "sweep": "study"}}]}, "not both"),
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"evaluate": {"sweep": "."}}]}, "holds no results.csv of a sweep"),
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"evaluate": {"weights": ".", "train_label": "train"}}]},
     "train_label: needs sweep"),
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"sb3": {"algorithm": "a2c"}}]}, "methods[0].sb3.algorithm: must be"),
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"sb3": {"timesteps": -5}}]}, "methods[0].sb3.timesteps: must be a positive"),
    ({"families": [{"name": "paper_random", "count": 2}], "methods": ["magic"]},
     "methods[0]: unknown method 'magic'"),
    ({"families": [{"name": "nowhere", "count": 2}], "methods": ["optimal"]},
     "nowhere: no such family file"),
    ({"families": [{"name": "paper_random", "count": 0}], "methods": ["optimal"]},
     "families[0].count: must be a positive integer"),
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"train": {"set": {"n_step": "many"}}}]}, "n_step"),
    ({"families": [{"name": "paper_random", "count": 2}],
      "methods": [{"evaluate": {"weights": "missing.pt"}}]}, "missing.pt: no such file"),
    ({"families": [{"name": "paper_random", "count": 2}], "methods": ["optimal", "optimal"]},
     "two methods share a label"),
])
def test_bad_sweep_files_are_one_line_errors_before_any_run(tmp_path, capsys, spec, message):
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert main(["sweep", "--spec", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("address, message", [
    ("127.0.0.1:1", "--address 127.0.0.1:1: no Ray cluster answers there"),
    ("nonsense", "--address nonsense: expected HOST:PORT"),
])
def test_a_bad_address_is_one_line_at_once(tmp_path, capsys, address, message):
    spec = _spec(tmp_path, ["optimal"])
    assert main(["sweep", "--spec", str(spec), "--out", str(tmp_path / "out"),
                 "--address", address]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_failed_run_is_a_row_with_its_error(swept):
    _, out, _, _ = swept
    broken = {r["method"]: r for r in _csv_rows(out) if r["family"] == "broken"}
    assert {r["status"] for r in broken.values()} == {"failed"}
    assert "infeasible" in broken["train"]["error"]        # raised on the Ray worker
    assert "holds no" in broken["evaluate"]["error"]       # no weights for it, found at planning
    assert (out / "scenarios" / f"{broken['train']['scenario_hash']}.yaml").is_file()
