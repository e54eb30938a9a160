# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``policy_node``: the trained Q-network deciding each move from ``/uav/state``.

On every state that is not ``done`` it publishes the action on ``/uav/cmd`` and the grid
point it leads to on ``/uav/waypoint``, when :class:`CommandGate` lets it (the graph ready,
no other commander, states fresh). :class:`MissionTally` sums the channel's answers on
``step_sum_rate`` by step; at ``done`` the mission's report goes out on the latched
``~/mission_report``. With ``learn`` :class:`PolicyLearning` re-plans within a mission,
adapts the policy after it (shield always on), saves it to ``save_weights`` and flies the
next mission with it.
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, UInt8

from uav_ls_rl.files import check_writable
from uav_ls_rl.mission import ACTION_NAMES
from uav_ls_rl.nodes.command_gate import CommandGate
from uav_ls_rl.nodes.common import (DEFAULT_SCENARIO, declare, LATCHED, LATCHED_QUEUE,
                                    RELIABLE, RELIABLE_QUEUE, RepeatedWarning, run,
                                    SumRateIntruders)
from uav_ls_rl.nodes.messages import grid_point, spent_of, state_from_msg, waypoint_msg
from uav_ls_rl.nodes.mission_report import MissionTally
from uav_ls_rl.scenario import load_scenario


