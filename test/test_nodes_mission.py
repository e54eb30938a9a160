# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""One closed-loop mission flown by the three node processes over real DDS.

The module flies it once (channel on expected rates) with an outside observer on every
topic, then checks the result against ``uav-ls-rl evaluate``, the topic contract, the
simulator's behaviour after ``done`` and a clean shutdown.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
from std_msgs.msg import UInt8

from nodes_support import free_domain, group_alive, make_weights, wait_for
from uav_ls_rl.nodes.harness import NodeGroup, Observing, start_mission
from uav_ls_rl.mission import fly, MissionModel
from uav_ls_rl.scenario import load_scenario, resolve_scenario_path

SCENARIO = "paper_fig3_snr10"
CONTRACT = {
    "/uav/state": "std_msgs/msg/Float64MultiArray",
    "/uav/pose": "geometry_msgs/msg/PoseStamped",
    "/uav/battery": "sensor_msgs/msg/BatteryState",
    "/uav/cmd": "std_msgs/msg/UInt8",
    "/uav/waypoint": "geometry_msgs/msg/PoseStamped",
    "/user_rates": "std_msgs/msg/Float64MultiArray",
    "/sum_rate": "std_msgs/msg/Float64",
    "/uav/path": "nav_msgs/msg/Path",
    "/scenario/markers": "visualization_msgs/msg/MarkerArray",
}


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """Fly one mission; yield the observer, the processes and the in-process reference."""
    from uav_ls_rl.nodes.common import RELIABLE
    from uav_ls_rl.policy import QPolicy

    tmp = tmp_path_factory.mktemp("mission")
    weights = make_weights(tmp / "weights.pt", SCENARIO, seed=3)
    scenario = load_scenario(SCENARIO)
    model = MissionModel(scenario)
    policy = QPolicy.load(weights, scenario)
    domain = free_domain()
    path = str(resolve_scenario_path(SCENARIO))
    params = {"uav_sim_node": {"scenario": path},
              "channel_node": {"scenario": path, "expected": True},
              "policy_node": {"scenario": path, "weights": weights}}
    with Observing(domain, model) as (observer, _):
        group = NodeGroup(domain, tmp)
        try:
            start_mission(group, observer, params, time.monotonic() + 30)
            policy_node = group.nodes[-1]
            wait_for(lambda: observer.done, 30, "the done state")
            wait_for(lambda: "mission done:" in policy_node.output(), 10, "the policy's tally")
            cmd_pub = observer.create_publisher(UInt8, "/uav/cmd", RELIABLE)
            yield SimpleNamespace(observer=observer, group=group, model=model, policy=policy,
                                  weights=weights, policy_node=policy_node, cmd_pub=cmd_pub,
                                  reference=fly(model, policy.act))
        finally:
            group.stop()


def test_mission_collects_what_evaluate_reports(mission):
    """Tally over DDS == ``uav-ls-rl evaluate`` of the same weights, and it ends at final."""
    evaluate = subprocess.run(
        [sys.executable, "-m", "uav_ls_rl.cli", "evaluate", "--scenario", SCENARIO,
         "--weights", str(mission.weights), "--json"],
        capture_output=True, text=True, timeout=60)
    assert evaluate.returncode == 0, evaluate.stderr
    reported = json.loads(evaluate.stdout)["collected_data"]
    result, expected, _ = mission.observer.result()
    assert result.steps == mission.reference.steps > 10
    assert abs(result.collected_data - reported) / reported < 1e-3
    assert abs(expected - reported) / reported < 1e-3
    assert result.trajectory == mission.reference.trajectory
    assert result.actions == mission.reference.actions
    assert result.returned and result.trajectory[-1] == [1000.0, 1000.0]
    line = re.search(r"mission done: collected ([0-9.]+) bit/Hz over (\d+) steps",
                     mission.policy_node.output())
    assert line, mission.policy_node.output()
    assert abs(float(line.group(1)) - reported) / reported < 1e-3
    assert int(line.group(2)) == result.steps


def test_outside_subscriber_sees_every_topic_with_its_type(mission):
    """Graph types, and the content of each topic as the contract states it."""
    observer, model = mission.observer, mission.model
    types = dict(observer.get_topic_names_and_types())
    for topic, msg_type in CONTRACT.items():
        assert types.get(topic) == [msg_type], topic
        assert observer.received[topic], f"nothing received on {topic}"
    state = observer.received["/uav/state"][0]
    assert state.layout.dim[0].label == "x_m,y_m,battery_wh,landed,ls_available,done"
    assert len(observer.states) == mission.reference.steps + 1   # initial state + one per step
    altitude = model.scenario.altitude_m
    poses = observer.received["/uav/pose"]
    for pose, (_, state) in zip(poses, observer.states[len(observer.states) - len(poses):]):
        assert pose.header.frame_id == "map"
        assert [pose.pose.position.x, pose.pose.position.y] == [state.x_m, state.y_m]
        assert pose.pose.position.z == (0.0 if state.landed else altitude)
    for battery in observer.received["/uav/battery"]:
        assert 0.0 <= battery.percentage <= 1.0
        assert math.isclose(battery.charge / battery.capacity, battery.percentage, rel_tol=1e-6)
    assert observer.received["/uav/battery"][-1].power_supply_status == 3   # NOT_CHARGING
    waypoints = observer.received["/uav/waypoint"]
    assert len(waypoints) == mission.reference.steps
    for waypoint, (_, state) in zip(waypoints, observer.states[1:]):
        assert waypoint.header.frame_id == "map"
        assert [waypoint.pose.position.x, waypoint.pose.position.y] == [state.x_m, state.y_m]
        assert waypoint.pose.position.z == (0.0 if state.landed else altitude)
    rates, sums = observer.received["/user_rates"], observer.received["/sum_rate"]
    assert len(rates) == len(sums) in (len(observer.states) - 1, len(observer.states))
    for r, s in zip(rates, sums):
        assert len(r.data) == len(model.scenario.users_m)
        assert math.isclose(sum(r.data), s.data, rel_tol=1e-12)
    assert len(observer.received["/uav/path"][-1].poses) == len(observer.states)
    namespaces = {m.ns for m in observer.received["/scenario/markers"][0].markers}
    assert {"users", "landing_spots", "start", "final"} <= namespaces


def test_simulator_ignores_commands_after_done(mission):
    """After ``done`` a command changes nothing: no new state is published."""
    count = len(mission.observer.states)
    sim = mission.group.nodes[0]
    wait_for(lambda: mission.cmd_pub.get_subscription_count() >= 1, 5, "/uav/cmd matching")
    mission.cmd_pub.publish(UInt8(data=1))
    wait_for(lambda: "ignored /uav/cmd 1" in sim.output(), 5, "the simulator's warning")
    time.sleep(0.2)
    assert len(mission.observer.states) == count


def test_nodes_shut_down_cleanly_on_sigint(mission):
    """SIGINT ends every node with code 0, leaving no process behind."""
    codes = mission.group.stop()
    assert codes == {"uav_sim_node": 0, "channel_node": 0, "policy_node": 0}
    for node in mission.group.nodes:
        assert not group_alive(node.process.pid), node.name
        assert "Traceback" not in node.output(), node.output()
