# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The sweep on Ray: one Ray task per run, rows written as they finish, resumable.

Without an address it starts a local Ray (the embedded default); with one it joins that
cluster. Each task declares its CPUs and memory; a task whose worker or node dies is
retried by Ray (``MAX_RETRIES``), and its row is taken once, from the one result its
object reference gives. Rows whose run id is already in ``DIR/results.csv`` are skipped,
so a rerun after a crash or Ctrl-C runs only what is missing and a finished sweep runs
nothing.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from uav_ls_rl.errors import UserError
from uav_ls_rl.files import atomic_write, atomic_write_text
from uav_ls_rl.scenario import dump_scenario
from uav_ls_rl.sweep.runs import COLUMNS, WEIGHTS_KEY, run_one, weights_bytes
from uav_ls_rl.sweep.spec import Method, SweepSpec, run_id
from uav_ls_rl.sweep.table import read_rows, write_table

#: Times Ray reruns a task whose worker process or node died.
MAX_RETRIES = 3
#: Object store of a local Ray: rows and weights are small.
LOCAL_OBJECT_STORE_BYTES = 100 * 1024 * 1024
INSTALL_HINT = "Ray is not installed: pip install '.[sweep]' (or pip install 'uav_ls_rl[sweep]')"


def require_ray():
    """Import Ray and pyarrow, or a one-line UserError that says how to install them."""
    try:
        import pyarrow  # noqa: F401
        import ray
    except ImportError:
        raise UserError(INSTALL_HINT) from None
    return ray


@dataclass
class Plan:
    """Every run of a sweep: the tasks to run and the rows already known."""

    tasks: list[dict[str, Any]]
    rows: list[dict[str, Any]]      # already in the table, plus runs that failed to plan
    total: int
    skipped: int


def _weights_for(path: Path, scenario_hash: str, cache: dict) -> bytes:
    if path.is_dir():
        for candidate in (path / f"{scenario_hash}.pt", path / scenario_hash / "policy.pt",
                          path / "policy.pt"):
            if candidate.is_file():
                path = candidate
                break
        else:
            raise UserError(f"{path}: holds no {scenario_hash[:12]}....pt, "
                            f"{scenario_hash[:12]}.../policy.pt nor policy.pt")
    if path not in cache:
        cache[path] = weights_bytes(path)
    return cache[path]


def _sweep_weights(folder: Path, scenario_hash: str, seed: int | None, label: str | None,
                   cache: dict) -> bytes:
    """The weights a train row of the sweep in ``folder`` kept for this scenario and seed."""
    key = ("sweep", folder)
    if key not in cache:
        cache[key] = [row for row in read_rows(folder) if row["method_name"] == "train"
                      and row["status"] == "ok" and row["weights_file"]]
    rows = [row for row in cache[key] if row["scenario_hash"] == scenario_hash
            and row["seed"] == seed and (label is None or row["method"] == label)]
    labels = sorted({row["method"] for row in rows})
    if len(labels) > 1:
        raise UserError(f"{folder}: train rows of {', '.join(labels)} fit scenario "
                        f"{scenario_hash[:12]}... seed {seed}: name one with train_label")
    if not rows:
        raise UserError(f"{folder}: no train row with weights for scenario "
                        f"{scenario_hash[:12]}... seed {seed}"
                        + (f" and label {label}" if label else ""))
    return _weights_for(folder / rows[-1]["weights_file"], scenario_hash, cache)


def _prepare(task: dict[str, Any], method: Method, scenario, index: int, out: Path,
             cache: dict) -> None:
    """What a task needs beside its scenario: weights, the true world of an adapt run."""
    options = method.options
    if "weights" in options:
        task["weights"] = _weights_for(Path(options["weights"]), scenario.content_hash, cache)
    elif "sweep" in options:
        task["weights"] = _sweep_weights(Path(options["sweep"]), scenario.content_hash,
                                         task["seed"], options.get("train_label"), cache)
    if method.name == "adapt":
        from uav_ls_rl.sweep.worlds import change_of, true_world

        change = change_of(options["change"], index)
        key = ("world", scenario.content_hash, change)
        if key not in cache:
            cache[key] = true_world(scenario, change)
        world = cache[key]
        path = out / "scenarios" / f"{world.content_hash}.yaml"
        if not path.exists():
            atomic_write_text(path, dump_scenario(world))
        task.update(world=world.to_dict(), world_hash=world.content_hash, change=change)


