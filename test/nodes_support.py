# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Helpers of the node tests: private domains, test weights, bounded waits, orphan checks.

The process harness (:mod:`uav_ls_rl.nodes.harness`) is re-exported here, so that tests
import node groups, observers and the DDS environment from one place.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from uav_ls_rl.domains import claim_domain
from uav_ls_rl.nodes.common import node_named
from uav_ls_rl.nodes.harness import (NodeFailed, NodeGroup, Observing, ros_env,  # noqa: F401
                                     start_mission, wait_until)

#: ROS_DOMAIN_IDs of the node tests, and of the MAVLink ones.
DOMAINS = range(40, 80)
MAVLINK_DOMAINS = range(80, 121)
REPO = Path(__file__).resolve().parent.parent
#: The topics of a mission in the root namespace, with their types, as the docs state them.
CONTRACT = {
    "/uav/state": "std_msgs/msg/Float64MultiArray",
    "/uav/pose": "geometry_msgs/msg/PoseStamped",
    "/uav/battery": "sensor_msgs/msg/BatteryState",
    "/uav/cmd": "std_msgs/msg/UInt8",
    "/uav/waypoint": "geometry_msgs/msg/PoseStamped",
    "/user_rates": "std_msgs/msg/Float64MultiArray",
    "/sum_rate": "std_msgs/msg/Float64",
    "/step_sum_rate": "std_msgs/msg/Float64MultiArray",
    "/uav/path": "nav_msgs/msg/Path",
    "/scenario/markers": "visualization_msgs/msg/MarkerArray",
}


#: What a colcon workspace's ``src/uav_ls_rl`` holds: the package, not the tests.
PACKAGE_FILES = ("setup.py", "setup.cfg", "package.xml", "resource", "uav_ls_rl", "config",
                 "launch")

#: Domains this test process holds; the ``release_domains`` fixture frees them after each test.
CLAIMS: list = []


def free_domain(domains: range = DOMAINS) -> int:
    """A domain of this suite's range that no other process on this machine holds.

    The claim lasts until the test ends, so parallel test runs and demos never share one.
    """
    claim = claim_domain(domains)
    CLAIMS.append(claim)
    return claim.domain_id


def make_weights(path: Path, scenario_name: str, seed: int = 0,
                 prefer: int | None = None) -> Path:
    """An untrained Q-network bound to a scenario, in the real weights format.

    The node tests check wiring, not learning: the same weights on both sides of a
    comparison are all they need, and the shield still brings the UAV back. ``prefer``
    makes every state's Q-values favour that action, for a known decision.
    """
    import torch

    from uav_ls_rl.env import observation_size
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.policy import QNetwork, save_policy
    from uav_ls_rl.scenario import load_scenario

    scenario = load_scenario(scenario_name)
    torch.manual_seed(seed)
    network = QNetwork(observation_size(MissionModel(scenario), "onehot"), (32,))
    if prefer is not None:
        with torch.no_grad():
            last = network.layers[-1]
            last.weight.zero_()
            last.bias.zero_()
            last.bias[prefer] = 1.0
    save_policy(path, network, {"scenario_hash": scenario.content_hash,
                                "scenario_name": scenario.name, "encoding": "onehot"})
    return path


def interrupt_when(proc: subprocess.Popen, ready, signum: int, timeout: float):
    """Run ``ready()`` (it asserts the event), then send ``signum``; ``(stdout, stderr)``.

    The process is killed if the test fails before it has ended.
    """
    try:
        ready()
        proc.send_signal(signum)
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()


def wait_for(condition, timeout: float, what: str, step: float = 0.01):
    """Poll until ``condition()`` is truthy; fail the test after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(step)


def named_endpoints(infos) -> list:
    """``infos`` once DDS has told every endpoint's node (:func:`node_named`); else empty."""
    infos = list(infos)
    return infos if all(node_named(i) for i in infos) else []


def group_alive(pid: int) -> bool:
    """Whether any process is left in the process group led by ``pid``."""
    try:
        os.killpg(pid, 0)
    except ProcessLookupError:
        return False
    return True


def node_command(name: str, *params: str) -> list[str]:
    """Command line of a node module with ``-p`` parameters."""
    cmd = [sys.executable, "-m", f"uav_ls_rl.nodes.{name}", "--ros-args"]
    for param in params:
        cmd += ["-p", param]
    return cmd


def run_node(cmd: list[str], domain: int, timeout: float = 30.0) -> subprocess.CompletedProcess:
    """Run a node that is expected to exit by itself (e.g. refusing to start)."""
    return subprocess.run(cmd, env=ros_env(domain), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL, start_new_session=True)


def read_recording(path) -> list[tuple[str, object]]:
    """``(topic, decoded message)`` of an MCAP recording, in log-time order."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [(channel.topic, msg) for _, channel, _, msg in
                reader.iter_decoded_messages(log_time_order=True)]


def retally(path, namespace: str, model) -> tuple[float, int, set]:
    """Collected data, states and topics of a recording, from its uav/state and step_sum_rate."""
    from uav_ls_rl.nodes.messages import answer_from_msg, state_from_msg
    from uav_ls_rl.nodes.tally import DataTally
    tally, topics, states = DataTally.of(model), set(), 0
    for topic, msg in read_recording(path):
        topics.add(topic)
        if topic == f"{namespace}/uav/state":
            tally.add_state(state_from_msg(msg).step)
            states += 1
        elif topic == f"{namespace}/step_sum_rate":
            assert tally.add_rate(answer_from_msg(msg))
    assert tally.complete
    return tally.collected, states, topics


def colcon_build(ws: Path) -> Path:
    """Build a copy of the package in workspace ``ws`` with colcon; return ``install/uav_ls_rl``.

    colcon is the package index's, run by the test's Python (as after ``source
    .venv/bin/activate; python -m colcon build``).
    """
    src = ws / "src" / "uav_ls_rl"
    for name in PACKAGE_FILES:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            src.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, src / name)
    colcon = Path(sys.executable).with_name("colcon")
    build = subprocess.run([str(colcon), "build", "--base-paths", "src"], cwd=ws,
                           capture_output=True, text=True, timeout=120,
                           stdin=subprocess.DEVNULL)
    assert build.returncode == 0, build.stdout + build.stderr
    return ws / "install" / "uav_ls_rl"


def installed_env(install: Path, domain: int) -> dict[str, str]:
    """What ``source install/setup.bash`` sets for this package, on a private domain."""
    env = ros_env(domain)
    site = next(install.glob("lib/python3*/site-packages"))
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), env.get("PYTHONPATH")]))
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(filter(None, [str(install),
                                                             env.get("AMENT_PREFIX_PATH")]))
    return env
