# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Each node alone against the test as its peer: bad input is dropped, good input handled.

Every node process runs on a private domain with an in-process observer that publishes
what the node's peers would; malformed messages are sent before a good one, which must
still be handled. Nodes that must refuse to start are run to their exit.
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
import yaml
from std_msgs.msg import Float64MultiArray, UInt8

from nodes_support import free_domain, group_alive, make_weights, node_command, wait_for
from uav_ls_rl.nodes.harness import NodeGroup, Observing, ros_env
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.nodes.common import LATCHED, RELIABLE
from uav_ls_rl.nodes.messages import (Answer, answer_from_msg, answer_to_msg, state_to_msg,
                                      UavState)
from uav_ls_rl.scenario import load_scenario, resolve_scenario_path

SCENARIO = "paper_fig3_snr10"
MODEL = MissionModel(load_scenario(SCENARIO))
FULL_WH = MODEL.energy.battery_j / 3600.0
FLIGHT_WH = MODEL.energy.flight_step_j / 3600.0


def raw_state(*values) -> Float64MultiArray:
    """A ``/uav/state`` message with arbitrary content (malformed on purpose)."""
    return Float64MultiArray(data=[float(v) for v in values])


def good_state(x, y, battery_wh, landed=False, done=False, step=0) -> Float64MultiArray:
    """A well-formed state."""
    point = MODEL.index_of((x, y))
    return state_to_msg(UavState(x, y, battery_wh, landed, bool(MODEL.is_landing_spot[point]),
                                 done, step))


def answer(step, sum_rate, channel=1) -> Float64MultiArray:
    """A channel's answer for ``step``."""
    return answer_to_msg(Answer(step, sum_rate, channel))


@pytest.fixture
def peer(tmp_path):
    """A private domain, an observer in it and a node group that is always torn down."""
    domain = free_domain()
    with Observing(domain, MODEL) as (observer, _):
        with NodeGroup(domain, tmp_path) as group:
            yield observer, group
        for node in group.nodes:
            assert not group_alive(node.process.pid), f"{node.name} left processes behind"


def count(node, text: str) -> int:
    """How often ``text`` occurs in a node's output."""
    return node.output().count(text)


def test_simulator_drops_bad_commands_and_steps_on_good_ones(peer):
    """Action 9 is dropped; then +x, -x and an off-grid move step through the core rules."""
    observer, group = peer
    sim = group.start("uav_sim_node", {"scenario": SCENARIO})
    cmd = observer.create_publisher(UInt8, "/uav/cmd", RELIABLE)
    wait_for(lambda: observer.states and cmd.get_subscription_count(), 10, "the simulator")
    first = observer.states[0][1]
    assert (first.x_m, first.y_m, first.battery_wh, first.done) == (0, 0, FULL_WH, False)
    cmd.publish(UInt8(data=9))
    wait_for(lambda: count(sim, "dropped /uav/cmd 9"), 5, "the warning about action 9")
    for action, where in ((1, (100, 0)), (5, (0, 0)), (6, (0, 0))):  # 6 = -x-y: off the grid
        cmd.publish(UInt8(data=action))
        steps = len(observer.states)
        wait_for(lambda: len(observer.states) > steps, 5, f"the state after action {action}")
        state = observer.states[-1][1]
        assert (state.x_m, state.y_m) == where
    assert len(observer.states) == 4
    assert math.isclose(observer.states[-1][1].battery_wh, FULL_WH - 3 * FLIGHT_WH)
    assert count(sim, "leaves the grid") == 1
    for action in [3] * 6 + [1, 0, 0]:   # to the landing spot (100, 600), then land twice
        steps = len(observer.states)
        cmd.publish(UInt8(data=action))
        wait_for(lambda: len(observer.states) > steps, 5, f"the state after action {action}")
    landed = observer.states[-1][1]
    assert (landed.x_m, landed.y_m, landed.landed, landed.ls_available) == (100, 600, True, True)
    landed_wh = MODEL.energy.landed_units * float(MODEL.energy.unit_j) / 3600
    assert math.isclose(observer.states[-2][1].battery_wh - landed.battery_wh, landed_wh)
    # A pose per step; the start's pose too when the subscription matched before it was sent
    # (the state is latched, the pose is not).
    wait_for(lambda: len(observer.received["/uav/pose"]) >= len(observer.states) - 1, 5,
             "a pose per step")
    assert len(observer.received["/uav/pose"]) - len(observer.states) in (-1, 0)
    assert [p.pose.position.z for p in observer.received["/uav/pose"][-3:]] == [40.0, 0, 0]
    wait_for(lambda: observer.received["/uav/path"] and len(
        observer.received["/uav/path"][-1].poses) == len(observer.states), 5, "the path")
    assert sim.process.poll() is None