def weights_path(out: Path, run_id_: str) -> Path:
    """Where the weights of a train row are kept."""
    return out / "weights" / f"{run_id_}.pt"


def _weights_lost(row: dict[str, Any], out: Path) -> bool:
    return bool(row.get("weights_file")) and not (out / row["weights_file"]).is_file()


def _failed_row(task: dict[str, Any], error: str) -> dict[str, Any]:
    row = {key: task.get(key) for key in COLUMNS}
    row.update(status="failed", error=error[:300])
    return row


def plan(spec: SweepSpec, out: Path, retry_failed: bool = False) -> Plan:
    """Draw every scenario (written to ``out/scenarios/<hash>.yaml``) and list the runs.

    Runs already in the table are skipped; with ``retry_failed`` its failed rows are
    dropped and run again, and so is a train row whose kept weights file is gone.
    """
    rows = [row for row in read_rows(out) if not (retry_failed and row["status"] != "ok")
            and not _weights_lost(row, out)]
    known = {row["run_id"]: row for row in rows}
    tasks, total, skipped = [], 0, 0
    weights_cache: dict = {}
    folder = out / "scenarios"
    for entry in spec.families:
        for index in range(entry.start, entry.start + entry.count):
            try:
                scenario = entry.family.scenario(index)
                error = None
            except UserError as exc:
                scenario, error = None, str(exc)
            if scenario is not None:
                path = folder / f"{scenario.content_hash}.yaml"
                if not path.exists():
                    atomic_write_text(path, dump_scenario(scenario))
            for method in spec.methods:
                for seed in (spec.seeds if method.seeded else [None]):
                    total += 1
                    task = make_task(entry.family.name, index, scenario, method, seed)
                    if task["run_id"] in known:
                        skipped += 1
                        continue
                    run_error = error
                    if run_error is None:
                        try:
                            _prepare(task, method, scenario, index, out, weights_cache)
                        except UserError as exc:
                            run_error = str(exc)
                    if run_error is None:
                        tasks.append(task)
                    else:
                        rows.append(_failed_row(task, run_error))
                        known[task["run_id"]] = rows[-1]
    return Plan(tasks, rows, total, skipped)


def make_task(family: str, index: int, scenario, method: Method, seed: int | None) -> dict:
    """The task of one run: everything its worker needs, the scenario included."""
    scenario_hash = scenario.content_hash if scenario is not None else ""
    return {"run_id": run_id(family, index, scenario_hash, method, seed), "family": family,
            "index": index, "scenario_hash": scenario_hash,
            "scenario_name": scenario.name if scenario is not None else "",
            "scenario": scenario.to_dict() if scenario is not None else None,
            "method": method.label, "method_name": method.name,
            "options": json.dumps(method.options, sort_keys=True),
            "options_dict": method.options, "seed": seed,
            "cpus": method.cpus, "memory_mb": method.memory_mb,
            "weights": None, "world": None, "world_hash": None, "change": None}


def start_ray(address: str | None, num_cpus: int | None):
    """Join the cluster at ``address``, or start a small local Ray on this machine."""
    ray = require_ray()
    quiet = {"log_to_driver": False, "logging_level": logging.ERROR,
             "configure_logging": True}
    check_address(address)
    try:
        if address:
            ray.init(address=address, **quiet)
        else:
            # "local": a new Ray of our own, never one that happens to run on this machine.
            ray.init(address="local", num_cpus=num_cpus or os.cpu_count() or 1,
                     include_dashboard=False, object_store_memory=LOCAL_OBJECT_STORE_BYTES,
                     **quiet)
    except ConnectionError as exc:
        raise UserError(f"--address {address}: cannot join the Ray cluster "
                        f"({str(exc).splitlines()[0][:120]})") from None
    return ray


