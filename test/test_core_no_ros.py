# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The core imports no ROS: only ``uav_ls_rl/nodes/`` may, and the command line loads none.

Read from the source (every import statement, also those inside functions) and checked
in a fresh interpreter that imports the command line and every core module.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys

from nodes_support import REPO

PACKAGE = REPO / "uav_ls_rl"
ROS_MODULES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "rosidl_runtime_py",
               "rosidl_parser", "ament_index_python", "launch", "launch_ros", "rmw",
               "rpyutils", "mcap_ros2"}


def is_ros(module: str) -> bool:
    """Whether a top-level module name is a ROS 2 package (messages and services too)."""
    top = module.split(".")[0]
    return top in ROS_MODULES or top.endswith(("_msgs", "_srvs", "_interfaces"))


def core_files():
    """Every ``.py`` file of the package outside ``uav_ls_rl/nodes/``."""
    return [p for p in sorted(PACKAGE.rglob("*.py")) if "nodes" not in p.relative_to(
        PACKAGE).parts]


def imports(path):
    """``(module, at module level)`` of each import statement of a file."""
    tree = ast.parse(path.read_text(), str(path))
    top = {id(node) for node in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, id(node) in top
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module, id(node) in top


def test_no_core_file_imports_ros():
    """No ROS import anywhere outside nodes/; the nodes package only lazily (demo's run)."""
    files = core_files()
    assert {"cli.py", "mission.py", "demo.py", "share.py"} <= {p.name for p in files}
    for path in files:
        for module, module_level in imports(path):
            assert not is_ros(module), f"{path.relative_to(REPO)} imports {module}"
            if module.startswith("uav_ls_rl.nodes"):
                assert not module_level, f"{path.relative_to(REPO)} imports {module} at load"


def test_the_rule_catches_a_ros_import(tmp_path):
    """The check above sees imports at any depth, plain and from-imports."""
    path = tmp_path / "sample.py"
    path.write_text("import os\nimport uav_ls_rl.nodes.harness\ndef f():\n"
                    "    from rclpy.node import Node\n    import std_msgs.msg\n")
    assert list(imports(path)) == [("os", True), ("uav_ls_rl.nodes.harness", True),
                                   ("rclpy.node", False), ("std_msgs.msg", False)]
    assert [m for m, _ in imports(path) if is_ros(m)] == ["rclpy.node", "std_msgs.msg"]


def test_command_line_and_core_load_no_ros_module():
    """A fresh interpreter: ``uav-ls-rl --help``'s parser and every core module, no rclpy."""
    modules = ["uav_ls_rl." + ".".join(p.relative_to(PACKAGE).with_suffix("").parts)
               for p in core_files()]
    modules = [m.removesuffix(".__init__") for m in modules]
    code = ("import importlib, json, sys\n"
            f"for name in {modules!r}:\n"
            "    importlib.import_module(name)\n"
            "importlib.import_module('uav_ls_rl.cli').build_parser()\n"
            "print(json.dumps(sorted(sys.modules)))\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=REPO)
    assert run.returncode == 0, run.stderr
    loaded = json.loads(run.stdout)
    assert "uav_ls_rl.commands.demo" in loaded and "uav_ls_rl.cli" in loaded
    assert [m for m in loaded if is_ros(m) or m.startswith("uav_ls_rl.nodes")] == []
