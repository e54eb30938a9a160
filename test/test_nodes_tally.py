# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The tally over DDS with a second answerer: real nodes, real extra publishers.

A second ``channel_node`` (identical, or on another scenario), a foreign ``sum_rate``
publisher, a flood of answers before the mission: each time the policy's figure is the
flown trajectory's, the mission is reported CONFLICT (or the drops counted) and both sides
warn, in throttled lines with a count. Every wait is for an event.
"""

from __future__ import annotations

import re
from types import SimpleNamespace

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, Float64MultiArray, UInt8

from nodes_support import free_domain, group_alive, make_weights, wait_for
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.nodes.common import RELIABLE, WARN_FIRST
from uav_ls_rl.nodes.harness import NodeGroup, Observing
from uav_ls_rl.nodes.messages import Answer, answer_from_msg, answer_to_msg
from uav_ls_rl.nodes.mission_report import report_values
from uav_ls_rl.scenario import load_scenario, resolve_scenario_path

TIMEOUT_S = 90.0
QUIET, LOUD = "paper_fig3_snr-15", "paper_fig3_snr10"   # one grid, rates 8-79 x apart
FLOOD = 10_000
STEP_PERIOD_S = 0.05


def _tally_line(node):
    match = re.search(r"mission done: collected ([0-9.]+) bit/Hz over (\d+) steps(.*?);",
                      node.output())
    return (float(match.group(1)), int(match.group(2)), match.group(3)) if match else None


@pytest.fixture
def mission(tmp_path, request):
    """The simulator and the channel of a QUIET mission, a policy held before its first step.

    Parametrized indirectly, the simulator steps at that period (s) instead of at once.
    """
    domain = free_domain()
    model = MissionModel(load_scenario(QUIET))
    with Observing(domain, model) as (observer, _):
        with NodeGroup(domain, tmp_path) as group:
            path = str(resolve_scenario_path(QUIET))
            sim = group.start("uav_sim_node", {"scenario": path,
                                               "step_period_s": getattr(request, "param", 0.0)})
            wait_for(lambda: observer.states, TIMEOUT_S, "the simulator")
            channel = group.start("channel_node", {"scenario": path, "expected": True})
            wait_for(lambda: observer.matched("step_sum_rate"), TIMEOUT_S, "the channel")
            yield SimpleNamespace(observer=observer, group=group, sim=sim, channel=channel,
                                  model=model, path=path, tmp_path=tmp_path)
        for node in group.nodes:
            assert not group_alive(node.process.pid), node.name


def _fly(m, channels: int = 1):
    """Start the policy, release it once ``channels`` answer, and wait for its tally.

    With one channel the figure is the flown trajectory's; with two it is never above it,
    and it is the same unless INCOMPLETE: the policy may have heard one channel a few steps
    before the other.
    """
    weights = make_weights(m.tmp_path / "w.pt", QUIET, seed=3)
    policy = m.group.start("policy_node", {"scenario": m.path, "weights": weights,
                                           "min_subscribers": 3, "tally_wait_s": 3.0,
                                           "channel_wait_s": TIMEOUT_S / 2})
    wait_for(lambda: m.observer.count_publishers("/uav/cmd") == 1
             and m.observer.count_subscribers("/step_sum_rate") >= 2 + channels
             and m.observer.count_publishers("/step_sum_rate") >= channels, TIMEOUT_S,
             "the policy and the channels")
    m.observer.create_subscription(UInt8, "/uav/cmd", lambda msg: None, RELIABLE)  # release
    wait_for(lambda: m.observer.done and _tally_line(policy), TIMEOUT_S, "the tally")
    collected, steps, note = _tally_line(policy)
    _, flown, _ = m.observer.result()   # the expected data of the flown trajectory
    incomplete = re.search(r"INCOMPLETE: (\d+) steps flown", note)
    assert (int(incomplete.group(1)) if incomplete else steps) == len(m.observer.states) - 1 > 5
    assert channels > 1 or not incomplete, note
    assert collected <= flown * (1 + 1e-6), (collected, flown, policy.output())
    if channels == 1 or "INCOMPLETE" not in note:
        assert abs(collected - flown) <= 1e-6 * flown, (collected, flown, policy.output())
    return policy, note


@pytest.mark.parametrize("mission", [STEP_PERIOD_S], indirect=True)
@pytest.mark.parametrize("scenario", [QUIET, LOUD])
def test_a_second_channel_answering_the_mission_is_a_conflict(mission, scenario):
    """An identical second channel, or one of a scenario with 8-79x the rates: not added up.

    The mission steps at a pace, so that the two channels' answers interleave: a channel
    whose answers all come after the mission's end looks like a restarted one.
    """
    m = mission
    (m.tmp_path / "second").mkdir()
    with NodeGroup(m.group.domain_id, m.tmp_path / "second") as group:
        second = group.start("channel_node", {
            "scenario": str(resolve_scenario_path(scenario)), "expected": True})
        wait_for(lambda: m.observer.count_subscribers("/uav/state") >= 3, TIMEOUT_S,
                 "the second channel")
        policy, note = _fly(m, channels=2)
        wait_for(lambda: len({a.channel for a in map(answer_from_msg, m.observer.received[
            "step_sum_rate"]) if a.step == len(m.observer.states) - 1}) == 2, TIMEOUT_S,
            "both channels answering the last state")
        assert "CONFLICT: 2 channel runs answered at once" in note, policy.output()
        assert "answer this mission at once" in policy.output()
        wait_for(lambda: 1 in m.observer.reports, TIMEOUT_S, "the mission report")
        report = m.observer.reports[1]
        assert report.level == DiagnosticStatus.WARN and "CONFLICT" in report.message
        assert report_values(report)["conflict"] == "true"
        for channel in (m.channel, second):   # each side warns, with a count
            assert re.search(r"another publisher answers on /step_sum_rate \(channel \d+\)"
                             r".*CONFLICT \(\d+ so far\)", channel.output()), channel.output()
    assert not group_alive(second.process.pid)


def test_a_foreign_sum_rate_publisher_is_not_tallied_and_reported(mission):
    m = mission
    foreign = m.observer.create_publisher(Float64, "/sum_rate", RELIABLE)
    foreign.publish(Float64(data=1e6))
    wait_for(lambda: "other publisher(s) on /sum_rate" in m.channel.output(), TIMEOUT_S,
             "the channel's warning")
    policy, note = _fly(m)
    assert "CONFLICT: 1 foreign sum_rate publisher(s)" in note
    assert "that are not channels" in policy.output()


def test_a_flood_before_the_mission_is_dropped_and_counted(mission):
    """10k answers of a foreign run numbering steps at will, and 10k bad states."""
    m = mission
    flood = m.observer.create_publisher(Float64MultiArray, "/step_sum_rate", FLOOD)
    bad_states = m.observer.create_publisher(Float64MultiArray, "/uav/state", QoSProfile(
        depth=FLOOD, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))   # as the simulator's
    weights = make_weights(m.tmp_path / "w.pt", QUIET, seed=3)
    policy = m.group.start("policy_node", {"scenario": m.path, "weights": weights,
                                           "min_subscribers": 3, "tally_wait_s": 3.0})
    wait_for(lambda: m.observer.count_subscribers("/step_sum_rate") >= 3
             and flood.get_subscription_count() >= 3, TIMEOUT_S, "the policy")
    for i in range(FLOOD):
        flood.publish(answer_to_msg(Answer(i % 5000, 50.0, 12345)))
    sentinel = answer_to_msg(Answer(0, 1.0, 12345))
    sentinel.data[1] = float("nan")   # malformed: logged at once, after the whole flood
    flood.publish(sentinel)
    wait_for(lambda: "sum_rate is not finite" in policy.output(), TIMEOUT_S,
             "the end of the flood at the policy")
    m.observer.destroy_publisher(flood)
    m.observer.create_subscription(UInt8, "/uav/cmd", lambda msg: None, RELIABLE)  # release
    wait_for(lambda: m.observer.done and _tally_line(policy), TIMEOUT_S, "the tally")
    collected, steps, note = _tally_line(policy)
    _, flown, _ = m.observer.result()
    assert abs(collected - flown) <= 1e-6 * flown and "INCOMPLETE" not in note
    dropped = int(re.search(r"step_sum_rate: (\d+) answers dropped", policy.output()).group(1))
    assert dropped >= FLOOD // 10   # those DDS delivered: all but steps 0 and 1, counted
    for _ in range(FLOOD):   # after the mission: they would push the latched state out
        bad_states.publish(Float64MultiArray(data=[0.0] * 3))
    wait_for(lambda: "dropped /uav/state" in m.channel.output(), TIMEOUT_S, "the bad states")
    # Throttled: the first few lines, then one per period, each with its count so far.
    for node, text in ((policy, "dropped step_sum_rate: channel 12345"),
                       (m.channel, "dropped /uav/state"),
                       (m.channel, "another publisher answers")):
        lines = [line for line in node.output().splitlines() if text in line]
        assert WARN_FIRST < len(lines) <= WARN_FIRST + 4, (text, len(lines))
        counts = [int(re.search(r"\((\d+) so far\)", line).group(1)) for line in lines]
        assert counts[:WARN_FIRST + 1] == list(range(1, WARN_FIRST + 2)), (text, counts)
        assert counts == sorted(counts), (text, counts)