def check_address(address: str | None) -> None:
    """Fail in one line, at once, where Ray itself would retry a dead address for minutes."""
    import socket

    if not address or address == "auto":
        return
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UserError(f"--address {address}: expected HOST:PORT (e.g. 10.0.0.1:6379) or "
                        f"'auto'")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=10).close()
    except OSError as exc:
        raise UserError(f"--address {address}: no Ray cluster answers there "
                        f"({exc.strerror or exc.__class__.__name__}); start one with "
                        f"'ray start --head'") from None


def _remote(ray):
    def sweep_run(task: dict[str, Any]) -> dict[str, Any]:
        row = run_one(task)
        row["node_id"] = ray.get_runtime_context().get_node_id()[:12]
        return row
    return ray.remote(sweep_run)


def _submit(remote, task: dict[str, Any]):
    return remote.options(
        num_cpus=task["cpus"], memory=int(task["memory_mb"] * 1024 * 1024),
        max_retries=MAX_RETRIES, retry_exceptions=False,
        name=f"{task['method']} {task['scenario_name']} seed {task['seed']}",
    ).remote(task)


@dataclass
class Outcome:
    """What a sweep call did."""

    rows: list[dict[str, Any]]
    ran: int
    failed: int
    interrupted: bool
    seconds: float


def execute(ray, tasks: list[dict[str, Any]], rows: list[dict[str, Any]], out: Path,
            stop: Callable[[], bool], progress: bool = True) -> Outcome:
    """Run ``tasks`` on Ray; after each batch of finished rows rewrite the table."""
    from tqdm import tqdm

    remote = _remote(ray)
    pending = {_submit(remote, task): task for task in tasks}
    seen = {row["run_id"] for row in rows}
    ran = failed = 0
    start = time.perf_counter()
    bar = tqdm(total=len(tasks), unit="run", dynamic_ncols=True, disable=not progress,
               desc="sweep", file=sys.stderr)
    interrupted, shown = False, ""
    try:
        while pending:
            if stop():
                interrupted = True
                break
            ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=0.5)
            finished = []
            for ref in ready:
                task = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayError as exc:   # retries spent, out of memory, ...
                    text = str(exc).strip().splitlines()
                    row = _failed_row(task, f"{exc.__class__.__name__}: "
                                            f"{text[0] if text else ''}")
                weights = row.pop(WEIGHTS_KEY, None)
                if row["run_id"] not in seen:
                    seen.add(row["run_id"])
                    if weights is not None:   # the weights first: a row names only kept files
                        path = weights_path(out, row["run_id"])
                        atomic_write(path, lambda tmp: tmp.write_bytes(weights))
                        row["weights_file"] = str(path.relative_to(out))
                    finished.append(row)
            if finished:
                rows.extend(finished)
                write_table(out, rows)
                ran += len(finished)
                failed += sum(row["status"] != "ok" for row in finished)
                bar.update(len(finished))
            figures = f"done={ran - failed} failed={failed} running={_running(ray, pending)}"
            if figures != shown:
                bar.set_postfix_str(figures, refresh=True)
                shown = figures
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        bar.close()
    return Outcome(rows, ran, failed, interrupted, time.perf_counter() - start)


def _running(ray, pending: dict) -> int:
    """Tasks holding CPUs now: the cluster's CPUs in use over CPUs per task, at most pending."""
    if not pending:
        return 0
    try:
        total = ray.cluster_resources().get("CPU", 0.0)
        free = ray.available_resources().get("CPU", 0.0)
    except Exception:   # the cluster is going away: the figure is only for the bar
        return 0
    per_task = min(task["cpus"] for task in pending.values())
    return min(len(pending), int(round((total - free) / per_task)))
