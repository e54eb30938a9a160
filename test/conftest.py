# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Shared fixtures: scenario dictionaries and files."""

from __future__ import annotations

import copy
import os
import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, os.path.dirname(__file__))

PAPER_USERS = [[800, 100], [900, 200], [700, 0], [1000, 100], [900, 0], [800, 300],
               [1000, 300], [700, 200], [300, 900], [500, 600]]

BASE = {
    "name": "test",
    "grid": {"size_m": 1000, "cell_m": 100},
    "uav": {"start_m": [0, 0], "final_m": [1000, 1000], "altitude_m": 40,
            "speed_mps": 12.5, "battery_wh": 31, "flight_power_w": 400,
            "comm_power_w": 40},
    "channel": {"cell_edge_snr_db": 10},
    "users_m": PAPER_USERS,
    "landing_spots_m": [[100, 600]],
}

#: A 5 x 5 scenario for short training runs: its optimum lands for 24 of 30 steps.
TINY = {
    "name": "tiny", "grid": {"size_m": 400, "cell_m": 100},
    "uav": {"start_m": [0, 0], "final_m": [400, 400], "altitude_m": 40, "speed_mps": 12.5,
            "battery_wh": 8, "flight_power_w": 400, "comm_power_w": 40},
    "channel": {"cell_edge_snr_db": 10}, "users_m": [[400, 0], [300, 100], [0, 400]],
    "landing_spots_m": [[100, 300]],
}


def base_dict(**sections) -> dict:
    """A valid scenario dictionary (the paper's Fig. 3 at 10 dB), with sections replaced."""
    data = copy.deepcopy(BASE)
    for key, value in sections.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key].update(value)
        else:
            data[key] = value
    return data


def write_scenario(folder: Path, data, name: str = "scenario.yaml") -> Path:
    """Write a scenario dictionary (or raw text) to a YAML file."""
    path = Path(folder) / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


@pytest.fixture
def scenario_file(tmp_path):
    """Factory: ``scenario_file(dict_or_text) -> Path``."""
    return lambda data, name="scenario.yaml": write_scenario(tmp_path, data, name)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The TINY scenario as a file and as a Scenario: ``(path, scenario)``."""
    from uav_ls_rl.scenario import scenario_from_dict
    folder = tmp_path_factory.mktemp("tiny")
    path = folder / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    return path, scenario_from_dict(TINY)


@pytest.fixture(scope="session")
def install(tmp_path_factory) -> Path:
    """The package built once with colcon in a temporary workspace: ``install/uav_ls_rl``."""
    from nodes_support import colcon_build
    return colcon_build(tmp_path_factory.mktemp("ws"))


@pytest.fixture(autouse=True)
def release_domains():
    """Free the ROS domains a test claimed (``nodes_support.free_domain``) when it ends."""
    yield
    support = sys.modules.get("nodes_support")
    while support is not None and support.CLAIMS:
        support.CLAIMS.pop().release()