def test_simulator_paces_steps_from_the_params_file(peer, tmp_path):
    """``step_period_s`` read from ``--params-file``: steps come no faster than the period."""
    observer, group = peer
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(
        {"uav_sim_node": {"ros__parameters": {"scenario": SCENARIO, "step_period_s": 0.25}}}))
    group.start("uav_sim_node", params_path=params)
    cmd = observer.create_publisher(UInt8, "/uav/cmd", RELIABLE)
    wait_for(lambda: observer.states and cmd.get_subscription_count(), 10, "the simulator")
    for step in range(1, 4):
        cmd.publish(UInt8(data=3))
        wait_for(lambda: len(observer.states) > step, 5, "a paced step")
    # The simulator's own stamps, not arrival times: delivery jitter must not count.
    wait_for(lambda: len(observer.received["/uav/pose"]) >= 3, 5, "a pose per step")
    stamps = [p.header.stamp.sec + 1e-9 * p.header.stamp.nanosec
              for p in observer.received["/uav/pose"][-3:]]
    assert min(np.diff(stamps)) > 0.2
    assert observer.states[-1][1].y_m == 300


@pytest.mark.parametrize("expected", [True, False])
def test_channel_answers_each_good_state_once(peer, expected):
    """Malformed and off-grid states get no answer; each good one exactly one of each topic."""
    observer, group = peer
    channel = group.start("channel_node", {"scenario": SCENARIO, "expected": expected,
                                           "seed": 11})
    states = observer.create_publisher(Float64MultiArray, "/uav/state", LATCHED)
    wait_for(lambda: states.get_subscription_count() and observer.matched("/sum_rate")
             and observer.matched("/user_rates") and observer.matched("/step_sum_rate"), 10,
             "the channel node")
    bad = [raw_state(0, 0, 31), raw_state(0, math.nan, 31, 0, 0, 0, 0),
           raw_state(50, 0, 31, 0, 0, 0, 0), raw_state(1100, 0, 31, 0, 0, 0, 0),
           raw_state(0, 0, 31, 0.5, 0, 0, 0), raw_state(0, 0, 31, 0, 0, 0, 1.5),
           raw_state(0, 0, 31, 0, 0, 0, -1), raw_state(0, 0, 31, 0, 0, 0)]
    for msg in bad:
        states.publish(msg)
    wait_for(lambda: count(channel, "dropped /uav/state") == len(bad), 5, "a warning each")
    points = [(800, 100), (0, 0), (500, 600), (800, 100), (1000, 1000)]
    for step, (x, y) in enumerate(points, 3):
        states.publish(good_state(x, y, 20.0, step=step))
    sentinel = (300, 900)   # answered after everything before it (one reliable stream)
    states.publish(good_state(*sentinel, 20.0, step=40))
    wait_for(lambda: len(observer.received["/sum_rate"]) >= len(points) + 1
             and len(observer.received["/user_rates"]) >= len(points) + 1
             and len(observer.received["/step_sum_rate"]) >= len(points) + 1, 5, "the answers")
    rates = [np.array(m.data) for m in observer.received["/user_rates"]]
    sums = [m.data for m in observer.received["/sum_rate"]]
    answers = [answer_from_msg(m) for m in observer.received["/step_sum_rate"]]
    assert len(rates) == len(sums) == len(answers) == len(points) + 1   # none for bad states
    assert [a.step for a in answers] == [*range(3, 3 + len(points)), 40]
    assert [a.sum_rate for a in answers] == sums
    assert len({a.channel for a in answers}) == 1
    if expected:
        assert sums[-1] == MODEL.rates.expected_sum_rate[MODEL.index_of(sentinel)]
    rates, sums = rates[:-1], sums[:-1]
    index = [MODEL.index_of(p) for p in points]
    if expected:
        reference = MODEL.rates.expected_rates[index]
    else:   # the same draws as the node: one generator seeded 11, one state at a time
        rng = np.random.default_rng(11)
        reference = [MODEL.rates.sample_rates(rng, [i])[0] for i in index]
        assert not np.allclose(rates[0], MODEL.rates.expected_rates[index[0]])
    for got, want, total in zip(rates, reference, sums):
        np.testing.assert_allclose(got, want, rtol=1e-12)
        assert math.isclose(got.sum(), total, rel_tol=1e-12)
    assert channel.process.poll() is None


