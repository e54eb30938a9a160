# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 shell of the MAVLink bridge: ``/uav/waypoint`` in, the real vehicle's telemetry out.

All flying is in :mod:`uav_ls_rl.mavlink_bridge`; this node only maps parameters and
topics. With ``publish_state:=true`` it also publishes ``/uav/state`` from the vehicle,
so it replaces ``uav_sim_node`` and ``policy_node`` runs unchanged.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray, UInt8

from uav_ls_rl.errors import UserError
from uav_ls_rl.mavlink_bridge import (AUTOPILOTS, BridgeConfig, FlightController, GridMapping,
                                      Telemetry, check_waypoint, grid_state)
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.nodes.common import DEFAULT_SCENARIO, LATCHED, RELIABLE, declare, run
from uav_ls_rl.nodes.messages import UavState, state_to_msg
from uav_ls_rl.scenario import load_scenario

FRAME_ID = "map"   # the grid frame of uav_sim_node: x east, y north, z up


class MavlinkBridgeNode(Node):
    """Forward waypoints to the autopilot; publish pose, battery, diagnostics (and state)."""

    def __init__(self):
        """Read the parameters, wire the topics and start the flight controller."""
        super().__init__("mavlink_bridge_node")
        self._closing = False
        scenario = load_scenario(self._param(
            "scenario", DEFAULT_SCENARIO, "scenario file path or shipped scenario name"))
        self.scenario = scenario
        self.model = MissionModel(scenario)
        config = BridgeConfig(
            fcu_url=self._param("fcu_url", "udpin:0.0.0.0:14550",
                                "autopilot link: tcp:HOST:PORT (ArduPilot SITL "
                                "tcp:127.0.0.1:5760), udpin:/udpout:HOST:PORT, "
                                "or serial /dev/ttyACM0,57600"),
            autopilot=self._param("autopilot", "auto",
                                  f"one of {AUTOPILOTS}; auto reads it from HEARTBEAT"),
            altitude_m=self._param("altitude_m", float(scenario.altitude_m),
                                   "flying altitude above the take-off point (m); "
                                   "defaults to the scenario's", 1.0, 500.0),
            mapping=GridMapping(
                self._param("origin_north_m", 0.0, "local NED north of grid (0, 0) (m)",
                            -100000.0, 100000.0),
                self._param("origin_east_m", 0.0, "local NED east of grid (0, 0) (m)",
                            -100000.0, 100000.0)),
            acceptance_radius_m=self._param(
                "acceptance_radius_m", 2.0, "a waypoint is reached within this 3-D distance (m)",
                0.1, 50.0),
            heartbeat_timeout_s=self._param(
                "heartbeat_timeout_s", 3.0, "link is lost after this long without HEARTBEAT (s)",
                0.2, 60.0),
            setpoint_rate_hz=self._param(
                "setpoint_rate_hz", 10.0, "position targets are re-sent at this rate (Hz)",
                2.0, 50.0),
            land_on_exit=self._param("land_on_exit", True,
                                     "land the vehicle on shutdown when it is flying"),
            min_step_s=self._param(
                "min_step_s", float(scenario.step_s),
                "a step (/uav/state) completes when the waypoint is reached and at least "
                "this long after it came (s); defaults to the scenario's step time",
                0.0, 3600.0),
            arm_retry_s=self._param("arm_retry_s", 3.0,
                                    "wait between arming tries while not ready (s)", 0.05, 60.0),
            arm_timeout_s=self._param("arm_timeout_s", 120.0,
                                      "give up arming (and report) after this long (s)",
                                      1.0, 3600.0),
        )
        self.publish_state = self._param(
            "publish_state", False, "publish /uav/state from the vehicle (replaces uav_sim_node)")
        self.mapping = config.mapping

        self.pose_pub = self.create_publisher(PoseStamped, "/uav/pose", RELIABLE)
        self.battery_pub = self.create_publisher(BatteryState, "/uav/battery", RELIABLE)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE)
        self.state_pub = (self.create_publisher(Float64MultiArray, "/uav/state", LATCHED)
                          if self.publish_state else None)
        self.create_subscription(PoseStamped, "/uav/waypoint", self._on_waypoint, RELIABLE)
        if self.publish_state:
            # Standing in for uav_sim_node: policy_node sends its first command only once
            # /uav/cmd has a subscriber. The waypoint carries the move; the action is logged.
            self.create_subscription(UInt8, "/uav/cmd", self._on_cmd, RELIABLE)

        self.controller = FlightController(config, log=self._log)
        self.controller.on_position = self._on_position
        self.controller.on_battery = self._on_battery
        self.controller.on_status = self._on_status
        self.controller.on_step = self._on_step
        self._warned_battery = False
        self.controller.start()
        self.create_timer(1.0, lambda: self._on_status(self.controller.telemetry()))
        self.get_logger().info(f"bridging {config.fcu_url} for scenario {scenario.name}")

    def _param(self, name, default, description, low=None, high=None):
        """Declare via ``common.declare``; bad types or ranges become one-line UserErrors.

        A whole number given for a float parameter (``altitude_m:=30``) is accepted.
        """
        try:
            try:
                return declare(self, name, default, description, low, high)
            except InvalidParameterTypeException:
                if not isinstance(default, float):
                    raise
                return float(declare(self, name, int(default), description, low, high))
        except InvalidParameterTypeException:
            raise UserError(f"parameter {name}: must be a {type(default).__name__}") from None
        except InvalidParameterValueException:
            raise UserError(f"parameter {name}: must be within [{low}, {high}]") from None

    def _log(self, level: str, text: str) -> None:
        if not self.context.ok():   # shutting down after Ctrl-C: rosout is gone
            print(f"[{level.upper()}] [mavlink_bridge_node]: {text}", file=sys.stderr,
                  flush=True)
            return
        # rclpy insists on one severity per call site, hence one call per level.
        logger = self.get_logger()
        if level == "error":
            logger.error(text)
        elif level == "warn":
            logger.warning(text)
        elif level == "debug":
            logger.debug(text)
        else:
            logger.info(text)

    # ------------------------------------------------------------------ topics in

    def _on_waypoint(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        try:
            x, y, z = check_waypoint(self.scenario.size_m, self.scenario.cell_m, p.x, p.y, p.z)
        except ValueError as exc:
            self.get_logger().warning(f"dropped waypoint ({p.x}, {p.y}, {p.z}): {exc}")
            return
        if not self.controller.set_goal(x, y, z):
            self.get_logger().warning(f"dropped waypoint ({x}, {y}, {z}): no live link to "
                                      "the autopilot")

    def _on_cmd(self, msg: UInt8) -> None:
        self.get_logger().debug(f"policy action {msg.data}")

    # ------------------------------------------------------------------ topics out

    def _publish(self, publisher, msg) -> None:
        if self._closing:
            return
        try:
            publisher.publish(msg)
        except Exception:  # the context is going down under a worker-thread callback
            pass

    def _on_position(self, x: float, y: float, z: float) -> None:
        msg = PoseStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = FRAME_ID
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
        msg.pose.orientation.w = 1.0
        self._publish(self.pose_pub, msg)

    def _on_battery(self, t: Telemetry) -> None:
        msg = BatteryState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = FRAME_ID
        nan = float("nan")
        msg.voltage = t.voltage_v if t.voltage_v is not None else nan
        msg.current = -t.current_a if t.current_a is not None else nan
        msg.percentage = t.battery_fraction if t.battery_fraction is not None else nan
        msg.charge = msg.capacity = msg.design_capacity = msg.temperature = nan
        msg.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
        msg.present = True
        self._publish(self.battery_pub, msg)

    def _on_status(self, t: Telemetry) -> None:
        status = DiagnosticStatus()
        status.name = "mavlink_bridge_node: autopilot link"
        status.hardware_id = self.controller.url.text
        if not t.link_up:
            status.level, status.message = DiagnosticStatus.ERROR, f"link down ({t.phase})"
        elif t.suspended:
            status.level, status.message = DiagnosticStatus.WARN, f"suspended: {t.suspended}"
        elif t.error_active:
            status.level, status.message = DiagnosticStatus.WARN, t.last_error
        else:
            status.level, status.message = DiagnosticStatus.OK, t.phase
        values = {"link": "up" if t.link_up else "down", "autopilot": t.autopilot,
                  "mode": t.mode, "armed": str(t.armed).lower(), "phase": t.phase,
                  "on_ground": str(t.on_ground).lower(), "last_error": t.last_error,
                  "statustext": t.statustext,
                  "battery": "" if t.battery_fraction is None else f"{t.battery_fraction:.2f}"}
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._publish(self.diag_pub, msg)

    def _on_step(self, t: Telemetry) -> None:
        if self.state_pub is None:
            return
        state = grid_state(self.model, t, self.mapping)
        if state is None:
            if not self._warned_battery:
                self._warned_battery = True
                self.get_logger().warning("no position or battery telemetry yet: "
                                          "/uav/state not published")
            return
        self._publish(self.state_pub, state_to_msg(UavState(
            state.x_m, state.y_m, state.battery_wh, state.landed, state.ls_available,
            state.done)))

    def destroy_node(self):
        """Land if flying (unless ``land_on_exit`` is false), then stop."""
        controller = getattr(self, "controller", None)
        if controller is not None:
            controller.shutdown()
        self._closing = True
        return super().destroy_node()


def main(args=None) -> int:
    """Console script ``mavlink_bridge_node``."""
    return run(MavlinkBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
