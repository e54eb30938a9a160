# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Scenario families: random scenarios drawn from a small YAML, one per index, the same everywhere.

A family file fixes the grid, the UAV and the channel, and gives ranges for what is drawn
per index: user count, clusters and spread, landing spots, buildings, SNR, fading. A value
is a number (fixed), ``[low, high]`` (uniform; integers for counts) or, for ``fading`` and
``grid.points``, a list of choices. ``family_scenario(family, index)`` draws from Python's
``random.Random`` seeded by the family's name, seed and the index, using only
``random()``, whose sequence Python keeps the same across versions and machines, so a
family name and an index give the same scenario, and the same content hash, everywhere.
Shipped families live in ``config/families/``.
"""

from __future__ import annotations

import math
import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_ls_rl.errors import UserError
from uav_ls_rl.files import load_user_yaml, shown_path
from uav_ls_rl.scenario import FADING_MODELS, Scenario, scenario_from_dict
from uav_ls_rl.schema import checked_mapping
from uav_ls_rl.schema import refusal as _fail
from uav_ls_rl.share import shipped_yaml_files

#: Largest index of a family (``count`` in a sweep is at most this plus one).
MAX_INDEX = 10 ** 9
#: Tries to place a landing spot off every building footprint before giving up.
_SPOT_TRIES = 200

_SCHEMA: dict[str, dict[str, bool]] = {
    # section -> {key: required}
    "": {"name": True, "seed": False, "grid": True, "uav": True, "channel": True,
         "users": True, "landing_spots": False, "buildings": False},
    "grid": {"size_m": True, "cell_m": False, "points": False},
    "uav": {"start_m": True, "final_m": True, "altitude_m": True, "speed_mps": True,
            "battery_wh": True, "flight_power_w": True, "comm_power_w": True},
    "channel": {"cell_edge_snr_db": True, "path_loss_exponent": False, "fading": False,
                "rayleigh_sigma": False, "nlos_factor": False},
    "users": {"count": True, "clusters": False, "spread_m": False},
    "landing_spots": {"count": True},
    "buildings": {"count": True, "width_m": False, "height_m": False},
}


@dataclass(frozen=True)
class Family:
    """A validated family file: the raw sections, each value fixed or a range."""

    name: str
    seed: int
    spec: dict[str, Any]
    source: str

    def scenario(self, index: int) -> Scenario:
        """The scenario of ``index`` (see :func:`family_scenario`)."""
        return family_scenario(self, index)


def _section(value: Any, key: str) -> dict:
    return checked_mapping(value, key, _SCHEMA[key], "family")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def _check_range(value: Any, key: str, integer: bool = False) -> None:
    """A number or ``[low, high]`` with low <= high (integers where ``integer``)."""
    kind = "an integer" if integer else "a number"
    ok = (lambda v: isinstance(v, int) and not isinstance(v, bool)) if integer else _is_number
    if isinstance(value, list):
        if len(value) != 2 or not all(ok(v) for v in value):
            raise _fail(key, f"must be {kind} or [low, high]")
        if value[0] > value[1]:
            raise _fail(key, f"low {value[0]} is greater than high {value[1]}")
        low = value[0]
    elif ok(value):
        low = value
    else:
        raise _fail(key, f"must be {kind} or [low, high], got {type(value).__name__}")
    if integer and low < 0:
        raise _fail(key, f"must not be negative, got {low}")


def family_from_dict(data: Any, source: str = "family") -> Family:
    """Validate a parsed family file (the scenario keys themselves are checked when drawn)."""
    top = _section(data, "")
    name = top["name"]
    if not isinstance(name, str) or not name or not name.isprintable() or len(name) > 60:
        raise _fail("name", "must be printable text of 1 to 60 characters")
    seed = top.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
        raise _fail("seed", f"must be an integer in 0..2**63-1, got {seed!r}"[:120])
    for key in ("grid", "uav", "channel", "users"):
        _section(top[key], key)
    for key in ("landing_spots", "buildings"):
        if key in top:
            _section(top[key], key)
    grid = top["grid"]
    if ("cell_m" in grid) == ("points" in grid):
        raise _fail("grid", "give exactly one of cell_m and points")
    if "points" in grid:
        points = grid["points"]
        points = points if isinstance(points, list) else [points]
        if not points or not all(isinstance(p, int) and not isinstance(p, bool) and p >= 2
                                 for p in points):
            raise _fail("grid.points", "must be an integer of at least 2 or a list of them")
    for key in ("cell_edge_snr_db", "path_loss_exponent", "rayleigh_sigma", "nlos_factor"):
        if key in top["channel"]:
            _check_range(top["channel"][key], f"channel.{key}")
    fading = top["channel"].get("fading", "rayleigh_db")
    for choice in fading if isinstance(fading, list) else [fading]:
        if choice not in FADING_MODELS:
            raise _fail("channel.fading", f"must be one of {', '.join(FADING_MODELS)} or a "
                                          f"list of them")
    users = top["users"]
    _check_range(users["count"], "users.count", integer=True)
    _check_range(users.get("clusters", 1), "users.clusters", integer=True)
    _check_range(users.get("spread_m", 100), "users.spread_m")
    for key in ("landing_spots", "buildings"):
        _check_range(top.get(key, {"count": 0})["count"], f"{key}.count", integer=True)
    for key in ("width_m", "height_m"):
        _check_range(top.get("buildings", {}).get(key, 50), f"buildings.{key}")
    return Family(name=name, seed=seed, spec=top, source=source)


def shipped_families() -> dict[str, Path]:
    """Shipped family files by name (the file stem): the source tree, then ``share/``."""
    return shipped_yaml_files("config/families")


def load_family(spec: str | os.PathLike) -> Family:
    """A family file, or a shipped family by name such as ``paper_random``."""
    shipped = shipped_families()
    path = Path(spec)
    if str(spec) in shipped and not path.exists():
        path = shipped[str(spec)]
    elif not path.is_file():
        raise UserError(f"{shown_path(spec)}: no such family file (shipped families: "
                        f"{', '.join(sorted(shipped)) or 'none found'})")
    data = load_user_yaml(path, "family file")
    try:
        return family_from_dict(data, str(path))
    except UserError as exc:
        raise UserError(f"{path}: {exc}") from None


class _Draws:
    """Uniform, integer, choice and normal draws built on ``random()`` alone (stable)."""

    def __init__(self, key: str):
        self._rng = random.Random(key)

    def uniform(self, value) -> float:
        if isinstance(value, list):
            return value[0] + (value[1] - value[0]) * self._rng.random()
        return float(value)

    def integer(self, value) -> int:
        if isinstance(value, list):
            return min(value[1], value[0] + int(self._rng.random() * (value[1] - value[0] + 1)))
        return int(value)

    def choice(self, values):
        if not isinstance(values, list):
            return values
        return values[min(len(values) - 1, int(self._rng.random() * len(values)))]

    def normal(self) -> float:
        """Box-Muller: one standard normal from two uniforms."""
        u = 1.0 - self._rng.random()
        return math.sqrt(-2.0 * math.log(u)) * math.cos(2.0 * math.pi * self._rng.random())


def _clip(value: float, size_m: float) -> float:
    return round(min(max(value, 0.0), size_m), 1)


def family_scenario(family: Family, index: int) -> Scenario:
    """Draw scenario ``index`` of ``family``; a UserError if it breaks a scenario rule."""
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index <= MAX_INDEX:
        raise UserError(f"family {family.name}: index must be in 0..{MAX_INDEX}, got {index}")
    spec = family.spec
    draw = _Draws(f"uav_ls_rl.family/{family.name}/{family.seed}/{index}")
    size = float(spec["grid"]["size_m"])
    if "points" in spec["grid"]:
        cell = size / (draw.choice(spec["grid"]["points"]) - 1)
    else:
        cell = float(spec["grid"]["cell_m"])
    cells = max(1, round(size / cell))

    channel = {key: (draw.uniform(value) if key != "fading" else draw.choice(value))
               for key, value in spec["channel"].items()}
    buildings = []
    rule = spec.get("buildings", {"count": 0})
    for _ in range(draw.integer(rule["count"])):
        width, depth = draw.uniform(rule.get("width_m", 50)), draw.uniform(rule.get("width_m", 50))
        x, y = draw.uniform([0, size]), draw.uniform([0, size])
        buildings.append({"x_m": [_clip(x - width / 2, size), _clip(x + width / 2, size)],
                          "y_m": [_clip(y - depth / 2, size), _clip(y + depth / 2, size)],
                          "height_m": round(draw.uniform(rule.get("height_m", 50)), 1)})

    users_rule = spec["users"]
    count = draw.integer(users_rule["count"])
    clusters = max(1, min(count, draw.integer(users_rule.get("clusters", 1))))
    spread = draw.uniform(users_rule.get("spread_m", 100))
    centres = [(draw.uniform([0, size]), draw.uniform([0, size])) for _ in range(clusters)]
    users = []
    for k in range(count):
        cx, cy = centres[k % clusters]
        users.append([_clip(cx + spread * draw.normal(), size),
                      _clip(cy + spread * draw.normal(), size)])

    spots: list[list[float]] = []
    for _ in range(draw.integer(spec.get("landing_spots", {"count": 0})["count"])):
        for _ in range(_SPOT_TRIES):
            spot = [draw.integer([0, cells]) * cell, draw.integer([0, cells]) * cell]
            covered = any(b["x_m"][0] <= spot[0] <= b["x_m"][1]
                          and b["y_m"][0] <= spot[1] <= b["y_m"][1] for b in buildings)
            if not covered and spot not in spots:
                break
        else:
            raise UserError(f"family {family.name}, index {index}: no free grid point for a "
                            f"landing spot in {_SPOT_TRIES} tries")
        spots.append(spot)

    data = {"name": f"{family.name}_{index}", "grid": {"size_m": size, "cell_m": cell},
            "uav": dict(spec["uav"]), "channel": channel, "users_m": users,
            "landing_spots_m": spots, "obstacles": buildings}
    try:
        return scenario_from_dict(data)
    except UserError as exc:
        raise UserError(f"family {family.name}, index {index}: {exc}") from None
