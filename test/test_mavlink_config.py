# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's parameters have one home, ``BridgeConfig``: the rest is checked against it."""

from __future__ import annotations

import yaml

from nodes_support import REPO
from test_launch_file import console_scripts, declared_parameters, module_constant

from uav_ls_rl.mavlink import BridgeConfig, parameter_table, parameters


def test_params_yaml_section_matches_the_declaration():
    section = yaml.safe_load((REPO / "config" / "params.yaml").read_text())
    values = section["mavlink_bridge_node"]["ros__parameters"]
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
