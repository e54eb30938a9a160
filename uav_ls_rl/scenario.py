# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Scenario files: loading, validation against docs/model.md, normalization and content hash.

A scenario is the whole mission: grid, UAV, channel, users, landing spots, obstacles.
Validation rejects anything docs/model.md does not allow with a :class:`UserError` whose
one-line message names the key and the reason.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from uav_ls_rl import limits
from uav_ls_rl.errors import UserError
from uav_ls_rl.files import load_user_yaml, shown_path
from uav_ls_rl.grid import grid_steps, on_grid, snap_m
from uav_ls_rl.limits import quoted
from uav_ls_rl.schema import checked_mapping
from uav_ls_rl.schema import refusal as _fail
from uav_ls_rl.share import share_paths, shipped_yaml_files

FADING_MODELS = ("rayleigh_db", "rayleigh", "none")
Point = tuple[float, float]


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned box standing on the ground: ``[x0,x1] x [y0,y1] x [0,height_m]``."""

    x_m: Point
    y_m: Point
    height_m: float


@dataclass(frozen=True)
class Scenario:
    """A validated, normalized mission scenario (all lengths in metres)."""

    name: str
    size_m: float
    cell_m: float
    start_m: Point
    final_m: Point
    altitude_m: float
    speed_mps: float
    battery_wh: float
    flight_power_w: float
    comm_power_w: float
    cell_edge_snr_db: float
    path_loss_exponent: float
    fading: str
    rayleigh_sigma: float
    nlos_factor: float
    users_m: tuple[Point, ...]
    landing_spots_m: tuple[Point, ...]
    obstacles: tuple[Obstacle, ...]

    @property
    def grid_points(self) -> int:
        """Grid points per axis, ``n = size_m / cell_m + 1``."""
        return grid_steps(self.size_m, self.cell_m) + 1

    @property
    def step_s(self) -> float:
        """Duration of every action, ``dt = cell_m / speed_mps``."""
        return self.cell_m / self.speed_mps

    def to_dict(self) -> dict[str, Any]:
        """Return the scenario in the YAML file's layout, with defaults filled in."""
        return {
            "name": self.name,
            "grid": {"size_m": self.size_m, "cell_m": self.cell_m},
            "uav": {
                "start_m": list(self.start_m),
                "final_m": list(self.final_m),
                "altitude_m": self.altitude_m,
                "speed_mps": self.speed_mps,
                "battery_wh": self.battery_wh,
                "flight_power_w": self.flight_power_w,
                "comm_power_w": self.comm_power_w,
            },
            "channel": {
                "cell_edge_snr_db": self.cell_edge_snr_db,
                "path_loss_exponent": self.path_loss_exponent,
                "fading": self.fading,
                "rayleigh_sigma": self.rayleigh_sigma,
                "nlos_factor": self.nlos_factor,
            },
            "users_m": [list(u) for u in self.users_m],
            "landing_spots_m": [list(p) for p in self.landing_spots_m],
            "obstacles": [
                {"x_m": list(o.x_m), "y_m": list(o.y_m), "height_m": o.height_m}
                for o in self.obstacles
            ],
        }

    @property
    def content_hash(self) -> str:
        """SHA-256 of the normalized values, ``name`` excluded: matches weights to scenarios."""
        return _content_hash(self.to_dict())


@dataclass(frozen=True)
class FleetScenario:
    """A validated fleet: one :class:`Scenario` per UAV, each the same world seen by that UAV.

    The members differ only in their UAV block; a fleet of one is exactly its member, with
    the member's name, file layout and content hash.
    """

    members: tuple[Scenario, ...]

    @property
    def size(self) -> int:
        """Number of UAVs."""
        return len(self.members)

    @property
    def name(self) -> str:
        """The scenario's name."""
        return self.members[0].name

    def to_dict(self) -> dict[str, Any]:
        """Return the file layout: ``uav:`` for a fleet of one, else a ``uavs:`` list."""
        data = self.members[0].to_dict()
        if self.size > 1:
            data = {key: value for key, value in data.items() if key != "uav"}
            data["uavs"] = [member.to_dict()["uav"] for member in self.members]
        return data

    @property
    def content_hash(self) -> str:
        """SHA-256 of the normalized values, ``name`` excluded (a fleet of one: its member's)."""
        return _content_hash(self.to_dict())


