# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's parameters and its preflight contract have one home each, checked here."""

from __future__ import annotations

import math

import pytest
import yaml

from nodes_support import REPO
from sitl_support import parm_file
from test_launch_file import console_scripts, declared_parameters, module_constant

from uav_ls_rl.mavlink import (BridgeConfig, GridMapping, MissionGeometry, contract_table,
                               parameter_table, parameters)
from uav_ls_rl.mavlink.geometry import grid_to_latlon, latlon_to_grid
from uav_ls_rl.mavlink.preflight import Context, contract_params, fence_reach_m, violations
from uav_ls_rl.scenario import load_scenario


def test_params_yaml_section_matches_the_declaration():
    section = yaml.safe_load((REPO / "config" / "params.yaml").read_text())
    values = section["/**/mavlink_bridge_node"]["ros__parameters"]
    specs = {spec.name: spec for spec in parameters()}
    assert set(values) <= set(specs), set(values) - set(specs)
    for name, spec in specs.items():
        if spec.scenario_key:       # defaults to the scenario's value: left unset
            assert name not in values
        else:
            assert values[name] == spec.default, name


def test_docs_show_the_generated_parameter_table():
    docs = (REPO / "docs" / "mavlink.md").read_text()
    assert parameter_table() in docs, "regenerate the table: uav_ls_rl.mavlink.parameter_table()"


def test_config_validates_its_own_defaults_and_ranges():
    BridgeConfig(fcu_url="tcp:127.0.0.1:5760").validate()
    for spec in parameters():
        if spec.low is not None:
            assert spec.low <= spec.default <= spec.high, spec.name


def test_flight_launch_file_passes_declared_parameters():
    launch = REPO / "launch" / "flight.launch.py"
    nodes = module_constant(launch, "NODES")
    arguments = module_constant(launch, "ARGUMENTS")
    scripts = console_scripts()
    bridge = {spec.name for spec in parameters()}
    assert set(nodes) == {"mavlink_bridge_node", "policy_node", "channel_node"}
    for executable, names in nodes.items():
        assert scripts.get(executable) == f"uav_ls_rl.nodes.{executable}:main"
        declared = bridge if executable == "mavlink_bridge_node" \
            else declared_parameters(executable)
        assert set(names) <= declared and set(names) <= set(arguments), executable
    assert module_constant(launch, "FIXED") == {"mavlink_bridge_node": {"publish_state": True}}


def test_docs_show_the_generated_contract_table():
    docs = (REPO / "docs" / "mavlink.md").read_text()
    assert contract_table() in docs, "regenerate the table: uav_ls_rl.mavlink.contract_table()"


def mission_context() -> Context:
    geometry = MissionGeometry.from_scenario(load_scenario("paper_fig3_snr10"))
    corners = [(n, e) for e, n in geometry.fence_m(50.0)]   # origin at grid (0, 0)
    return Context(255, 1.0, geometry.speed_mps, 40.0, fence_reach_m(corners))


def shipped_ardupilot_values() -> dict[str, float]:
    """config/ardupilot_mission.parm over the parameters it leaves at their defaults."""
    defaults = {"BATT_MONITOR": 4.0, "BATT_LOW_MAH": 0.0, "FENCE_RADIUS": 150.0}
    return {**defaults, **parm_file(REPO / "config" / "ardupilot_mission.parm")}


def shipped_px4_values() -> dict[str, float]:
    """config/px4_mission.params (QGroundControl's tab-separated format)."""
    rows = [line.split("\t") for line in
            (REPO / "config" / "px4_mission.params").read_text().splitlines()
            if line and not line.startswith("#")]
    return {name: float(value) for _, _, name, value, _ in rows}


def test_shipped_parameter_files_satisfy_the_contract():
    assert violations("ardupilot", shipped_ardupilot_values(), mission_context()) == []
    assert violations("px4", shipped_px4_values(), mission_context()) == []


@pytest.mark.parametrize("name, value", [
    ("COM_OBL_RC_ACT", 0), ("COM_OF_LOSS_T", 0), ("NAV_DLL_ACT", 1), ("COM_LOW_BAT_ACT", 0),
    ("MPC_XY_VEL_MAX", 12), ("GF_ACTION", 2), ("RTL_TYPE", 0)])
def test_each_px4_violation_is_one_line(name, value):
    lines = violations("px4", {**shipped_px4_values(), name: value}, mission_context())
    assert len(lines) == 1 and f"{name} = {value:g}" in lines[0] and "needed" in lines[0]


def test_px4_integer_parameters_arrive_byte_wise_ardupilot_ones_as_floats():
    import struct

    from uav_ls_rl.mavlink.autopilots import ArduPilot, Px4
    from uav_ls_rl.mavlink.wire import mavlink
    wire = struct.unpack("<f", struct.pack("<i", 3))[0]     # PX4's COM_OBL_RC_ACT = 3
    assert Px4().param_value(wire, mavlink.MAV_PARAM_TYPE_INT32) == 3.0
    assert Px4().param_value(2.5, mavlink.MAV_PARAM_TYPE_REAL32) == 2.5
    assert ArduPilot().param_value(3.0, mavlink.MAV_PARAM_TYPE_INT8) == 3.0
    assert Px4().param_value(struct.unpack("<f", struct.pack("<i", -1))[0],
                             mavlink.MAV_PARAM_TYPE_INT32) == -1.0


@pytest.mark.parametrize("name, value", [
    ("FS_GCS_ENABLE", 0), ("MAV_GCS_SYSID", 254), ("FS_GCS_TIMEOUT", 2), ("BATT_MONITOR", 0),
    ("BATT_FS_LOW_ACT", 3), ("WPNAV_SPEED", 1000), ("FENCE_ENABLE", 0), ("FENCE_TYPE", 1),
    ("FENCE_ALT_MAX", 30), ("FENCE_ACTION", 0), ("RALLY_INCL_HOME", 1),
    ("RALLY_LIMIT_KM", 0.3)])
def test_each_violation_is_one_line_naming_parameter_value_and_need(name, value):
    values = {**shipped_ardupilot_values(), name: value}
    lines = violations("ardupilot", values, mission_context())
    assert len(lines) == 1 and f"{name} = {value:g}" in lines[0] and "needed" in lines[0]


def test_a_missing_parameter_is_a_violation_and_renamed_ones_have_an_alias():
    values = shipped_ardupilot_values()
    del values["WPNAV_SPEED"]
    lines = violations("ardupilot", values, mission_context())
    assert lines == [lines[0]] and lines[0].startswith("WPNAV_SPEED not found")
    assert "1250 cm/s" in lines[0]    # one 100 m cell per 8 s step
    assert set(contract_params("px4")).isdisjoint(contract_params("ardupilot"))


def test_latitude_longitude_round_trip_within_a_centimetre():
    origin = (-353632610, 1491652300)
    mapping = GridMapping(-20.0, 35.0)
    for point in [(0.0, 0.0), (1050.0, -50.0), (-50.0, 1050.0), (1000.0, 1000.0)]:
        lat, lon = grid_to_latlon(mapping, origin, point)
        back = latlon_to_grid(mapping, origin, lat, lon)
        assert math.dist(point, back) < 0.01, (point, back)
    lat, _ = grid_to_latlon(GridMapping(), origin, (0.0, 1000.0))
    assert (lat - origin[0]) * 1e-7 == pytest.approx(1000.0 / 111319.5, rel=1e-3)
