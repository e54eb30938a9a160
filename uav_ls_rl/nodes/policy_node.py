# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``policy_node``: the trained Q-network deciding each move from ``/uav/state``.

On every state that is not ``done`` it publishes the action on ``/uav/cmd`` and the grid
point it leads to on ``/uav/waypoint`` (z = altitude, 0 for a landed stay). It tallies
collected data from the channel's answers on ``step_sum_rate``, keyed by the step each
answers (:class:`DataTally`: exact across duplicates and a ``channel_node`` restart; a
second channel answering at once, or a foreign ``sum_rate`` publisher, makes the mission
CONFLICT) and logs it, with its decision latency, when the mission is done. Without a
state for ``state_timeout_s`` it warns and stops commanding until states come back.
Exactly one commander may drive a mission: while another node publishes on ``/uav/cmd``
it logs an error and sends nothing (the other one, if it is a ``policy_node``, does the
same), until it is gone.

With ``learn`` it adapts its policy to the world it flies in from the rates it measures
(:class:`uav_ls_rl.online.OnlineLearner`): it re-plans within a mission as the rates arrive;
after each mission it learns in the background, saves the weights to ``save_weights`` and
flies the next mission (a fresh start state after ``done``) with the adapted policy. The
battery shield is then always on.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, UInt8

from uav_ls_rl.files import check_writable
from uav_ls_rl.mission import ACTION_NAMES
from uav_ls_rl.nodes.common import (DEFAULT_SCENARIO, declare, LATCHED_QUEUE, RELIABLE,
                                    RELIABLE_QUEUE, RepeatedWarning, run,
                                    SumRateIntruders)
from uav_ls_rl.nodes.messages import (answer_from_msg, DataTally, grid_point, spent_of,
                                      state_from_msg, tally_report)
from uav_ls_rl.scenario import load_scenario

#: Before the first command, ``/uav/state`` must have been quiet this long (s), so that the
#: whole latched history has arrived (a simulator waiting for a command sends nothing).
HISTORY_SETTLE_S = 0.2