def _content_hash(values: dict[str, Any]) -> str:
    values = {key: value for key, value in values.items() if key != "name"}
    canonical = json.dumps(values, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


_SCHEMA: dict[str, dict[str, bool]] = {
    # section -> {key: required}
    "": {"name": True, "grid": True, "uav": False, "uavs": False, "channel": True,
         "users_m": True, "landing_spots_m": False, "obstacles": False},
    "grid": {"size_m": True, "cell_m": True},
    "uav": {"start_m": True, "final_m": True, "altitude_m": True, "speed_mps": True,
            "battery_wh": True, "flight_power_w": True, "comm_power_w": True},
    "channel": {"cell_edge_snr_db": True, "path_loss_exponent": False, "fading": False,
                "rayleigh_sigma": False, "nlos_factor": False},
    "obstacle": {"x_m": True, "y_m": True, "height_m": True},
}
_CHANNEL_DEFAULTS = {"path_loss_exponent": 2.0, "fading": "rayleigh_db",
                     "rayleigh_sigma": 1.0, "nlos_factor": 0.01}


def _mapping(value: Any, key: str, section: str) -> dict:
    return checked_mapping(value, key, _SCHEMA[section], "scenario")


def _number(value: Any, key: str, kind: str | None = None) -> float:
    """A finite number within ``limits.PHYSICAL_RANGES[kind or key]``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(key, f"must be a number, got {type(value).__name__}")
    low, high, positive = limits.PHYSICAL_RANGES[kind or key]
    try:
        number = float(value)
    except OverflowError:   # an integer beyond float range
        if value > 0:
            raise _fail(key, f"must be at most {high:g}, got {quoted(value)}") from None
        raise _fail(key, f"must be at least {low:g}, got {quoted(value)}") from None
    if not math.isfinite(number):
        raise _fail(key, f"must be finite, got {quoted(value)}")
    if positive and number <= 0:
        raise _fail(key, f"must be positive, got {quoted(value)}")
    if number < low:
        raise _fail(key, f"must be at least {low:g}, got {quoted(value)}")
    if number > high:
        raise _fail(key, f"must be at most {high:g}, got {quoted(value)}")
    return number


def _pair(value: Any, key: str) -> Point:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise _fail(key, "must be a list of two numbers [x, y]")
    return (_number(value[0], f"{key}[0]", "coordinate"),
            _number(value[1], f"{key}[1]", "coordinate"))


def _point_list(value: Any, key: str, most: int) -> list[Point]:
    if not isinstance(value, (list, tuple)):
        raise _fail(key, f"must be a list of [x, y] points, got {type(value).__name__}")
    if len(value) > most:
        raise _fail(key, f"{len(value):,} points, above the limit {most:,} "
                         f"(see docs/limits.md)")
    return [_pair(v, f"{key}[{i}]") for i, v in enumerate(value)]


def _in_area(point: Point, key: str, size_m: float) -> None:
    for axis, coord in zip("xy", point):
        if not 0.0 <= coord <= size_m:
            raise _fail(key, f"{axis} = {coord:g} is outside the area [0, {size_m:g}]")


def _on_grid(point: Point, key: str, size_m: float, cell_m: float) -> None:
    _in_area(point, key, size_m)
    for axis, coord in zip("xy", point):
        if not on_grid(coord, cell_m):
            raise _fail(key, f"{axis} = {coord:g} is not a grid point (multiple of cell_m "
                             f"= {cell_m:g})")


def fleet_from_dict(data: Any) -> FleetScenario:
    """Validate a parsed scenario file (``uav:`` or ``uavs:``) and return its fleet."""
    top = _mapping(data, "", "")
    if not isinstance(top["name"], str):
        raise _fail("name", f"must be a string, got {type(top['name']).__name__}")
    if len(top["name"]) > limits.MAX_NAME_CHARS or not top["name"].isprintable():
        raise _fail("name", f"must be printable text of at most {limits.MAX_NAME_CHARS} "
                            f"characters")

    grid = _mapping(top["grid"], "grid", "grid")
    size_m = _number(grid["size_m"], "grid.size_m")
    cell_m = _number(grid["cell_m"], "grid.cell_m")
    cells = size_m / cell_m
    most = limits.MAX_GRID_POINTS_PER_AXIS
    if not cells <= most - 1 + 1e-9:
        raise _fail("grid.cell_m", f"{cell_m:g} makes a grid of more than {most} points per "
                                   f"axis")
    if not on_grid(size_m, cell_m):
        raise _fail("grid.cell_m", f"{cell_m:g} does not divide size_m = {size_m:g}")

    uavs = _uav_blocks(top, size_m, cell_m)

    channel = dict(_CHANNEL_DEFAULTS)
    channel.update(_mapping(top["channel"], "channel", "channel"))
    snr_db = _number(channel["cell_edge_snr_db"], "channel.cell_edge_snr_db")
    alpha = _number(channel["path_loss_exponent"], "channel.path_loss_exponent")
    fading = channel["fading"]
    if not isinstance(fading, str) or fading not in FADING_MODELS:
        raise _fail("channel.fading", f"must be one of {', '.join(FADING_MODELS)}, "
                                      f"got {quoted(fading)}")
    sigma = _number(channel["rayleigh_sigma"], "channel.rayleigh_sigma")
    nlos = _number(channel["nlos_factor"], "channel.nlos_factor")

    users = _point_list(top["users_m"], "users_m", limits.MAX_USERS)
    for i, user in enumerate(users):
        _in_area(user, f"users_m[{i}]", size_m)

    spots = _point_list(top.get("landing_spots_m") or [], "landing_spots_m",
                        int(round(cells)) ** 2 + 2 * int(round(cells)) + 1)
    for i, spot in enumerate(spots):
        _on_grid(spot, f"landing_spots_m[{i}]", size_m, cell_m)
    spots = sorted({snap_m(spot, cell_m) for spot in spots})

    raw_obstacles = top.get("obstacles") or []
    if not isinstance(raw_obstacles, (list, tuple)):
        raise _fail("obstacles", f"must be a list, got {type(raw_obstacles).__name__}")
    if len(raw_obstacles) > limits.MAX_OBSTACLES:
        raise _fail("obstacles", f"{len(raw_obstacles):,} boxes, above the limit "
                                 f"{limits.MAX_OBSTACLES:,} (see docs/limits.md)")
    obstacles = []
    for i, raw in enumerate(raw_obstacles):
        key = f"obstacles[{i}]"
        box = _mapping(raw, key, "obstacle")
        xs = _pair(box["x_m"], f"{key}.x_m")
        ys = _pair(box["y_m"], f"{key}.y_m")
        for axis, (lo, hi) in (("x_m", xs), ("y_m", ys)):
            if lo > hi:
                raise _fail(f"{key}.{axis}", f"min {lo:g} is greater than max {hi:g}")
        height = _number(box["height_m"], f"{key}.height_m", "obstacle.height_m")
        obstacles.append(Obstacle(xs, ys, height))
    obstacles.sort(key=lambda o: (o.x_m, o.y_m, o.height_m))

    members = tuple(Scenario(
        name=top["name"], size_m=size_m, cell_m=cell_m, **uav,
        cell_edge_snr_db=snr_db, path_loss_exponent=alpha, fading=fading,
        rayleigh_sigma=sigma, nlos_factor=nlos, users_m=tuple(users),
        landing_spots_m=tuple(spots), obstacles=tuple(obstacles),
    ) for uav in uavs)
    for member in members:
        limits.check_scenario_work(member)
    return FleetScenario(members)


def scenario_from_dict(data: Any) -> Scenario:
    """Validate a parsed scenario file of one UAV and return the normalized :class:`Scenario`.

    A ``uavs:`` list of one is that UAV's scenario; a larger fleet is refused in one line,
    as the commands that take this function fly one UAV.
    """
    fleet = fleet_from_dict(data)
    if fleet.size > 1:
        raise _fail("uavs", f"a fleet of {fleet.size} UAVs; this command flies one UAV "
                            "(a fleet flies with uav-ls-rl optimal, plan, plot, train, "
                            "evaluate and demo, and launch/fleet.launch.py)")
    return fleet.members[0]


def _uav_blocks(top: dict, size_m: float, cell_m: float) -> list[dict[str, Any]]:
    """The UAV blocks of ``uav:`` (a fleet of one) or ``uavs:``, with the fleet's rules."""
    if ("uav" in top) == ("uavs" in top):
        raise _fail("uav", "a scenario has exactly one of uav (one UAV) and uavs (a fleet)")
    if "uav" in top:
        keyed = [("uav", top["uav"])]
    else:
        raw = top["uavs"]
        if not isinstance(raw, (list, tuple)) or not raw:
            raise _fail("uavs", "must be a non-empty list of UAV blocks")
        if len(raw) > limits.MAX_FLEET_UAVS:
            raise _fail("uavs", f"{len(raw):,} UAVs, above the limit {limits.MAX_FLEET_UAVS} "
                                "(see docs/limits.md)")
        keyed = [(f"uavs[{i}]", block) for i, block in enumerate(raw)]
    blocks = []
    for key, raw_block in keyed:
        block = _mapping(raw_block, key, "uav")
        uav: dict[str, Any] = {}
        for name in ("start_m", "final_m"):
            point = _pair(block[name], f"{key}.{name}")
            _on_grid(point, f"{key}.{name}", size_m, cell_m)
            uav[name] = snap_m(point, cell_m)
        for name in ("altitude_m", "speed_mps", "battery_wh", "flight_power_w",
                     "comm_power_w"):
            uav[name] = _number(block[name], f"{key}.{name}", f"uav.{name}")
        blocks.append(uav)
    for i, uav in enumerate(blocks[1:], start=1):
        if uav["speed_mps"] != blocks[0]["speed_mps"]:
            raise _fail(f"uavs[{i}].speed_mps", f"{uav['speed_mps']:g} differs from uavs[0]'s "
                        f"{blocks[0]['speed_mps']:g} (the fleet shares one step time)")
    for name in ("start_m", "final_m"):
        seen: dict[Point, int] = {}
        for i, uav in enumerate(blocks):
            if uav[name] in seen:
                x, y = uav[name]
                raise _fail(f"uavs[{i}].{name}", f"({x:g}, {y:g}) is also uavs[{seen[uav[name]]}]"
                                                 f"'s {name}: each UAV needs its own")
            seen[uav[name]] = i
    return blocks


def scenario_dirs() -> list[Path]:
    """Where shipped scenarios live: the source tree, then installed ``share/`` folders."""
    return share_paths("config/scenarios")


def shipped_scenarios() -> dict[str, Path]:
    """Shipped scenario files by name (the file stem)."""
    return shipped_yaml_files("config/scenarios")


def resolve_scenario_path(spec: str | os.PathLike) -> Path:
    """Find a scenario file: the path as given, or a shipped name like ``paper_fig3_snr10``."""
    path = Path(spec)
    try:
        if path.exists():
            return path
    except OSError as exc:   # a name too long, a loop of links, ...
        raise UserError(f"{shown_path(spec)}: cannot open scenario file "
                        f"({exc.strerror or exc.__class__.__name__})") from None
    shipped = shipped_scenarios()
    if str(spec) in shipped:
        return shipped[str(spec)]
    names = ", ".join(sorted(shipped)) or "none found"
    raise UserError(f"{shown_path(spec)}: no such scenario file (shipped scenarios: "
                    f"{names})")


def load_scenario(spec: str | os.PathLike) -> Scenario:
    """Load and validate a scenario file of one UAV, or a shipped scenario by name.

    Raises :class:`UserError` with ``"<file>: <key>: <reason>"`` on any violation.
    """
    return _load(spec, scenario_from_dict)


def load_fleet(spec: str | os.PathLike) -> FleetScenario:
    """Load and validate a scenario file of one UAV or of a fleet (``uavs:``)."""
    return _load(spec, fleet_from_dict)


def _load(spec, parse):
    path = resolve_scenario_path(spec)
    data = load_user_yaml(path, "scenario file")
    try:
        return parse(data)
    except UserError as exc:
        raise UserError(f"{path}: {exc}") from None


def dump_scenario(scenario: Scenario | FleetScenario) -> str:
    """YAML text of a scenario; ``load_scenario`` of it gives the same scenario back."""
    return yaml.safe_dump(scenario.to_dict(), sort_keys=False, default_flow_style=None)