class PolicyNode(Node):
    """Wires ``QPolicy.act`` between ``/uav/state`` and ``/uav/cmd`` + ``/uav/waypoint``."""

    def __init__(self):
        super().__init__("policy_node")
        scenario = load_scenario(declare(
            self, "scenario", DEFAULT_SCENARIO, "scenario YAML path or shipped name"))
        weights = declare(self, "weights", "", "weights file or train output folder; "
                          "empty: the shipped weights matching the scenario")
        self.shield = declare(self, "shield", True,
                              "only take actions after which the final point stays reachable")
        self.timeout_s = declare(self, "state_timeout_s", 5.0,
                                 "warn and stop commanding after this long without /uav/state",
                                 0.05, 3600.0)
        self.tally_wait_s = declare(self, "tally_wait_s", 1.0,
                                    "at done, how long to wait for the last answer on "
                                    "step_sum_rate", 0.0, 60.0)
        min_subscribers = declare(
            self, "min_subscribers", 1, "send the first command once /uav/cmd has this many "
            "subscribers (the simulator; more to let observers see every command)", 1, 100)
        channel_wait_s = declare(
            self, "channel_wait_s", 2.0, "before the first command, wait this long for a "
            "step_sum_rate publisher (the channel) so that the tally is complete", 0.0, 60.0)
        self.frame_id = declare(self, "frame_id", "map",
                                "frame of the published waypoints")
        learn = declare(self, "learn", False, "adapt the policy from the measured rates "
                        "after each mission and fly the next mission with it")
        save_weights = declare(self, "save_weights", "", "with learn: write the adapted "
                               "weights here (atomically) after each mission; empty: do not")
        learn_seed = declare(self, "learn_seed", 0, "with learn: seed of the learner",
                             0, 2 ** 31 - 1)
        if save_weights:
            check_writable(save_weights, "save_weights file")
        import torch

        from uav_ls_rl.policy import QPolicy, resolve_weights  # torch: only this node needs it
        torch.set_num_threads(1)  # one small forward pass per step: threads only add latency
        self.policy = QPolicy.load(resolve_weights(weights or None), scenario)
        self.model = self.policy.model
        self.report_pub = self.create_publisher(DiagnosticStatus, "~/mission_report", LATCHED)
        self.learner = None
        if learn:
            from uav_ls_rl.nodes.policy_learning import PolicyLearning
            self.learner = PolicyLearning(self, scenario, self.policy, learn_seed,
                                          save_weights or None, self.report_pub.publish)
            self.shield = True
        self.missions, self.finished, self.pending = 0, False, None
        self.bad_state, *self.bad_answers = (RepeatedWarning(self) for _ in range(3))
        self.intruders = SumRateIntruders(self)
        self.tally = MissionTally(self, self.model, self.intruders, self.bad_answers)

        self.cmd_pub = self.create_publisher(UInt8, "uav/cmd", RELIABLE)
        self.waypoint_pub = self.create_publisher(PoseStamped, "uav/waypoint", RELIABLE)
        self.create_subscription(Float64MultiArray, "uav/state", self.on_state, LATCHED_QUEUE)
        self.answer_sub = self.create_subscription(Float64MultiArray, "step_sum_rate",
                                                   self.on_answer, RELIABLE_QUEUE)
        self.gate = CommandGate(self, self.cmd_pub, self.answer_sub, min_subscribers,
                                channel_wait_s)
        self.gate_timer = self.create_timer(0.01, self.open_gate)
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
        self.gate.state_arrived()
        if self.finished and self.learner is not None and spent == 0 and not state.done:
            self.next_mission()
        if self.finished or self.tally.done_at is not None:
            return
        self.tally.add_state(state.step)
        if self.learner is not None:
            self.learner.record_state(state.step, point, spent)
        if state.done:
            self.pending, self.tally.done_at = None, time.monotonic()
            self.on_timer()
            return
        self.pending = (point, spent, received)
        if self.gate.open:
            self.decide()
        else:
            self.gate.hold()

    def open_gate(self) -> None:
        """Before the first command: wait until it cannot be lost and rates can be tallied."""
        if not self.gate.open and self.pending is not None and self.gate.ready():
            self.gate_timer.cancel()
            self.destroy_timer(self.gate_timer)
            self.decide(gated=True)

    def decide(self, gated: bool = False) -> None:
        """Publish the action and waypoint for the pending state (none while another commands)."""
        if self.pending is None or self.gate.other_commanders():
            return
        if self.learner is not None and not self.learner.rate_in():
            return   # the rate measured in this state first: on_answer or on_timer decides
        point, spent, received = self.pending
        self.pending = None
        action = (self.learner.act(point, spent) if self.learner is not None
                  else int(self.policy.act(point, spent, shield=self.shield)))
        self.cmd_pub.publish(UInt8(data=action))
        self.waypoint_pub.publish(waypoint_msg(self.model, point, action, self.frame_id,
                                               self.get_clock().now().to_msg()))
        if not gated:   # the first decision's wait for matching is not decision latency
            self.tally.latency_s.append(time.perf_counter() - received)
        self.get_logger().debug(f"point {point}, spent {spent} -> {action} "
                                f"{ACTION_NAMES[action]}")

    def on_answer(self, msg: Float64MultiArray) -> None:
        """Tally the channel's answer for one step; the tally drops what is not ours."""
        answer = self.tally.on_answer(msg)
        if answer is not None and self.learner is not None:   # learning within the mission
            self.learner.measured(answer.step, answer.sum_rate, learn=not self.tally.conflict)
            if self.gate.open:
                self.decide()
        if answer is not None and self.tally.due(self.tally_wait_s):
            self.finish()

    def on_timer(self) -> None:
        """Watchdog for ``/uav/state``; at done, report the tally once the last rate is in."""
        if self.finished:
            return
        self.tally.check_sum_rate()
        if self.tally.done_at is not None:
            if self.tally.due(self.tally_wait_s):
                self.finish()
            return
        if self.gate.blocked and self.gate.open:
            self.decide(gated=True)   # the other commander may be gone
        elif self.learner is not None and self.gate.open:
            self.decide()   # a rate that has not come within its wait
        self.gate.watch(self.timeout_s)

    def finish(self) -> None:
        """Log and publish the mission's report, then stop (or learn from it)."""
        self.finished = True
        self.missions += 1
        report = self.tally.report(self.missions, "off" if self.learner is None else "learning")
        self.report_pub.publish(report)
        if self.learner is not None:
            self.learner.end_mission(self.missions, report, self.tally.rates_by_step())

    def next_mission(self) -> None:
        """A fresh start state after a finished mission: fly it with the latest policy."""
        self.finished, self.pending = False, None
        self.tally = MissionTally(self, self.model, self.intruders, self.bad_answers)
        self.get_logger().info(f"next mission: {self.learner.new_mission()}")


def main(args: list[str] | None = None) -> int:
    """Console script ``policy_node``."""
    return run(PolicyNode, args)


if __name__ == "__main__":
    sys.exit(main())
