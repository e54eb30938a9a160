# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The sweep file: families x indices x methods x seeds, checked before any run starts.

    families: [{name: paper_random, count: 100}, {file: my_family.yaml, count: 10}]
    methods: [optimal, {train: {time_limit_s: 300}}, {evaluate: {weights: W}},
              {adapt: {sweep: DIR, change: moved}}, {sb3: {timesteps: 100000}}]
    seeds: [0, 1, 2]

Each run has an id (a hash of family, index, scenario hash, method and seed): a rerun of
the sweep skips the ids already in the table, and a changed option makes new ids.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_ls_rl.errors import UserError
from uav_ls_rl.families import MAX_INDEX, Family, load_family
from uav_ls_rl.files import load_user_yaml
from uav_ls_rl.schema import refusal as _fail

#: Every method a sweep names.
METHODS = ("optimal", "train", "evaluate", "adapt", "sb3")
_TRAIN = {"preset", "set", "episodes", "time_limit_s", "stop_ratio"}
#: Options each method takes, beside ``label``, ``cpus`` and ``memory_mb``.
_OPTIONS = {
    "optimal": set(),
    "train": _TRAIN,
    "evaluate": {"weights", "sweep", "train_label", "shield"},
    "adapt": {"change", "missions", "learner", "weights", "sweep", "train_label", "train"},
    "sb3": {"algorithm", "timesteps", "time_limit_s", "envs", "n_steps", "shield"},
}
_RESOURCES = {"label", "cpus", "memory_mb"}
#: Memory a run declares to Ray unless the sweep says otherwise (MiB).
DEFAULT_MEMORY_MB = {"optimal": 300, "train": 1000, "evaluate": 500, "adapt": 1000,
                     "sb3": 1500}
#: Training of an adapt run's nominal weights when it is given none.
DEFAULT_NOMINAL_TRAINING = {"episodes": 3000, "stop_ratio": 0.99}
#: Budget of a train run that gives none (as ``uav-ls-rl train``).
DEFAULT_TIME_LIMIT_S = 300.0
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Method:
    """One method of the sweep with its options and the resources each run declares."""

    name: str
    label: str
    options: dict[str, Any]
    cpus: float
    memory_mb: float

    @property
    def key(self) -> str:
        """Canonical text of the method and options (resources excluded): part of run ids."""
        return json.dumps([self.name, self.options], sort_keys=True, separators=(",", ":"))

    @property
    def seeded(self) -> bool:
        """Whether the seed changes the run (the optimum is the same for every seed)."""
        return self.name != "optimal"


@dataclass(frozen=True)
class FamilyCount:
    """A family and how many of its indices the sweep runs (``0..count-1``)."""

    family: Family
    count: int
    start: int = 0


@dataclass
class SweepSpec:
    """A checked sweep file."""

    families: list[FamilyCount]
    methods: list[Method]
    seeds: list[int]
    source: str = "sweep"


def _positive(value: Any, key: str, integer: bool = False) -> float:
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not value > 0:
        kind = "a positive integer" if integer else "a positive number"
        raise _fail(key, f"must be {kind}, got {value!r}"[:120])
    return value


def _family(entry: Any, i: int, base: Path) -> FamilyCount:
    key = f"families[{i}]"
    if not isinstance(entry, dict) or not set(entry) <= {"name", "file", "count", "start"} \
            or ("name" in entry) == ("file" in entry) or "count" not in entry:
        raise _fail(key, "must be {name: FAMILY, count: N} or {file: FAMILY.yaml, count: N}")
    if "file" in entry:
        source = Path(str(entry["file"]))
        family = load_family(source if source.is_absolute() else base / source)
    else:
        family = load_family(str(entry["name"]))
    count = int(_positive(entry["count"], f"{key}.count", integer=True))
    start = entry.get("start", 0)
    if isinstance(start, bool) or not isinstance(start, int) or start < 0 \
            or start + count - 1 > MAX_INDEX:
        raise _fail(f"{key}.start", f"indices must lie in 0..{MAX_INDEX}")
    return FamilyCount(family, count, start)


