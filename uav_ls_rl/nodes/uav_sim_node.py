# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav_sim_node``: the simulated UAV; owns the mission state and steps it on ``uav/cmd``.

It publishes the initial state (latched, ``step`` 0), then steps once per valid command
through :meth:`MissionModel.step` (the rules live there only) and publishes the new state
(the next ``step``), pose, battery and path. Once the battery is exhausted it publishes
``done = 1`` and ignores further commands. ``step_period_s > 0`` applies the latest
command at that pace instead of at once, for a real-time view in RViz. Topic names are
relative (the node's namespace); poses, path and markers are stamped with ``frame_id``.
Once a mission is over, the ``~/start_mission`` service (``std_srvs/Trigger``) starts the
next one from the start with a full battery, so that a learning policy can fly missions
one after the other.
"""

from __future__ import annotations

import sys
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Vector3
from nav_msgs.msg import Path
from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import ColorRGBA, Float64MultiArray, UInt8
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from uav_ls_rl.limits import MAX_FLEET_UAVS
from uav_ls_rl.mission import MissionModel, NUM_ACTIONS
from uav_ls_rl.nodes.common import (DEFAULT_SCENARIO, declare, LATCHED, RELIABLE,
                                    RepeatedWarning, run)
from uav_ls_rl.nodes.messages import mission_state, state_to_msg
from uav_ls_rl.nodes.fleet_wire import fleet_member
from uav_ls_rl.units import j_to_wh

PATH_PERIOD_S = 0.1


class UavSimNode(Node):
    """Mission state, one :meth:`MissionModel.step` per command, and its publications."""

    def __init__(self):
        super().__init__("uav_sim_node")
        scenario = fleet_member(declare(
            self, "scenario", DEFAULT_SCENARIO, "scenario YAML path or shipped name"),
            declare(self, "uav", 0, "0: the scenario is one UAV's; k: fly the k-th UAV of "
                    "its fleet", 0, MAX_FLEET_UAVS))
        self.step_period_s = declare(
            self, "step_period_s", 0.0,
            "0: step as soon as a command arrives; > 0: apply commands at this period", 0.0, 60.0)
        self.voltage_v = declare(
            self, "battery_voltage_v", 14.8,
            "nominal pack voltage, only to report /uav/battery charge in Ah", 1.0, 100.0)
        self.frame_id = declare(self, "frame_id", "map",
                                "frame of the published poses, paths and markers")
        self.model = MissionModel(scenario)
        self.point, self.spent, self.landed = self.model.start, 0, False
        self.steps = 0   # steps flown in this mission: the ``step`` of the state published
        self.pending: int | None = None
        self.first_step_s = 0.0
        self.bad_command = RepeatedWarning(self)

        self.state_pub = self.create_publisher(Float64MultiArray, "uav/state", LATCHED)
        self.pose_pub = self.create_publisher(PoseStamped, "uav/pose", RELIABLE)
        self.battery_pub = self.create_publisher(BatteryState, "uav/battery", RELIABLE)
        self.path_pub = self.create_publisher(Path, "uav/path", LATCHED)
        marker_pub = self.create_publisher(MarkerArray, "scenario/markers", LATCHED)
        self.path = Path()
        self.path.header.frame_id = self.frame_id
        self.path_changed = False
        self.create_timer(PATH_PERIOD_S, self.publish_path)
        self.create_subscription(UInt8, "uav/cmd", self.on_cmd, RELIABLE)
        if self.step_period_s > 0:
            self.create_timer(self.step_period_s, self.apply_pending)
        self.create_service(Trigger, "~/start_mission", self.on_start_mission)
        self.missions = 1
        marker_pub.publish(self.markers())
        self.publish_state()
        self.get_logger().info(
            f"scenario {scenario.name}: start ({self.xy[0]:g}, {self.xy[1]:g}), "
            f"battery {scenario.battery_wh:g} Wh, step {self.model.step_s:g} s")

    @property
    def xy(self):
        """Position of the UAV in metres."""
        return self.model.points_m[self.point]

    @property
    def done(self) -> bool:
        """Whether the mission is over (battery below one flying step)."""
        return bool(self.model.energy.exhausted(self.spent))

    def on_cmd(self, msg: UInt8) -> None:
        """Validate a command, then step now or at the next tick."""
        if msg.data >= NUM_ACTIONS:
            self.bad_command(f"dropped /uav/cmd {msg.data}: actions are 0..8")
            return
        if self.done:
            self.get_logger().warn(f"ignored /uav/cmd {msg.data}: the mission is over",
                                   throttle_duration_sec=5.0)
            return
        if self.step_period_s > 0:
            self.pending = int(msg.data)
        else:
            self.step(int(msg.data))

    def on_start_mission(self, request, response):
        """``~/start_mission``: back to the start with a full battery, if the mission is over."""
        if not self.done:
            response.success = False
            response.message = f"mission {self.missions} is still being flown"
            return response
        self.point, self.spent, self.landed = self.model.start, 0, False
        self.steps = 0
        self.pending = None
        self.missions += 1
        self.path = Path()
        self.path.header.frame_id = self.frame_id
        self.publish_state()
        response.success = True
        response.message = f"mission {self.missions} started"
        self.get_logger().info(response.message)
        return response

    def apply_pending(self) -> None:
        """Timer tick of the real-time mode: apply the latest command, if any."""
        if self.pending is not None and not self.done:
            action, self.pending = self.pending, None
            self.step(action)

    def step(self, action: int) -> None:
        """One step through the core rules, then publish."""
        point, spent, landed, off_grid = self.model.step(self.point, self.spent, action)
        self.point, self.spent, self.landed = int(point), int(spent), bool(landed)
        self.steps += 1
        if off_grid:
            self.get_logger().warn(f"action {action} leaves the grid: stayed, flying cost")
        self.publish_state()
        steps = len(self.path.poses) - 1
        if steps == 1:
            self.first_step_s = time.perf_counter()
        if self.done:
            elapsed = time.perf_counter() - self.first_step_s
            rate = f", {(steps - 1) / elapsed:.0f} steps/s" if steps > 1 and elapsed > 0 else ""
            self.get_logger().info(
                f"mission over after {steps} steps at ({self.xy[0]:g}, {self.xy[1]:g}): "
                f"{'returned' if self.point == self.model.final else 'DID NOT RETURN'}{rate}")

    def publish_state(self) -> None:
        """``/uav/state`` first (it drives the loop), then pose, battery and path."""
        state = mission_state(self.model, self.point, self.spent, self.landed, self.steps)
        self.state_pub.publish(state_to_msg(state))
        stamp = self.get_clock().now().to_msg()
        pose = PoseStamped()
        pose.header.frame_id, pose.header.stamp = self.frame_id, stamp
        pose.pose.position.x, pose.pose.position.y = state.x_m, state.y_m
        pose.pose.position.z = 0.0 if self.landed else float(self.model.scenario.altitude_m)
        pose.pose.orientation.w = 1.0
        self.pose_pub.publish(pose)
        self.battery_pub.publish(self.battery(state.battery_wh, state.done, stamp))
        self.path.header.stamp = stamp
        self.path.poses.append(pose)
        self.path_changed = True
        if state.done or len(self.path.poses) == 1:
            self.publish_path()

    def publish_path(self) -> None:
        """Publish ``/uav/path`` if it changed: at most every ``PATH_PERIOD_S``.

        The path grows by a pose per step; sending it whole on every step would make the
        loop quadratic in the mission's length.
        """
        if self.path_changed:
            self.path_changed = False
            self.path_pub.publish(self.path)

    def battery(self, battery_wh: float, done: bool, stamp: Time) -> BatteryState:
        """``/uav/battery``: percentage in [0, 1], charge and capacity in Ah at nominal volts."""
        msg = BatteryState()
        msg.header.frame_id, msg.header.stamp = self.frame_id, stamp
        full_wh = j_to_wh(self.model.energy.battery_j)
        msg.voltage = self.voltage_v
        msg.temperature = msg.current = float("nan")
        msg.charge = battery_wh / self.voltage_v
        msg.capacity = msg.design_capacity = full_wh / self.voltage_v
        msg.percentage = battery_wh / full_wh
        msg.power_supply_status = (BatteryState.POWER_SUPPLY_STATUS_NOT_CHARGING if done
                                   else BatteryState.POWER_SUPPLY_STATUS_DISCHARGING)
        msg.power_supply_health = BatteryState.POWER_SUPPLY_HEALTH_GOOD
        msg.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
        msg.present = True
        return msg

    def markers(self) -> MarkerArray:
        """Users, landing spots, obstacles, start and final point for RViz."""
        scenario = self.model.scenario
        out = MarkerArray()

        def marker(ns, kind, x, y, z, scale, rgba):
            m = Marker()
            m.header.frame_id = self.frame_id
            m.ns, m.id, m.type, m.action = ns, len(out.markers), kind, Marker.ADD
            m.pose = Pose(position=Point(x=float(x), y=float(y), z=float(z)))
            m.pose.orientation.w = 1.0
            m.scale = Vector3(x=float(scale[0]), y=float(scale[1]), z=float(scale[2]))
            m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
            out.markers.append(m)

        cell = scenario.cell_m
        for x, y in scenario.users_m:
            marker("users", Marker.SPHERE, x, y, cell / 8, [cell / 4] * 3, (1.0, 0.1, 0.1, 1.0))
        for x, y in scenario.landing_spots_m:
            marker("landing_spots", Marker.CUBE, x, y, 0.5, (cell / 2, cell / 2, 1.0),
                   (0.2, 1.0, 0.2, 0.8))
        for box in scenario.obstacles:
            marker("obstacles", Marker.CUBE, sum(box.x_m) / 2, sum(box.y_m) / 2,
                   box.height_m / 2, (box.x_m[1] - box.x_m[0], box.y_m[1] - box.y_m[0],
                                      box.height_m), (0.4, 0.4, 0.4, 0.9))
        for ns, (x, y), rgba in (("start", scenario.start_m, (0.0, 0.7, 1.0, 1.0)),
                                 ("final", scenario.final_m, (1.0, 0.85, 0.0, 1.0))):
            marker(ns, Marker.CYLINDER, x, y, scenario.altitude_m / 2,
                   (cell / 5, cell / 5, scenario.altitude_m), rgba)
        return out


def main(args: list[str] | None = None) -> int:
    """Console script ``uav_sim_node``."""
    return run(UavSimNode, args)


if __name__ == "__main__":
    sys.exit(main())
