# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``launch/mission.launch.py`` and ``config/params.yaml`` agree with the nodes.

Read, not run (no launch system needed): every executable the launch file names is a
console script of the package, every parameter it or the params file sets is one the
node declares. ``test_colcon_build`` checks that the executables are installed,
``test_ros2_launch`` runs the launch files with the real launch system.
"""

from __future__ import annotations

import ast
import re

import yaml

from nodes_support import REPO

LAUNCH = REPO / "launch" / "mission.launch.py"


def module_constant(path, name):
    """The value of a literal module-level assignment ``name = ...``."""
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"{path.name} has no literal {name}")


def console_scripts() -> dict[str, str]:
    """``name -> module:function`` of setup.py's console scripts."""
    text = (REPO / "setup.py").read_text()
    return dict(re.findall(r'"([\w-]+) = ([\w.]+:\w+)"', text))


def declared_parameters(executable: str) -> set[str]:
    """Parameter names the node's module declares, with those of ``declare_fleet`` it calls."""
    module = console_scripts()[executable].split(":")[0]
    source = (REPO / (module.replace(".", "/") + ".py")).read_text()
    names = set(re.findall(r'declare\(\s*self,\s*"(\w+)"', source))
    call = re.search(r"declare_fleet\(self(.*?)\)", source)
    if call:
        wire = (REPO / "uav_ls_rl" / "nodes" / "fleet_wire.py").read_text()
        body = wire[wire.index("def declare_fleet"):wire.index("def follow_states")]
        common, sized = body.split("if size:")
        names |= set(re.findall(r'declare\(\s*node,\s*"(\w+)"', common))
        if "size=True" in call.group(1):
            names |= set(re.findall(r'declare\(\s*node,\s*"(\w+)"', sized))
    return names


def test_launch_file_names_console_scripts_and_declared_parameters():
    """Each node of the launch file is an entry point; each argument it passes is declared."""
    ast.parse(LAUNCH.read_text())   # valid Python
    nodes = module_constant(LAUNCH, "NODES")
    assert set(nodes) == {"uav_sim_node", "channel_node", "policy_node"}
    scripts = console_scripts()
    for executable, params in nodes.items():
        assert scripts.get(executable) == f"uav_ls_rl.nodes.{executable}:main"
        missing = set(params) - declared_parameters(executable)
        assert not missing, f"{executable} does not declare {missing}"
    text = LAUNCH.read_text()
    for params in nodes.values():
        for name in params:
            assert f'"{name}": (' in text, f"launch argument {name} is not declared"


def test_launch_file_takes_a_params_file_and_a_namespace():
    """Besides the node parameters: ``params_file`` and ``namespace`` (``test_ros2_launch``)."""
    assert module_constant(LAUNCH, "COMMON") == ("params_file", "namespace")
    arguments = module_constant(LAUNCH, "ARGUMENTS")
    assert not set(module_constant(LAUNCH, "COMMON")) & set(arguments)


def test_params_file_sets_only_declared_parameters():
    """A typo in ``config/params.yaml`` would be silently ignored by rclpy: catch it here."""
    params = yaml.safe_load((REPO / "config" / "params.yaml").read_text())
    for executable in ("uav_sim_node", "channel_node", "policy_node"):
        values = params[f"/**/{executable}"]["ros__parameters"]
        assert set(values) <= declared_parameters(executable), executable
        assert values["scenario"] == "paper_fig3_snr10"
    assert set(params["/**/mission_recorder"]["ros__parameters"]) == declared_parameters(
        "mission_recorder")


def test_params_file_sets_every_fleet_parameter_and_reaches_the_uavs_namespaces():
    """The fleet's sections: every declared parameter; each UAV's node under ``/**``."""
    params = yaml.safe_load((REPO / "config" / "params.yaml").read_text())
    for key, executable in [("/**/reservation_node", "reservation_node"),
                            ("/**/fleet_channel_node", "fleet_channel_node"),
                            ("/**/fleet_policy_node", "fleet_policy_node")]:
        values = params[key]["ros__parameters"]
        assert set(values) == declared_parameters(executable) - {"uav"}, executable
        assert values["scenario"] == "paper_fig3_snr10"
    assert params["/**/fleet_policy_node"]["ros__parameters"]["weights"] == ""


def test_fleet_launch_file_names_console_scripts_and_declared_parameters():
    """``fleet.launch.py``: the shared nodes and each UAV's, their arguments declared."""
    path = REPO / "launch" / "fleet.launch.py"
    nodes = module_constant(path, "NODES")
    arguments = module_constant(path, "ARGUMENTS")
    assert set(module_constant(path, "PER_UAV")) == {"uav_sim_node", "fleet_policy_node"}
    scripts = console_scripts()
    for executable, params in nodes.items():
        assert scripts.get(executable) == f"uav_ls_rl.nodes.{executable}:main"
        missing = set(params) - declared_parameters(executable)
        assert not missing, f"{executable} does not declare {missing}"
        assert set(params) <= set(arguments), executable
    for executable in module_constant(path, "PER_UAV"):   # the launch file sets ``uav``
        assert "uav" in declared_parameters(executable)