def _method(entry: Any, i: int, base: Path) -> Method:
    key = f"methods[{i}]"
    if isinstance(entry, str):
        name, options = entry, {}
    elif isinstance(entry, dict) and len(entry) == 1:
        name, options = next(iter(entry.items()))
        options = {} if options is None else options
    else:
        raise _fail(key, "must be a method name or {METHOD: {OPTION: VALUE}}")
    if name not in METHODS:
        raise _fail(key, f"unknown method {name!r}; methods: {', '.join(METHODS)}"[:160])
    if not isinstance(options, dict):
        raise _fail(f"{key}.{name}", "options must be a mapping")
    unknown = set(options) - _OPTIONS[name] - _RESOURCES
    if unknown:
        raise _fail(f"{key}.{name}.{sorted(map(str, unknown))[0]}",
                    f"unknown option (options: {', '.join(sorted(_OPTIONS[name]))})")
    where = f"{key}.{name}"
    cpus = float(_positive(options.get("cpus", 1), f"{where}.cpus"))
    memory_mb = float(_positive(options.get("memory_mb", DEFAULT_MEMORY_MB[name]),
                                f"{where}.memory_mb"))
    label = options.get("label", name)
    if not isinstance(label, str) or not label or not label.isprintable() or len(label) > 40:
        raise _fail(f"{where}.label", "must be printable text of 1 to 40 characters")
    run_options = {k: v for k, v in options.items() if k not in _RESOURCES}
    if name == "train":
        run_options = _train_options(run_options, where)
    elif name == "evaluate":
        run_options = _weights_options(run_options, where, base, required=True)
    elif name == "adapt":
        run_options = _adapt_options(run_options, where, base)
    elif name == "sb3":
        run_options = _sb3_options(run_options, where)
    return Method(name, label, run_options, cpus, memory_mb)


def _train_options(options: dict, where: str) -> dict:
    from uav_ls_rl.train_config import build_config

    preset = options.get("preset")
    if preset is not None and preset not in ("default", "paper", "fine"):
        raise _fail(f"{where}.preset", f"must be default, paper or fine, got {preset!r}"[:120])
    assignments = options.get("set", {})
    if not isinstance(assignments, dict):
        raise _fail(f"{where}.set", "must be a mapping of DqnConfig fields to values")
    # The same checks as --set, once, before any run starts.
    build_config(preset or "default", [(f"{where}.set", assignments)] if assignments else [])
    if "episodes" in options:
        _positive(options["episodes"], f"{where}.episodes", integer=True)
    if "time_limit_s" in options:
        _positive(options["time_limit_s"], f"{where}.time_limit_s")
    if "stop_ratio" in options:
        ratio = options["stop_ratio"]
        if isinstance(ratio, bool) or not isinstance(ratio, (int, float)) or not 0 < ratio <= 1:
            raise _fail(f"{where}.stop_ratio", f"must be in (0, 1], got {ratio!r}"[:120])
    if "episodes" not in options and "time_limit_s" not in options:
        options = {**options, "time_limit_s": DEFAULT_TIME_LIMIT_S}
    return options


def _weights_options(options: dict, where: str, base: Path, required: bool) -> dict:
    """``weights`` (a file or folder) or ``sweep`` (a sweep folder, its train rows' weights)."""
    if "weights" in options and "sweep" in options:
        raise _fail(f"{where}.weights", "give weights or sweep, not both")
    if "train_label" in options and "sweep" not in options:
        raise _fail(f"{where}.train_label", "needs sweep: the folder of a sweep")
    key = "weights" if "weights" in options else "sweep" if "sweep" in options else None
    if key is None:
        if required:
            raise _fail(f"{where}.weights", "missing: a weights file, a folder holding "
                                            "<scenario_hash>.pt or <scenario_hash>/policy.pt, "
                                            "or sweep: a sweep folder")
        return options
    path = Path(str(options[key]))
    path = path if path.is_absolute() else base / path
    if not path.exists():
        raise _fail(f"{where}.{key}", f"{path}: no such file or folder")
    if key == "sweep" and not (path / "results.csv").is_file():
        raise _fail(f"{where}.sweep", f"{path}: holds no results.csv of a sweep")
    label = options.get("train_label")
    if label is not None and not isinstance(label, str):
        raise _fail(f"{where}.train_label", "must be the label of a train method")
    shield = options.get("shield")
    if shield is not None and not isinstance(shield, bool):
        raise _fail(f"{where}.shield", "must be true or false")
    return {**options, key: str(path.resolve())}