def test_policy_drops_bad_states_warns_when_states_stop_and_tallies(peer, tmp_path):
    """Bad states are dropped; good ones commanded; the watchdog; the tally at done."""
    from geometry_msgs.msg import PoseStamped

    from uav_ls_rl.policy import QPolicy

    observer, group = peer
    weights = make_weights(tmp_path / "w.pt", SCENARIO, seed=5)
    policy = QPolicy.load(weights, MODEL.scenario)
    node = group.start("policy_node", {"scenario": SCENARIO, "weights": weights,
                                       "state_timeout_s": 0.6, "channel_wait_s": 0.0})
    states = observer.create_publisher(Float64MultiArray, "/uav/state", LATCHED)
    rates = observer.create_publisher(Float64MultiArray, "/step_sum_rate", RELIABLE)
    bad_rates = observer.create_publisher(Float64MultiArray, "/step_sum_rate", RELIABLE)
    waypoints = []
    observer.create_subscription(PoseStamped, "/uav/waypoint", waypoints.append, RELIABLE)
    wait_for(lambda: states.get_subscription_count() and rates.get_subscription_count()
             and observer.matched("/uav/cmd"), 20, "the policy node")
    wait_for(lambda: count(node, "stopped commanding"), 5, "the watchdog's first warning")
    bad = [raw_state(0, 0, 31, 0, 0, 0), raw_state(0, 0, math.nan, 0, 0, 0, 0),
           raw_state(150, 0, 31, 0, 0, 0, 0), raw_state(0, 0, 40, 0, 0, 0, 0),
           raw_state(0, 0, 31, 0, 0, 2, 0)]
    for i, msg in enumerate(bad, 1):
        states.publish(msg)
        wait_for(lambda: count(node, "dropped /uav/state") == i, 5, f"dropped state {i}")
    wait_for(lambda: bad_rates.get_subscription_count(), 20, "the policy's step_sum_rate")
    bad_rates.publish(answer(1, math.nan))
    wait_for(lambda: count(node, "dropped step_sum_rate") == 1, 5, "the dropped rate")
    assert not observer.commands

    rates.publish(answer(0, 1.0))   # the initial state's rate: not collected
    states.publish(good_state(0, 0, FULL_WH))
    wait_for(lambda: len(observer.commands) == 1 and waypoints, 5, "the first command")
    action = observer.commands[0][1]
    assert action == policy.act(MODEL.start, 0)
    target = MODEL.points_m[MODEL.next_point[MODEL.start, action]]
    assert [waypoints[0].pose.position.x, waypoints[0].pose.position.y] == target.tolist()
    assert count(node, "is back") == 1

    warnings = count(node, "stopped commanding")
    wait_for(lambda: count(node, "stopped commanding") > warnings, 3, "the watchdog")
    assert len(observer.commands) == 1
    x, y = target
    rates.publish(answer(1, 2.0))
    states.publish(good_state(x, y, FULL_WH - FLIGHT_WH, step=1))
    wait_for(lambda: len(observer.commands) == 2, 5, "the command after the pause")
    assert count(node, "is back") == 2
    rates.publish(answer(1, 2.0))   # a duplicate: counted once
    rates.publish(answer(2, 4.0))
    states.publish(good_state(x, y, 0.5, done=True, step=2))
    wait_for(lambda: count(node, "mission done:"), 5, "the tally")
    assert f"collected {MODEL.step_s * 6.0:.6f} bit/Hz over 2 steps" in node.output()
    assert len(observer.commands) == 2
    assert node.process.poll() is None


