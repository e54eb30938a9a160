# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""One run of a sweep, as plain Python (no Ray): a scenario, a method, a seed -> one row.

:func:`run_one` is what each Ray task executes. It never raises for a failing run: the
error becomes the row's ``error`` with ``status`` ``failed``, so a bad scenario or
weights file is a row, not a crash of the study. A train run flies the best greedy
weights exactly as ``uav-ls-rl train`` writes them and ``uav-ls-rl evaluate`` flies them.
"""

from __future__ import annotations

import json
import resource
import socket
import time
from typing import Any

#: Columns of the results table, in order (docs/sweeps.md describes each).
COLUMNS = (
    "run_id", "family", "index", "scenario_hash", "scenario_name", "grid_points", "method",
    "method_name", "options", "seed", "status", "error", "optimum", "collected_data", "ratio",
    "returned", "landed_steps", "seconds", "episodes", "env_steps", "env_steps_per_s",
    "time_to_95_s", "episodes_to_95", "time_to_99_s", "episodes_to_99", "stopped",
    "stages", "peak_rss_mb", "host", "node_id", "finished_utc", "weights_file",
    "world_hash", "change", "nominal_ratio", "mission_1_ratio", "mission_ratios",
)
#: Key of a row as a task returns it that holds the run's weights file (train runs), as
#: bytes: the driver writes it to ``DIR/weights/<run_id>.pt``; it is no column.
WEIGHTS_KEY = "weights"
#: Column types for the Parquet file and for reading the CSV back.
TYPES = {
    "index": int, "grid_points": int, "seed": int, "optimum": float,
    "collected_data": float, "ratio": float, "returned": bool, "landed_steps": int,
    "seconds": float, "episodes": int, "env_steps": int, "env_steps_per_s": float,
    "time_to_95_s": float, "episodes_to_95": int, "time_to_99_s": float,
    "episodes_to_99": int, "peak_rss_mb": float, "nominal_ratio": float,
    "mission_1_ratio": float,
}


class _PeakMemory:
    """Peak resident memory of this run, though Ray reuses the worker process for many.

    On Linux, writing 5 to ``/proc/self/clear_refs`` resets the peak (``VmHWM``) to the
    current size; elsewhere this is the worker's peak so far (``ru_maxrss``).
    """

    def __init__(self):
        try:
            with open("/proc/self/clear_refs", "w") as f:
                f.write("5")
            self.reset = True
        except OSError:
            self.reset = False

    def mb(self) -> float:
        if self.reset:
            with open("/proc/self/status") as f:
                for line in f:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1]) / 1024
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _first_reaching(greedy: list[tuple], ratio: float) -> tuple[float | None, int | None]:
    """Wall-clock seconds and episodes at the first greedy check at ``ratio`` or above."""
    for episode, _, wall_s, _, reached, _ in greedy:
        if reached >= ratio:
            return float(wall_s), int(episode)
    return None, None


def _trained(model, optimal, options: dict, seed: int):
    """Train as ``uav-ls-rl train`` does; the best greedy network, its mission, the state."""
    from uav_ls_rl import curriculum, dqn
    from uav_ls_rl.policy import QNetwork
    from uav_ls_rl.train_config import build_config, check_training

    assignments = options.get("set") or {}
    layers = [("set", assignments)] if assignments else []
    preset = options.get("preset")
    if preset is None and "preset" not in assignments:
        preset = dqn.auto_preset(model)
    cfg = build_config(preset, layers)
    check_training(cfg, model)
    state = dqn.new_state(model, cfg, seed)
    stopped = curriculum.train(model, cfg, state, optimal_data=optimal.collected_data,
                               episodes=options.get("episodes"),
                               time_limit_s=options.get("time_limit_s"),
                               stop_ratio=options.get("stop_ratio"))
    network = QNetwork(state.q_network.obs_size, cfg.hidden, dueling=cfg.dueling)
    network.load_state_dict(state.best_state or dqn.q_state(state.q_network))
    result = dqn.greedy_mission(model, network, cfg.encoding, cfg.shield)
    metadata = dqn.policy_metadata(model, cfg, state, seed, stopped, result,
                                   optimal.collected_data)
    return network, metadata, result, state, stopped


def _policy_bytes(network, metadata: dict) -> bytes:
    """The weights file ``uav-ls-rl train`` would write, as bytes (it travels with the row)."""
    import os
    import tempfile

    from uav_ls_rl.policy import save_policy

    with tempfile.TemporaryDirectory(prefix="uav-ls-rl-weights-") as folder:
        path = os.path.join(folder, "policy.pt")
        save_policy(path, network, metadata)
        with open(path, "rb") as f:
            return f.read()


def _train(model, optimal, options: dict, seed: int) -> dict[str, Any]:
    network, metadata, result, state, stopped = _trained(model, optimal, options, seed)
    t95, e95 = _first_reaching(state.greedy, 0.95)
    t99, e99 = _first_reaching(state.greedy, 0.99)
    return {"result": result, "episodes": state.episodes, "env_steps": state.env_steps,
            "env_steps_per_s": state.env_steps / max(state.wall_s, 1e-9),
            "time_to_95_s": t95, "episodes_to_95": e95, "time_to_99_s": t99,
            "episodes_to_99": e99, "stopped": stopped,
            "stages": json.dumps([list(stage) for stage in state.stages], default=float),
            "weights": _policy_bytes(network, metadata)}


def _policy(weights: bytes, scenario):
    """The QPolicy of a weights file's bytes, checked against ``scenario``."""
    import os
    import tempfile

    from uav_ls_rl.policy import QPolicy

    with tempfile.TemporaryDirectory(prefix="uav-ls-rl-weights-") as folder:
        path = os.path.join(folder, "policy.pt")
        with open(path, "wb") as f:
            f.write(weights)
        return QPolicy.load(path, scenario)


