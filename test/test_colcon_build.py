# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``colcon build`` of the package lays out what ``ros2 run`` / ``ros2 launch`` look for.

A copy of the package is built in a temporary workspace with colcon from the package
index and the test's Python; the installed ``uav_sim_node`` is then started from the
install tree, as ``source install/setup.bash`` would set it up, and must publish.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from nodes_support import free_domain, installed_env, wait_for
from test_launch_file import console_scripts, LAUNCH, module_constant
from uav_ls_rl.nodes.harness import Observing
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import load_scenario


def test_executables_land_where_ros2_run_finds_them(install):
    """Every console script, every executable of the launch file, in lib/uav_ls_rl/."""
    lib = install / "lib" / "uav_ls_rl"
    expected = set(console_scripts()) | set(module_constant(LAUNCH, "NODES"))
    assert {"uav_sim_node", "channel_node", "policy_node", "mavlink_bridge_node"} <= expected
    for name in expected:
        assert (lib / name).is_file() and os.access(lib / name, os.X_OK), name
    share = install / "share" / "uav_ls_rl"
    for path in ("package.xml", "config/params.yaml", "config/fastdds_profile.xml",
                 "launch/mission.launch.py", "launch/flight.launch.py",
                 "config/scenarios/paper_fig3_snr10.yaml"):
        assert (share / path).is_file(), path
    index = install / "share" / "ament_index" / "resource_index" / "packages" / "uav_ls_rl"
    assert index.is_file()


def test_installed_simulator_runs_from_the_install_tree(install, tmp_path):
    """The installed script imports the installed package and publishes the initial state."""
    domain = free_domain()
    env = installed_env(install, domain)
    where = subprocess.run([sys.executable, "-c", "import uav_ls_rl; print(uav_ls_rl.__file__)"],
                           env=env, cwd=tmp_path, capture_output=True, text=True, timeout=30)
    assert Path(where.stdout.strip()).is_relative_to(install), where.stdout + where.stderr
    model = MissionModel(load_scenario("paper_fig3_snr10"))
    with Observing(domain, model) as (observer, _), open(tmp_path / "node.log", "wb") as log:
        process = subprocess.Popen(
            [str(install / "lib" / "uav_ls_rl" / "uav_sim_node"), "--ros-args",
             "--params-file", str(install / "share/uav_ls_rl/config/params.yaml")],
            env=env, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            states = wait_for(lambda: observer.states, 20, "the installed node's state")
            assert (states[0][1].x_m, states[0][1].y_m) == (0.0, 0.0)
            os.killpg(process.pid, signal.SIGINT)
            assert process.wait(timeout=5) == 0, (tmp_path / "node.log").read_text()
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
