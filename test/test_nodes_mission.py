# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""One closed-loop mission flown by the three node processes over real DDS.

The module flies it once (channel on expected rates) with an outside observer on every
topic, then checks the result against ``uav-ls-rl evaluate``, the topic contract, the
simulator's behaviour after ``done`` and a clean shutdown.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import UInt8

from nodes_support import (CONTRACT, free_domain, group_alive, make_weights, named_endpoints,
                           retally, wait_for)
from uav_ls_rl.nodes.harness import NodeGroup, Observing, start_mission
from uav_ls_rl.mission import fly, MissionModel
from uav_ls_rl.nodes.messages import answer_from_msg
from uav_ls_rl.nodes.mission_report import report_values
from uav_ls_rl.scenario import load_scenario, resolve_scenario_path

SCENARIO = "paper_fig3_snr10"


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """Fly one mission; yield the observer, the processes and the in-process reference."""
    from uav_ls_rl.nodes.common import RELIABLE
    from uav_ls_rl.policy import QPolicy

    tmp = tmp_path_factory.mktemp("mission")
    (tmp / "run").mkdir()   # the policy gets the folder, as ``train --out`` writes it
    weights = make_weights(tmp / "run" / "policy.pt", SCENARIO, seed=3)
    scenario = load_scenario(SCENARIO)
    model = MissionModel(scenario)
    policy = QPolicy.load(weights, scenario)
    domain = free_domain()
    path = str(resolve_scenario_path(SCENARIO))
    params = {"uav_sim_node": {"scenario": path},
              "channel_node": {"scenario": path, "expected": True},
              "policy_node": {"scenario": path, "weights": weights.parent}}
    with Observing(domain, model) as (observer, _):
        group = NodeGroup(domain, tmp)
        try:
            start_mission(group, observer, params, time.monotonic() + 30)
            policy_node = group.nodes[-1]
            wait_for(lambda: observer.done, 30, "the done state")
            wait_for(lambda: 1 in observer.reports, 10, "the policy's mission report")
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


def test_the_mission_report_is_latched_and_says_what_the_tally_says(mission):
    """``/policy_node/mission_report``: one status with the figures; a late reader gets it."""
    from uav_ls_rl.nodes.common import LATCHED_QUEUE

    observer = mission.observer
    wait_for(lambda: 1 in observer.reports, 10, "the mission report")
    report, values = observer.reports[1], report_values(observer.reports[1])
    result, _, elapsed = observer.result()
    assert (report.name, report.level) == ("policy_node: mission 1", DiagnosticStatus.OK)
    logged = re.search(r"mission done: (.*)$", mission.policy_node.output(), re.M).group(1)
    assert report.message == logged.strip()
    assert (values["complete"], values["conflict"], values["learning"]) == (
        "true", "false", "off")
    assert int(values["steps"]) == int(values["paired_steps"]) == result.steps
    assert float(values["collected_bit_per_hz"]) == result.collected_data   # the same answers
    assert int(values["decisions"]) == result.steps - 1   # the first waits for the gate
    loop_s = (result.steps - 1) / float(values["loop_steps_per_s"])   # the same states' times
    assert abs(loop_s - elapsed) < 0.5 * max(loop_s, elapsed) + 0.25, (loop_s, elapsed)
    late = []   # a reader that joins after the mission: transient local hands it the report
    observer.create_subscription(DiagnosticStatus, "/policy_node/mission_report", late.append,
                                 LATCHED_QUEUE)
    wait_for(lambda: late, 10, "the latched report")
    assert [r.message for r in late] == [report.message]


def test_outside_subscriber_sees_every_topic_with_its_type(mission):
    """Graph types, and the content of each topic as the contract states it."""
    observer, model = mission.observer, mission.model
    types = dict(observer.get_topic_names_and_types())
    for topic, msg_type in CONTRACT.items():
        assert types.get(topic) == [msg_type], topic
        assert observer.received[topic], f"nothing received on {topic}"
    state = observer.received["/uav/state"][0]
    assert state.layout.dim[0].label == "x_m,y_m,battery_wh,landed,ls_available,done,step"
    assert [s.step for _, s in observer.states] == list(range(len(observer.states)))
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
    answers = [answer_from_msg(m) for m in observer.received["/step_sum_rate"]]
    assert [a.sum_rate for a in answers] == [s.data for s in sums]
    assert [a.step for a in answers] == list(range(len(observer.states) - len(answers),
                                                   len(observer.states)))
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


