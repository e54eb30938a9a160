# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Tests of the package metadata: one version, and every ROS import declared in package.xml."""

import ast
import importlib.metadata
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import uav_ls_rl

ROOT = Path(__file__).resolve().parent.parent
PACKAGE_XML = ElementTree.parse(ROOT / "package.xml")


def test_the_version_is_the_one_of_package_xml_everywhere():
    version = PACKAGE_XML.findtext("version").strip()
    setup_version = subprocess.run([sys.executable, "setup.py", "--version"], cwd=ROOT,
                                   capture_output=True, text=True, check=True)
    assert setup_version.stdout.strip().splitlines()[-1] == version
    assert uav_ls_rl.__version__ == version
    assert importlib.metadata.version("uav_ls_rl") == version


def _imported_top_levels(paths):
    names = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
            elif isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
    return names


def test_every_ros_package_the_nodes_and_launch_files_import_is_an_exec_depend():
    exec_depends = {e.text.strip() for e in PACKAGE_XML.findall("exec_depend")}
    sources = list((ROOT / "uav_ls_rl").rglob("*.py")) + list((ROOT / "launch").glob("*.py"))
    imported = _imported_top_levels(sources)
    ros = {name for name in imported
           if name in ("rclpy", "launch", "launch_ros") or name.endswith(("_msgs", "_srvs",
                                                                          "_interfaces"))}
    assert {"rclpy", "launch", "launch_ros", "rcl_interfaces"} <= ros
    assert ros <= exec_depends, f"missing exec_depend: {sorted(ros - exec_depends)}"


def test_python_dependencies_without_a_rosdep_key_are_pip_requirements():
    requires = {r.split(">")[0].split("=")[0].split("[")[0].strip().lower()
                for r in importlib.metadata.requires("uav_ls_rl") if "extra ==" not in r}
    for pip_only in ("torch", "gymnasium", "pymavlink", "tensorboard"):
        assert pip_only in requires
        assert f"python3-{pip_only}" not in {e.text for e in PACKAGE_XML.findall("exec_depend")}


def test_colcon_run_by_the_venv_python_writes_it_into_every_executable(install):
    """What docs/install.md relies on: ``ros2 run`` starts the venv's interpreter.

    colcon builds with the interpreter it runs under (here the venv's, as after
    ``source .venv/bin/activate; python -m colcon build``), and setuptools writes it into
    the shebang of each installed console script.
    """
    for name in ("uav_sim_node", "channel_node", "policy_node", "mavlink_bridge_node"):
        shebang = (install / "lib" / "uav_ls_rl" / name).read_text().splitlines()[0]
        assert shebang == f"#!{sys.executable}", (name, shebang)