def test_nodes_refuse_bad_weights_and_parameters_with_one_line(tmp_path):
    """Foreign, corrupt or missing weights and bad parameters: exit 2, one line, no trace."""
    foreign = make_weights(tmp_path / "snr-15.pt", "paper_fig3_snr-15")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a torch file")
    custom = tmp_path / "custom.yaml"
    data = yaml.safe_load(resolve_scenario_path(SCENARIO).read_text())
    data["uav"]["battery_wh"] = 30
    custom.write_text(yaml.safe_dump(data))
    cases = {
        "trained for scenario 'paper_fig3_snr-15'": node_command(
            "policy_node", f"scenario:={SCENARIO}", f"weights:={foreign}"),
        "not a readable weights file": node_command(
            "policy_node", f"scenario:={SCENARIO}", f"weights:={corrupt}"),
        "no shipped weights": node_command("policy_node", f"scenario:={custom}"),
        "no such scenario file": node_command("channel_node", "scenario:=/nonexistent.yaml"),
        "out of range": node_command("uav_sim_node", "step_period_s:=-1.0"),
        "save_weights file is a folder, not a file": node_command(
            "policy_node", f"scenario:={SCENARIO}", "learn:=true",
            f"weights:={make_weights(tmp_path / 'ok.pt', SCENARIO)}", f"save_weights:={tmp_path}"),
    }
    env = ros_env(free_domain())
    running = {text: subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True,
                                      stdin=subprocess.DEVNULL, start_new_session=True)
               for text, cmd in cases.items()}
    try:
        for text, process in running.items():
            out, err = process.communicate(timeout=60)
            lines = [line for line in err.splitlines() if line.strip()]
            assert process.returncode == 2, (text, out, err)
            assert len(lines) == 1 and text in lines[0], (text, err)
            assert lines[0].startswith("[FATAL]")
    finally:
        for process in running.values():
            if process.poll() is None:
                process.kill()
                process.wait()


def test_policy_rejoining_a_mission_acts_on_the_latest_state_only(peer, tmp_path):
    """A policy started mid-mission gets the latched history but answers only its newest.

    Answering each old state would put several commands in flight: the trajectory would
    leave the policy's own, and commands would reach the simulator after ``done``.
    """
    from uav_ls_rl.policy import QPolicy

    observer, group = peer
    sim = group.start("uav_sim_node", {"scenario": SCENARIO})
    cmd = observer.create_publisher(UInt8, "/uav/cmd", RELIABLE)
    wait_for(lambda: observer.states and cmd.get_subscription_count(), 10, "the simulator")
    for step in range(1, 4):
        cmd.publish(UInt8(data=3))   # +y, three times, before any policy runs
        wait_for(lambda: len(observer.states) > step, 5, "a step")
    observer.destroy_publisher(cmd)   # else the policy would see a second commander
    weights = make_weights(tmp_path / "w.pt", SCENARIO, seed=2)
    group.start("policy_node", {"scenario": SCENARIO, "weights": weights,
                                "channel_wait_s": 0.0, "min_subscribers": 2})
    policy = QPolicy.load(weights, MODEL.scenario)
    point, spent, expected = MODEL.index_of((0, 300)), 3 * MODEL.energy.flight_units, []
    while not MODEL.energy.exhausted(spent):
        point, spent, _, _ = MODEL.step(point, spent, policy.act(point, spent))
        expected.append(MODEL.points_m[point].tolist())
    # A command answering an old state would come before the policy's last one (one
    # reliable publisher keeps its order): once that has arrived, none can follow.
    wait_for(lambda: observer.done and len(observer.commands) >= 3 + len(expected), 30,
             "the end of the mission and every command")
    assert [[s.x_m, s.y_m] for _, s in observer.states[4:]] == expected
    assert len(observer.commands) == 3 + len(expected)   # the test's three, then the policy's
    assert "ignored /uav/cmd" not in sim.output()


def test_policy_waypoint_is_on_the_ground_for_a_landed_stay(peer, tmp_path):
    """Weights that prefer 'stay': on the landing spot z = 0, elsewhere (a hover) altitude."""
    from geometry_msgs.msg import PoseStamped

    observer, group = peer
    weights = make_weights(tmp_path / "stay.pt", SCENARIO, prefer=0)
    group.start("policy_node", {"scenario": SCENARIO, "weights": weights,
                                "channel_wait_s": 0.0})
    states = observer.create_publisher(Float64MultiArray, "/uav/state", LATCHED)
    waypoints = []
    observer.create_subscription(PoseStamped, "/uav/waypoint", waypoints.append, RELIABLE)
    wait_for(lambda: states.get_subscription_count() and observer.matched("/uav/cmd"), 20,
             "the policy node")
    for i, (x, y, z) in enumerate([(100, 600, 0.0), (0, 0, 40.0)], 1):
        states.publish(good_state(x, y, 20.0))
        wait_for(lambda: len(waypoints) == i, 5, f"waypoint {i}")
        pose = waypoints[-1].pose.position
        assert (pose.x, pose.y, pose.z) == (x, y, z)
        assert observer.commands[-1][1] == 0