def _adapt_options(options: dict, where: str, base: Path) -> dict:
    from uav_ls_rl.sweep.worlds import CHANGES

    options = _weights_options(options, where, base, required=False)
    changes = options.get("change", list(CHANGES))
    changes = [changes] if isinstance(changes, str) else changes
    if not isinstance(changes, list) or not changes or not all(c in CHANGES for c in changes):
        raise _fail(f"{where}.change", f"must be one or a list of {', '.join(CHANGES)}")
    if "missions" in options:
        from uav_ls_rl.limits import MAX_ADAPT_MISSIONS
        missions = _positive(options["missions"], f"{where}.missions", integer=True)
        if missions > MAX_ADAPT_MISSIONS:
            raise _fail(f"{where}.missions", f"at most {MAX_ADAPT_MISSIONS}")
    learner = options.get("learner", "model")
    if learner not in ("model", "dqn", "live"):
        raise _fail(f"{where}.learner", f"must be model, dqn or live, got {learner!r}"[:120])
    training = options.get("train", DEFAULT_NOMINAL_TRAINING)
    if "train" in options and ("weights" in options or "sweep" in options):
        raise _fail(f"{where}.train", "trains nominal weights: give it, or weights/sweep")
    if not isinstance(training, dict) or not set(training) <= _TRAIN:
        raise _fail(f"{where}.train", f"must be a mapping of {', '.join(sorted(_TRAIN))}")
    if "weights" not in options and "sweep" not in options:
        options = {**options, "train": _train_options(dict(training), f"{where}.train")}
    return {**options, "change": changes, "learner": learner}


def _sb3_options(options: dict, where: str) -> dict:
    from uav_ls_rl.sweep.sb3 import ALGORITHMS, require_sb3

    require_sb3()
    algorithm = options.get("algorithm", "maskable_ppo")
    if algorithm not in ALGORITHMS:
        raise _fail(f"{where}.algorithm", f"must be {' or '.join(ALGORITHMS)}, got "
                                          f"{algorithm!r}"[:120])
    for key in ("timesteps", "envs", "n_steps"):
        if key in options:
            _positive(options[key], f"{where}.{key}", integer=True)
    if "time_limit_s" in options:
        _positive(options["time_limit_s"], f"{where}.time_limit_s")
    if "shield" in options and not isinstance(options["shield"], bool):
        raise _fail(f"{where}.shield", "must be true or false")
    return {**options, "algorithm": algorithm}


def parse_spec(data: Any, source: str = "sweep", base: str | os.PathLike = ".") -> SweepSpec:
    """Check a parsed sweep file; relative paths are relative to ``base``."""
    base = Path(base)
    if not isinstance(data, dict):
        raise _fail("sweep", "must be a mapping with families, methods and seeds")
    unknown = set(data) - {"families", "methods", "seeds"}
    if unknown:
        raise _fail(str(sorted(map(str, unknown))[0])[:40], "unknown key (keys: families, "
                                                            "methods, seeds)")
    for key in ("families", "methods"):
        if not isinstance(data.get(key), list) or not data[key]:
            raise _fail(key, "must be a non-empty list")
    seeds = data.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2 ** 63 for s in seeds):
        raise _fail("seeds", "must be a non-empty list of integers in 0..2**63-1")
    if len(set(seeds)) != len(seeds):
        raise _fail("seeds", "lists a seed twice")
    families = [_family(entry, i, base) for i, entry in enumerate(data["families"])]
    names = [f.family.name for f in families]
    if len(set(names)) != len(names):
        raise _fail("families", "lists a family twice")
    methods = [_method(entry, i, base) for i, entry in enumerate(data["methods"])]
    labels = [m.label for m in methods]
    if len(set(labels)) != len(labels):
        raise _fail("methods", "two methods share a label: give each a distinct 'label'")
    spec = SweepSpec(families, methods, list(seeds), source)
    runs_per_scenario = sum(len(seeds) if m.seeded else 1 for m in methods)
    total = sum(f.count for f in families) * runs_per_scenario
    if total > MAX_RUNS:
        raise _fail("sweep", f"{total:,} runs, above the limit {MAX_RUNS:,}")
    return spec


def load_spec(path: str | os.PathLike) -> SweepSpec:
    """Read and check a sweep file."""
    data = load_user_yaml(path, "sweep file")
    try:
        return parse_spec(data, str(path), Path(path).resolve().parent)
    except UserError as exc:
        raise UserError(f"{path}: {exc}") from None


def run_id(family: str, index: int, scenario_hash: str, method: Method, seed: int | None) -> str:
    """The id of one run: the same run in any sweep, on any machine, has the same id."""
    text = json.dumps([family, index, scenario_hash, method.key, seed], separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]
