# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``fleet_policy_node``: one UAV's commander in a fleet, in its namespace ``/uav<k>``.

It reads every UAV's ``/uav<j>/uav/state``; once the fleet's state of its UAV's newest
step is complete (:class:`uav_ls_rl.fleet_steps.FleetSteps`: the fleet steps together),
it asks the fleet's decider (:func:`uav_ls_rl.fleet_deciders.decider_for`: the
``planner``'s plan, or the learned fleet policy of ``weights``) for the joint action,
reserves its own move on ``/fleet/reserve`` and sends it on ``uav/cmd`` (and the point it
leads to on ``uav/waypoint``) only once granted. A refused move is logged as an
error and the other actions are asked for in turn, those its battery shield allows first
(:func:`uav_ls_rl.fleet_deciders.fallback_actions`), so that the UAV never goes where
another is or will be. It tallies its UAV's collected data from ``step_sum_rate``
(:class:`DataTally`); when its UAV is done it logs it and publishes the mission's report
on the latched ``~/mission_report`` (``/uav<k>/fleet_policy_node/mission_report``), as
``policy_node`` does (:func:`uav_ls_rl.nodes.mission_report.mission_report`; the latency is
from the fleet's complete step to the granted command, the reservation included).
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, UInt8

from uav_ls_rl.fleet import FleetModel
from uav_ls_rl.fleet_deciders import decider_for, fallback_actions, PLANNERS
from uav_ls_rl.fleet_reservation import Request
from uav_ls_rl.fleet_steps import FleetSteps
from uav_ls_rl.limits import MAX_FLEET_UAVS
from uav_ls_rl.nodes.common import (declare, LATCHED, RELIABLE, RELIABLE_QUEUE,
                                    RepeatedWarning, run)
from uav_ls_rl.nodes.fleet_wire import (declare_fleet, follow_states, request_to_srv,
                                        RESERVE_SERVICE)
from uav_ls_rl.nodes.messages import answer_from_msg
from uav_ls_rl.nodes.mission_report import mission_report
from uav_ls_rl.nodes.tally import DataTally


class FleetPolicyNode(Node):
    """The fleet decider's part for one UAV, each move reserved before it is sent."""

    def __init__(self):
        super().__init__("fleet_policy_node")
        fleet = declare_fleet(self)
        uav = declare(self, "uav", 1, "which UAV of the fleet this node commands (1-based)",
                      1, MAX_FLEET_UAVS)
        planner = declare(self, "planner", "priority",
                          f"the fleet's joint plan: {' or '.join(PLANNERS)}")
        weights = declare(self, "weights", "", "fleet weights file or train output folder: "
                          "fly the learned fleet policy; empty: follow the planner's plan")
        self.min_subscribers = declare(
            self, "min_subscribers", 1, "send the first command once uav/cmd has this many "
            "subscribers (the simulator; more to let observers see every command)", 1, 100)
        self.tally_wait_s = declare(self, "tally_wait_s", 1.0, "at done, how long to wait "
                                    "for the last answer on step_sum_rate", 0.0, 60.0)
        self.frame_id = declare(self, "frame_id", "map", "frame of the published waypoints")
        self.fleet = FleetModel(fleet)
        if uav > self.fleet.size:
            from uav_ls_rl.errors import UserError
            raise UserError(f"uav {uav}: scenario '{fleet.name}' has {self.fleet.size} UAVs")
        self.u = uav - 1
        self.model = self.fleet.models[self.u]
        self.decider = decider_for(self.fleet, planner, weights or None)
        flown = (f"learned policy {self.decider.policy.path}" if weights
                 else f"{planner} plan")
        self.steps = FleetSteps(self.fleet.size)
        self.tally = DataTally.of(self.model, ahead_steps=1)
        self.decided = -1          # newest step whose move was asked for
        self.trying: list[int] = []   # actions still to ask for, the first one in flight
        self.open = self.stopped = self.finished = False
        self.done_at: float | None = None
        self.last_rate = 0.0
        self.asked_at, self.latency_s = 0.0, []   # when the newest step was complete; latencies
        self.bad_state, self.bad_answer = RepeatedWarning(self), RepeatedWarning(self)
        self.cmd_pub = self.create_publisher(UInt8, "uav/cmd", RELIABLE)
        self.waypoint_pub = self.create_publisher(PoseStamped, "uav/waypoint", RELIABLE)
        self.report_pub = self.create_publisher(DiagnosticStatus, "~/mission_report", LATCHED)
        follow_states(self, self.fleet, self.steps, self.on_state, self.bad_state)
        self.answer_sub = self.create_subscription(Float64MultiArray, "step_sum_rate",
                                                   self.on_answer, RELIABLE_QUEUE)
        self.reserve = self.create_client(SetParametersAtomically, RESERVE_SERVICE)
        self.create_timer(0.02, self.on_timer)
        self.get_logger().info(f"scenario {fleet.name}: UAV {uav} of {self.fleet.size}, "
                               f"{flown}; waiting for the fleet's states")

    def on_state(self, j: int, state) -> None:
        """Count a state of this UAV's own; decide if the fleet's step is complete."""
        if j == self.u:
            self.tally.add_state(state.step)
            if state.done and self.done_at is None:
                self.done_at = time.monotonic()
        self.decide()

    def on_timer(self) -> None:
        """Open the gate once commands and answers cannot be lost; finish at done."""
        if not self.open:
            self.open = (self.cmd_pub.get_subscription_count() >= self.min_subscribers
                         and self.answer_sub.get_publisher_count() > 0
                         and self.reserve.service_is_ready())
            self.decide()
        if self.done_at is not None and not self.finished and (
                self.tally.complete
                or time.monotonic() - max(self.done_at, self.last_rate) >= self.tally_wait_s):
            self.finish()

    def decide(self) -> None:
        """Ask for the decider's move in the fleet's newest complete step."""
        own = self.steps.states[self.u]
        if not self.open or self.stopped or self.trying or not own:
            return
        t = max(own)
        if t <= self.decided or own[t][2]:
            return
        fleet = self.steps.at(t)
        if fleet is None:
            return
        try:
            joint = self.decider.act(fleet.points, fleet.spent, fleet.active)
        except ValueError as exc:
            self.stop(f"the decider has no move in step {t + 1}: {exc}")
            return
        first = int(joint[self.u])
        self.decided, self.asked_at = t, time.monotonic()
        self.trying = fallback_actions(self.fleet, fleet.points, fleet.spent, self.u, first)
        self.ask(fleet)

    def ask(self, fleet) -> None:
        """Reserve the first action still to try."""
        request = Request(self.u, fleet.step + 1, int(fleet.points[self.u]),
                          int(fleet.spent[self.u]), self.trying[0])
        future = self.reserve.call_async(request_to_srv(request))
        future.add_done_callback(lambda f, fleet=fleet: self.on_grant(f, fleet))

    def on_grant(self, future, fleet) -> None:
        """Send a granted move; ask for the next action after a refusal."""
        result = future.result()
        action = self.trying[0]
        if result is not None and result.result.successful:
            self.trying = []
            self.latency_s.append(time.monotonic() - self.asked_at)
            self.send(int(fleet.points[self.u]), action)
            self.decide()
            return
        reason = "no answer" if result is None else result.result.reason
        self.get_logger().error(f"step {fleet.step + 1}: action {action} refused ({reason})")
        self.trying.pop(0)
        if not self.trying:
            self.stop(f"step {fleet.step + 1}: no move was granted")
            return
        self.ask(fleet)

    def send(self, point: int, action: int) -> None:
        """Publish the command and the waypoint it leads to."""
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

    def stop(self, why: str) -> None:
        """Stop commanding: the UAV stays where it is and the fleet's mission cannot go on."""
        self.stopped, self.trying = True, []
        self.get_logger().error(f"{why}: stopped commanding")

    def on_answer(self, msg: Float64MultiArray) -> None:
        """Tally the channel's answer for one of this UAV's steps."""
        try:
            answer = answer_from_msg(msg)
        except ValueError as exc:
            self.bad_answer(f"dropped step_sum_rate: {exc}")
            return
        if not self.finished and self.tally.add_rate(answer):
            self.last_rate = time.monotonic()

    def finish(self) -> None:
        """Log this UAV's collected data and publish the mission's report."""
        self.finished = True
        report, warnings = mission_report(self.get_name(), 1, self.tally, self.latency_s, 0,
                                          "off")
        for warning in warnings:
            self.get_logger().warn(warning)
        self.get_logger().info(f"mission done: {report.message}")
        self.report_pub.publish(report)


def main(args: list[str] | None = None) -> int:
    """Console script ``fleet_policy_node``."""
    return run(FleetPolicyNode, args)


if __name__ == "__main__":
    sys.exit(main())