def evaluate_collected(scenario: str, weights) -> float:
    """``uav-ls-rl evaluate --json``'s collected data for these weights (expected rates)."""
    run = subprocess.run(
        [sys.executable, "-m", "uav_ls_rl.cli", "evaluate", "--scenario", scenario,
         "--weights", str(weights), "--json"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)["collected_data"]


def named(endpoints, topic: str) -> list:
    """``endpoints(topic)`` once DDS has named all their nodes."""
    return wait_for(lambda: named_endpoints(endpoints(topic)), 10,
                    f"the named endpoints of {topic}")


def test_two_namespaced_missions_fly_at_once_on_one_domain(tmp_path):
    """``/uav1`` and ``/uav2`` on one domain: each tally right, no topic crosses over.

    The policies are held back (``min_subscribers``) until both missions are up, then
    released together; paced steps (0.1 s, some 30 steps each) make the missions overlap.
    ``/uav2`` also runs the ``mission_recorder`` process, which stops by itself at done.
    """
    from uav_ls_rl.nodes.common import RELIABLE
    from uav_ls_rl.policy import QPolicy

    domain = free_domain()
    missions = {"/uav1": SimpleNamespace(scenario="paper_fig3_snr10", seed=5),
                "/uav2": SimpleNamespace(scenario="paper_fig3_snr-15", seed=6)}
    recording = tmp_path / "uav2.mcap"
    with contextlib.ExitStack() as stack:
        for ns, m in missions.items():
            m.weights = make_weights(tmp_path / f"{ns[1:]}.pt", m.scenario, seed=m.seed)
            m.model = MissionModel(load_scenario(m.scenario))
            m.reference = fly(m.model, QPolicy.load(m.weights, load_scenario(m.scenario)).act)
            m.observer, _ = stack.enter_context(Observing(domain, m.model, namespace=ns))
            (tmp_path / ns[1:]).mkdir()
            m.group = stack.enter_context(NodeGroup(domain, tmp_path / ns[1:], namespace=ns))
        recorder = missions["/uav2"].group.start("mission_recorder", {"output": recording})
        wait_for(lambda: "recording 11 topics of namespace /uav2" in recorder.output(), 30,
                 "the recorder")
        for ns, m in missions.items():
            path = str(resolve_scenario_path(m.scenario))
            held = 3 + (ns == "/uav2")   # simulator, observer, (recorder,) the release
            frame = f"{ns[1:]}/map"
            params = {"uav_sim_node": {"scenario": path, "step_period_s": 0.1,
                                       "frame_id": frame},
                      "channel_node": {"scenario": path, "expected": True},
                      "policy_node": {"scenario": path, "weights": m.weights,
                                      "min_subscribers": held, "frame_id": frame}}
            start_mission(m.group, m.observer, params, time.monotonic() + 60)
        for ns, m in missions.items():
            wait_for(lambda: m.observer.matched("uav/cmd"), 30, f"{ns} policy_node")
        for m in missions.values():   # the release: one more uav/cmd subscriber each
            m.observer.create_subscription(UInt8, "uav/cmd", lambda msg: None, RELIABLE)
        for ns, m in missions.items():
            wait_for(lambda: m.observer.done, 60, f"the end of the {ns} mission")
        wait_for(lambda: recorder.process.poll() is not None, 30, "the recorder to stop")
        assert recorder.process.returncode == 0, recorder.output()

        names = dict(missions["/uav1"].observer.get_topic_names_and_types())
        for ns, m in missions.items():
            other = "/uav2" if ns == "/uav1" else "/uav1"
            result, expected, _ = m.observer.result()
            reported = evaluate_collected(m.scenario, m.weights)
            assert result.steps == m.reference.steps > 10
            assert abs(result.collected_data - reported) / reported < 1e-3, ns
            assert abs(expected - reported) / reported < 1e-3, ns
            assert result.actions == m.reference.actions, ns
            assert result.trajectory == m.reference.trajectory, ns
            assert len(m.observer.commands) == result.steps   # none from the other policy
            for topic in ("uav/pose", "uav/waypoint", "uav/path", "uav/battery"):
                assert {msg.header.frame_id for msg in m.observer.received[topic]} == {
                    f"{ns[1:]}/map"}, topic
            assert {marker.header.frame_id for marker in
                    m.observer.received["scenario/markers"][0].markers} == {f"{ns[1:]}/map"}
            for topic in CONTRACT:
                assert names.get(ns + topic) == [CONTRACT[topic]], ns + topic
            publishers = m.observer.get_publishers_info_by_topic
            commanders = named(publishers, f"{ns}/uav/cmd")
            listeners = named(m.observer.get_subscriptions_info_by_topic, f"{other}/uav/cmd")
            states = named(publishers, f"{ns}/uav/state")
            assert [(c.node_namespace, c.node_name) for c in commanders] == [
                (ns, "policy_node")]
            assert ns not in {c.node_namespace for c in listeners}
            assert {c.node_namespace for c in states} == {ns}
        assert not {topic for topic in names if topic.startswith("/uav/")}
        first = {ns: m.observer.states[1][0] for ns, m in missions.items()}
        last = {ns: m.observer.states[-1][0] for ns, m in missions.items()}
        assert first["/uav1"] < last["/uav2"] and first["/uav2"] < last["/uav1"]   # at once

    uav2 = missions["/uav2"]
    collected, states, topics = retally(recording, "/uav2", uav2.model)
    assert states == uav2.reference.steps + 1
    assert abs(collected - uav2.observer.tally.collected) <= 1e-9 * collected
    assert {t for t in topics if t != "/diagnostics"} == {f"/uav2{t}" for t in CONTRACT}
