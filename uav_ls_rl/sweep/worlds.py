# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The true world of an ``adapt`` run: a drawn perturbation of its nominal scenario.

The kinds of change are those of the adaptation benchmark's family (``bench/bench_adapt.py``),
drawn on any grid: only users, obstacles and the channel differ, as ``uav-ls-rl adapt``
requires. The draw depends on the nominal scenario's content hash and the kind only, so a
family index and a kind give the same true world in every sweep, on every machine; the
seeds of a sweep change fading and learner, not the world.

- ``moved``: the half of the users nearest a drawn user moves 30-50 % of the area's side
  in a drawn direction (kept inside the area);
- ``added``: a new cluster of half as many users again (at least 2) at a drawn point;
- ``removed``: the half of the users nearest a drawn user is gone (one user stays at least);
- ``buildings``: 1-2 unmapped buildings, 60-100 m wide and 100-200 m high, by a drawn user;
- ``snr``: the cell-edge SNR shifted by 6-15 dB, up or down;
- ``spot_blocked``: an unmapped 200 m building beside the landing spot the nominal optimum
  rests on (the first spot if it rests on none), between it and the users: the spot stays,
  its rates collapse. A scenario without landing spots has no spot to block (a failed row).
"""

from __future__ import annotations

import hashlib

import numpy as np

from uav_ls_rl.errors import UserError
from uav_ls_rl.scenario import Scenario, scenario_from_dict

CHANGES = ("moved", "added", "removed", "buildings", "snr", "spot_blocked")


def _rng(nominal: Scenario, change: str) -> np.random.Generator:
    digest = hashlib.sha256(f"{nominal.content_hash}:{change}".encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def _nearest_half(users: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    """Mask of the ceil(n / 2) users nearest ``anchor`` (the anchor's own cluster, roughly)."""
    order = np.argsort(np.linalg.norm(users - anchor, axis=1), kind="stable")
    mask = np.zeros(len(users), dtype=bool)
    mask[order[:(len(users) + 1) // 2]] = True
    return mask


def _building(centre: np.ndarray, half_m: float, height_m: float, size_m: float) -> dict:
    lo, hi = -0.05 * size_m, 1.05 * size_m
    x, y = (float(v) for v in centre)
    return {"x_m": [round(max(x - half_m, lo), 1), round(min(x + half_m, hi), 1)],
            "y_m": [round(max(y - half_m, lo), 1), round(min(y + half_m, hi), 1)],
            "height_m": float(height_m)}


def _rested_spot(nominal: Scenario) -> np.ndarray:
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.planner import optimal_mission

    result, _ = optimal_mission(MissionModel(nominal))
    rested = [p for p, landed in zip(result.trajectory[1:], result.landed) if landed]
    return np.array(rested[0] if rested else nominal.landing_spots_m[0], dtype=float)


def true_world(nominal: Scenario, change: str) -> Scenario:
    """The true world of ``nominal`` under ``change`` (one of :data:`CHANGES`)."""
    if change not in CHANGES:
        raise UserError(f"unknown change {change!r} (changes: {', '.join(CHANGES)})")
    rng = _rng(nominal, change)
    size = float(nominal.size_m)
    data = nominal.to_dict()
    data["name"] = f"{nominal.name}_{change}"
    users = np.array(nominal.users_m, dtype=float)
    anchor = users[int(rng.integers(len(users)))]
    if change == "moved":
        angle = rng.uniform(0, 2 * np.pi)
        shift = rng.uniform(0.3, 0.5) * size * np.array([np.cos(angle), np.sin(angle)])
        near = _nearest_half(users, anchor)
        users[near] = np.clip(users[near] + shift, 0, size).round(1)
        data["users_m"] = users.tolist()
    elif change == "added":
        centre = rng.uniform(0.1, 0.9, size=2) * size
        extra = centre + rng.normal(0, 0.05 * size, size=(max(2, len(users) // 2), 2))
        data["users_m"] = users.tolist() + np.clip(extra, 0, size).round(1).tolist()
    elif change == "removed":
        kept = users[~_nearest_half(users, anchor)] if len(users) > 1 else users
        data["users_m"] = kept.tolist()
    elif change == "buildings":
        for _ in range(int(rng.integers(1, 3))):
            centre = anchor + rng.uniform(-0.1, 0.1, size=2) * size
            data["obstacles"].append(_building(centre, rng.uniform(30, 50),
                                               rng.integers(10, 21) * 10.0, size))
    elif change == "snr":
        shift = float(rng.integers(6, 16)) * (1 if rng.random() < 0.5 else -1)
        data["channel"]["cell_edge_snr_db"] = nominal.cell_edge_snr_db + shift
    else:
        if not nominal.landing_spots_m:
            raise UserError(f"scenario {nominal.name} has no landing spot to block")
        spot = _rested_spot(nominal)
        towards = users.mean(axis=0) - spot
        towards = towards / max(float(np.linalg.norm(towards)), 1.0)
        data["obstacles"].append(_building(spot + 60 * towards, rng.uniform(30, 50), 200.0,
                                           size))
    return scenario_from_dict(data)


def change_of(changes: list[str], index: int) -> str:
    """The kind of change of family index ``index``: the listed kinds in turn."""
    return changes[index % len(changes)]