def _adapt(scenario, model, optimal, task: dict[str, Any]) -> dict[str, Any]:
    from uav_ls_rl.policy import QPolicy
    from uav_ls_rl.scenario import scenario_from_dict
    from uav_ls_rl.sweep.adapting import adapt_row

    options = task["options_dict"]
    if task.get("weights") is not None:
        policy = _policy(task["weights"], scenario)
    else:
        network, metadata, _, _, _ = _trained(model, optimal, options.get("train", {}),
                                              task["seed"])
        policy = QPolicy(network, model, metadata)
    return adapt_row(scenario, scenario_from_dict(task["world"]), policy, options,
                     task["seed"])


def _evaluate(scenario, options: dict, weights: bytes) -> dict[str, Any]:
    from uav_ls_rl.mission import fly

    policy = _policy(weights, scenario)
    shield = options.get("shield")
    shield = policy.metadata.get("shield", True) if shield is None else shield
    return {"result": fly(policy.model, lambda p, s: policy.act(p, s, shield=shield))}


def run_one(task: dict[str, Any]) -> dict[str, Any]:
    """Run one task of the sweep (see :func:`uav_ls_rl.sweep.engine.tasks`); return its row."""
    import datetime

    # Imports first: a fresh worker's torch import is not the run's time (nor the
    # torch._dynamo import that the first Adam optimizer of a process makes: seconds).
    import torch._dynamo  # noqa: F401

    import uav_ls_rl.dqn  # noqa: F401
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.scenario import scenario_from_dict

    row = {key: task.get(key) for key in ("run_id", "family", "index", "scenario_hash",
                                          "scenario_name", "method", "method_name",
                                          "options", "seed", "world_hash", "change")}
    weights = None
    peak = _PeakMemory()
    start = time.perf_counter()
    try:
        scenario = scenario_from_dict(task["scenario"])
        model = MissionModel(scenario)
        row["grid_points"] = model.n
        optimal, _ = optimal_mission(model)
        row["optimum"] = optimal.collected_data
        name, options = task["method_name"], task["options_dict"]
        if name == "optimal":
            found = {"result": optimal}
        elif name == "train":
            found = _train(model, optimal, options, task["seed"])
        elif name == "evaluate":
            found = _evaluate(scenario, options, task["weights"])
        elif name == "adapt":
            found = _adapt(scenario, model, optimal, task)
        elif name == "sb3":
            from uav_ls_rl.sweep.sb3 import sb3_run
            found = sb3_run(model, options, task["seed"])
        else:
            raise ValueError(f"unknown method {name}")
        result = found.pop("result")
        weights = found.pop("weights", None)
        row.update(status="ok", error="")
        row.update(found)
        row.update(collected_data=result.collected_data,
                   ratio=result.ratio_to(row["optimum"]), returned=result.returned,
                   landed_steps=result.landed_steps)
    except Exception as exc:   # a failing run is a row with its error, never a lost study
        text = str(exc).splitlines()[0] if str(exc) else ""
        row.update(status="failed", error=f"{exc.__class__.__name__}: {text}"[:300])
    row["seconds"] = time.perf_counter() - start
    row["peak_rss_mb"] = peak.mb()
    row["host"] = socket.gethostname()
    row["finished_utc"] = datetime.datetime.now(datetime.timezone.utc).isoformat(
        timespec="seconds")
    row = {key: row.get(key) for key in COLUMNS}
    if weights is not None:
        row[WEIGHTS_KEY] = weights
    return row


def weights_bytes(path) -> bytes:
    """The bytes of a weights file, bounded as every weights file is read."""
    from uav_ls_rl.files import read_user_file
    from uav_ls_rl.limits import MAX_WEIGHTS_BYTES

    return read_user_file(path, "weights file", MAX_WEIGHTS_BYTES)