class PolicyNode(Node):
    """Wires ``QPolicy.act`` between ``/uav/state`` and ``/uav/cmd`` + ``/uav/waypoint``."""

    def __init__(self):
        super().__init__("policy_node")
        scenario = load_scenario(declare(
            self, "scenario", DEFAULT_SCENARIO, "scenario YAML path or shipped name"))
        weights = declare(self, "weights", "",
                          "weights file; empty: the shipped weights matching the scenario")
        self.shield = declare(self, "shield", True,
                              "only take actions after which the final point stays reachable")
        self.timeout_s = declare(self, "state_timeout_s", 5.0,
                                 "warn and stop commanding after this long without /uav/state",
                                 0.05, 3600.0)
        self.tally_wait_s = declare(self, "tally_wait_s", 1.0,
                                    "at done, how long to wait for the last answer on "
                                    "step_sum_rate", 0.0, 60.0)
        self.min_subscribers = declare(
            self, "min_subscribers", 1, "send the first command once /uav/cmd has this many "
            "subscribers (the simulator; more to let observers see every command)", 1, 100)
        self.channel_wait_s = declare(
            self, "channel_wait_s", 2.0, "before the first command, wait this long for a "
            "step_sum_rate publisher (the channel) so that the tally is complete", 0.0, 60.0)
        self.frame_id = declare(self, "frame_id", "map",
                                "frame of the published waypoints")
        learn = declare(self, "learn", False, "adapt the policy from the measured /sum_rate "
                        "after each mission and fly the next mission with it")
        save_weights = declare(self, "save_weights", "", "with learn: write the adapted "
                               "weights here (atomically) after each mission; empty: do not")
        learn_seed = declare(self, "learn_seed", 0, "with learn: seed of the learner",
                             0, 2 ** 31 - 1)
        if save_weights:
            check_writable(save_weights, "save_weights file")
        import torch

        from uav_ls_rl.policy import QPolicy  # torch is heavy: only the policy node needs it
        torch.set_num_threads(1)  # one small forward pass per step: threads only add latency
        self.policy = QPolicy.load(weights or None, scenario)
        self.model = self.policy.model
        self.learner = None
        if learn:
            from uav_ls_rl.online import OnlineLearner
            self.learner = OnlineLearner(scenario, self.policy, learn_seed, save_weights or None,
                                         self.get_logger().info)
            self.shield = True
        self.pending_index = 0
        self.learned_index: dict[int, int] = {}   # step -> the learner's index of its state
        # (ahead_steps=1: the next state exists only once this node has commanded)
        self.tally = DataTally.of(self.model, ahead_steps=1)
        self.latency_s: list[float] = []
        self.last_state = time.monotonic()
        self.stale = self.finished = False
        self.done_at: float | None = None
        self.pending: tuple[int, int, float] | None = None
        self.first_state: float | None = None
        self.last_rate = 0.0
        self.blocked = False   # another commander is on /uav/cmd
        self.sum_rate_intruders = 0   # publishers on sum_rate that are not channels
        self.conflict_warned = False
        self.bad_state, self.bad_answer, self.untallied = (RepeatedWarning(self)
                                                           for _ in range(3))

        self.cmd_pub = self.create_publisher(UInt8, "uav/cmd", RELIABLE)
        self.waypoint_pub = self.create_publisher(PoseStamped, "uav/waypoint", RELIABLE)
        self.create_subscription(Float64MultiArray, "uav/state", self.on_state, LATCHED_QUEUE)
        self.answer_sub = self.create_subscription(Float64MultiArray, "step_sum_rate",
                                                   self.on_answer, RELIABLE_QUEUE)
        self.intruders = SumRateIntruders(self)
        self.gate = self.create_timer(0.01, self.open_gate)
        self.create_timer(min(0.1, self.timeout_s / 2), self.on_timer)
        self.get_logger().info(
            f"scenario {scenario.name}: weights {self.policy.path}, "
            f"shield {'on' if self.shield else 'off'}; waiting for /uav/state")

    def on_state(self, msg: Float64MultiArray) -> None:
        """Decide and publish one action; drop what is malformed."""
        received = time.perf_counter()
        try:
            state = state_from_msg(msg)
            point = grid_point(self.model, state.x_m, state.y_m)
            spent = spent_of(self.model, state)
        except ValueError as exc:
            self.bad_state(f"dropped /uav/state: {exc}")
            return
        self.last_state = time.monotonic()
        if self.stale:
            self.stale = False
            self.get_logger().info("/uav/state is back: commanding again")
        if self.finished and self.learner is not None and spent == 0 and not state.done:
            self.next_mission()
        if self.finished or self.done_at is not None:
            return
        self.tally.add_state(state.step)
        if self.learner is not None:
            self.pending_index = self.learner.record_state(point, spent)
            self.learned_index[state.step] = self.pending_index
        if state.done:
            self.pending = None
            self.done_at = time.monotonic()
            self.on_timer()
            return
        self.pending = (point, spent, received)
        if self.gate is None:
            self.decide()
        elif self.first_state is None:
            self.first_state = time.monotonic()

    def other_commanders(self) -> bool:
        """Whether another node publishes on ``/uav/cmd``; log each change loudly.

        Two commanders would both answer every state: twice the commands, and the shield
        of each defeated by the other's moves.
        """
        topic = self.cmd_pub.topic_name
        others = self.count_publishers(topic) - 1
        if others > 0 and not self.blocked:
            self.blocked = True
            names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                            for i in self.get_publishers_info_by_topic(topic)
                            if "_UNKNOWN_" not in i.node_name}) or ["a node not yet named"]
            self.get_logger().error(
                f"another commander publishes on {topic} ({others} other publisher(s) among "
                f"{', '.join(names)}): not commanding; exactly one policy may drive a mission")
        elif others <= 0 and self.blocked:
            self.blocked = False
            self.get_logger().warn(f"{topic}: the other commander is gone: commanding again")
        return self.blocked

    def open_gate(self) -> None:
        """Before the first command: wait until it cannot be lost and rates can be tallied.

        A command published before ``/uav/cmd`` matches the simulator's subscription is lost
        (the topic is volatile) and the mission would stall; a ``step_sum_rate`` answer sent
        before ours matches would be missing from the tally. States arriving meanwhile
        replace each other: a policy that joins a running mission gets the simulator's
        latched history and must answer only the newest state, or several commands would
        be in flight; the history comes as one burst, so the gate also waits until
        ``/uav/state`` has been quiet for ``HISTORY_SETTLE_S``.
        """
        if self.pending is None or time.monotonic() - self.last_state < HISTORY_SETTLE_S:
            return
        if self.other_commanders():
            return
        if self.cmd_pub.get_subscription_count() < self.min_subscribers:
            return
        matched = self.answer_sub.get_publisher_count()
        if matched == 0 or matched < self.count_publishers(self.answer_sub.topic_name):
            if time.monotonic() - self.first_state < self.channel_wait_s:
                return   # every answerer the graph lists must be heard from the first step
            if matched == 0:
                self.get_logger().warn("no channel answers on step_sum_rate: collected data "
                                       "is not tallied")
        self.gate.cancel()
        self.destroy_timer(self.gate)
        self.gate = None
        self.decide(gated=True)

    def decide(self, gated: bool = False) -> None:
        """Publish the action and waypoint for the pending state (none while another commands)."""
        if self.pending is None or self.other_commanders():
            return
        point, spent, received = self.pending
        self.pending = None
        if self.learner is not None:
            action = int(self.learner.act(point, spent))
            self.learner.record_action(self.pending_index, action)
        else:
            action = int(self.policy.act(point, spent, shield=self.shield))
        self.cmd_pub.publish(UInt8(data=action))
        waypoint = PoseStamped()
        waypoint.header.frame_id = self.frame_id
        waypoint.header.stamp = self.get_clock().now().to_msg()
        target = int(self.model.next_point[point, action])
        waypoint.pose.position.x, waypoint.pose.position.y = map(
            float, self.model.points_m[target])
        waypoint.pose.position.z = (0.0 if self.model.lands[point, action]
                                    else float(self.model.scenario.altitude_m))
        waypoint.pose.orientation.w = 1.0
        self.waypoint_pub.publish(waypoint)
        if not gated:   # the first decision's wait for matching is not decision latency
            self.latency_s.append(time.perf_counter() - received)
        self.get_logger().debug(f"point {point}, spent {spent} -> {action} "
                                f"{ACTION_NAMES[action]}")

    def on_answer(self, msg: Float64MultiArray) -> None:
        """Tally the channel's answer for one step; drop what is malformed or not ours."""
        try:
            answer = answer_from_msg(msg)
        except ValueError as exc:
            self.bad_answer(f"dropped step_sum_rate: {exc}")
            return
        if self.finished:
            return
        if not self.tally.add_rate(answer):
            self.untallied(f"dropped step_sum_rate: channel {answer.channel} answers step "
                           f"{answer.step}, beyond the states received (or too many channels)")
            return
        self.last_rate = time.monotonic()
        if self.learner is not None and not self.tally.conflict \
                and answer.step in self.learned_index:   # learning within the mission
            self.learner.measured(self.learned_index[answer.step], answer.sum_rate)
        if self.tally.conflict and not self.conflict_warned:
            self.conflict_warned = True
            self.get_logger().warn(
                f"{len(self.tally.answers)} channel runs answer this mission at once on "
                f"{self.answer_sub.topic_name}: only one may; a step counts only if every "
                f"run answered it, at the lowest of their rates: CONFLICT")
        if self.done_at is not None and self.tally.complete:
            self.finish()

    def check_sum_rate(self, settled: bool = False) -> None:
        """Note, and warn once, a ``sum_rate`` publisher that is not a channel."""
        extra = self.intruders.count(settled)
        if extra > self.sum_rate_intruders:
            self.get_logger().warn(
                f"{extra} publisher(s) on {self.intruders.sum_rate} that are not channels: "
                f"their rates are not tallied (only step_sum_rate is): CONFLICT")
        self.sum_rate_intruders = max(self.sum_rate_intruders, extra)

    def on_timer(self) -> None:
        """Watchdog for ``/uav/state``; at done, log the tally once the last rate is in."""
        now = time.monotonic()
        if not self.finished:
            self.check_sum_rate()
        if self.done_at is not None and not self.finished:
            if self.tally.complete or now - max(self.done_at, self.last_rate) >= self.tally_wait_s:
                self.finish()
            return
        if self.blocked and self.gate is None:
            self.decide(gated=True)   # the other commander may be gone
        if not self.finished and not self.stale and now - self.last_state > self.timeout_s:
            self.stale = True
            self.get_logger().warn(f"no /uav/state for {self.timeout_s:g} s: stopped "
                                   f"commanding until a state arrives")

    def finish(self) -> None:
        """Log the mission's collected data and the decision latency, then stop."""
        self.check_sum_rate(settled=True)
        self.finished = True
        tally = self.tally
        warnings, gap = tally_report(tally, self.sum_rate_intruders)
        for warning in warnings:
            self.get_logger().warn(warning)
        lat = np.array(self.latency_s or [float("nan")]) * 1e3
        self.get_logger().info(
            f"mission done: collected {tally.collected:.6f} bit/Hz over "
            f"{tally.paired_steps} steps{gap}; decision latency p50 {np.percentile(lat, 50):.3f} "
            f"ms p99 {np.percentile(lat, 99):.3f} ms over {len(self.latency_s)} decisions")
        if self.learner is not None:
            self.learner.end_mission({self.learned_index[step]: rate for step, rate
                                      in tally.rates_by_step().items()
                                      if step in self.learned_index})

    def next_mission(self) -> None:
        """A fresh start state after a finished mission: fly it with the latest policy."""
        self.finished = False
        self.done_at = None
        self.tally = DataTally.of(self.model, ahead_steps=1)
        self.latency_s = []
        self.learned_index = {}
        self.sum_rate_intruders, self.conflict_warned = 0, False
        self.learner.new_mission()
        self.get_logger().info("next mission: "
                               + ("still learning, flying the previous policy"
                                  if self.learner.busy else "flying the adapted policy"))


def main(args: list[str] | None = None) -> int:
    """Console script ``policy_node``."""
    return run(PolicyNode, args)


if __name__ == "__main__":
    sys.exit(main())
