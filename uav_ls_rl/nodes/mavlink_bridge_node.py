# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 shell of the MAVLink bridge: ``uav/waypoint`` in, the real vehicle's telemetry out.

All flying is in :mod:`uav_ls_rl.mavlink`; this node declares the parameters of
:class:`~uav_ls_rl.mavlink.BridgeConfig` and maps topics. With ``publish_state:=true`` it
publishes ``uav/state`` from the vehicle with the mission's energy counted as the simulator
counts it (:class:`~uav_ls_rl.mavlink.MissionEnergy`), so it replaces ``uav_sim_node`` and
``policy_node`` runs unchanged. ``~/resume`` (std_srvs/Trigger) lifts a suspension. How
the mission ended goes out once on the latched ``~/mission_report``
(:mod:`uav_ls_rl.nodes.bridge_report`).
"""

from __future__ import annotations

import sys
from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray, UInt8
from std_srvs.srv import Trigger

from uav_ls_rl.errors import UserError
from uav_ls_rl.mavlink import (BridgeConfig, FlightController, MissionEnergy,
                               MissionGeometry, Telemetry, check_waypoint, parameters)
from uav_ls_rl.limits import MAX_FLEET_UAVS
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.nodes.bridge_report import bridge_report
from uav_ls_rl.nodes.common import LATCHED, RELIABLE, declare, run
from uav_ls_rl.nodes.messages import state_to_msg
from uav_ls_rl.nodes.fleet_wire import fleet_member


class MavlinkBridgeNode(Node):
    """Forward waypoints to the autopilot; publish pose, battery, diagnostics (and state)."""

    def __init__(self):
        """Read the parameters, wire the topics and start the flight controller."""
        super().__init__("mavlink_bridge_node")
        self._closing = False
        specs = parameters()
        values = {"scenario": self._param(specs[0], specs[0].default)}
        scenario = fleet_member(values["scenario"], declare(
            self, "uav", 0, "0: the scenario is one UAV's; k: fly the k-th UAV of its fleet",
            0, MAX_FLEET_UAVS))
        for spec in specs[1:]:
            default = (float(getattr(scenario, spec.scenario_key)) if spec.scenario_key
                       else spec.default)
            values[spec.name] = self._param(spec, default)
        config = BridgeConfig(**values)
        self.config = config
        self.scenario = scenario
        self.model = MissionModel(scenario)
        self.energy = MissionEnergy(self.model, config.battery_source, config.drain_tolerance)
        self.frame_id = config.frame_id
        self.name = self.get_fully_qualified_name()
        self.mission_status: tuple[int, str] = (DiagnosticStatus.OK, "not started")
        self.drain_warned = False

        self.pose_pub = self.create_publisher(PoseStamped, "uav/pose", RELIABLE)
        self.battery_pub = self.create_publisher(BatteryState, "uav/battery", RELIABLE)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE)
        self.report_pub = self.create_publisher(DiagnosticStatus, "~/mission_report", LATCHED)
        self.state_pub = (self.create_publisher(Float64MultiArray, "uav/state", LATCHED)
                          if config.publish_state else None)
        self.create_subscription(PoseStamped, "uav/waypoint", self._on_waypoint, RELIABLE)
        if config.publish_state:
            # Standing in for uav_sim_node: policy_node sends its first command only once
            # uav/cmd has a subscriber. The waypoint carries the move; the action is logged.
            self.create_subscription(UInt8, "uav/cmd", self._on_cmd, RELIABLE)
        self.create_service(Trigger, "~/resume", self._on_resume)

        self.controller = FlightController(config, log=self._log,
                                           geometry=MissionGeometry.from_scenario(scenario))
        self.controller.on_position = self._on_position
        self.controller.on_battery = self._on_battery
        self.controller.on_status = self._on_status
        self.controller.on_step = self._on_step
        self.controller.start()
        self.create_timer(1.0, lambda: self._on_status(self.controller.telemetry()))
        self.get_logger().info(f"bridging {config.fcu_url} for scenario {scenario.name}")

    def _param(self, spec, default):
        """Declare one parameter; bad types or ranges become one-line UserErrors.

        A whole number given for a float parameter (``altitude_m:=30``) is accepted.
        """
        args = (spec.description, spec.low, spec.high)
        try:
            try:
                return declare(self, spec.name, default, *args)
            except InvalidParameterTypeException:
                if isinstance(default, str):
                    return self._word_param(spec, default)
                if not isinstance(default, float):
                    raise
                return float(declare(self, spec.name, int(default), *args))
        except InvalidParameterTypeException:
            raise UserError(f"parameter {spec.name}: must be a "
                            f"{type(default).__name__}") from None
        except InvalidParameterValueException:
            raise UserError(f"parameter {spec.name}: must be within "
                            f"[{spec.low}, {spec.high}]") from None

    def _word_param(self, spec, default: str) -> str:
        """A word parameter that YAML read as a boolean (``preflight:=off``): the word."""
        value = self.declare_parameter(spec.name, default, ParameterDescriptor(
            description=spec.description, dynamic_typing=True)).value
        if isinstance(value, bool):
            return "on" if value else "off"
        if not isinstance(value, str):
            raise UserError(f"parameter {spec.name}: must be a str")
        return value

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

    # ------------------------------------------------------------------ inputs

    def _on_waypoint(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        try:
            x, y, z = check_waypoint(self.scenario.size_m, self.scenario.cell_m, p.x, p.y, p.z)
        except ValueError as exc:
            self.get_logger().warning(f"dropped waypoint ({p.x}, {p.y}, {p.z}): {exc}")
            return
        if not self.controller.set_goal(x, y, z):
            self.get_logger().warning(f"dropped waypoint ({x}, {y}, {z}): no live link to "
                                      "the autopilot, or the mission is over")

    def _on_cmd(self, msg: UInt8) -> None:
        self.get_logger().debug(f"policy action {msg.data}")

    def _on_resume(self, request, response):
        response.success, response.message = self.controller.resume()
        return response

    # ------------------------------------------------------------------ outputs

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
        msg.header.frame_id = self.frame_id
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
        msg.pose.orientation.w = 1.0
        self._publish(self.pose_pub, msg)

    def _on_battery(self, t: Telemetry) -> None:
        msg = BatteryState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        nan = float("nan")
        msg.voltage = t.voltage_v if t.voltage_v is not None else nan
        msg.current = -t.current_a if t.current_a is not None else nan
        msg.percentage = t.battery_fraction if t.battery_fraction is not None else nan
        msg.charge = msg.capacity = msg.design_capacity = msg.temperature = nan
        msg.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
        msg.present = True
        self._publish(self.battery_pub, msg)

    def _on_status(self, t: Telemetry) -> None:
        if t.failsafe_landing and not self.mission_status[1].startswith("mission stopped"):
            # The mission record: where a failsafe put the vehicle down.
            self.mission_status = (DiagnosticStatus.ERROR, f"mission stopped after "
                                   f"{self.energy.steps} steps: {t.failsafe_landing}")
            self._log("error", self.mission_status[1])
            point = (None if t.position_ned is None
                     else self.config.mapping.from_ned(*t.position_ned)[:2])
            self._report("stopped by failsafe", point, self.energy.drain(t.battery_fraction))
        link = DiagnosticStatus(name=f"{self.name}: autopilot link", hardware_id=self.name)
        if not t.link_up:
            link.level, link.message = DiagnosticStatus.ERROR, f"link down ({t.phase})"
        elif t.suspended:
            link.level, link.message = DiagnosticStatus.WARN, f"suspended: {t.suspended}"
        elif t.error_active:
            link.level, link.message = DiagnosticStatus.WARN, t.last_error
        else:
            link.level, link.message = DiagnosticStatus.OK, t.phase
        values = {"fcu_url": self.controller.url.text, "link": "up" if t.link_up else "down",
                  "autopilot": t.autopilot, "mode": t.mode, "armed": str(t.armed).lower(),
                  "phase": t.phase, "on_ground": str(t.on_ground).lower(),
                  "suspended": t.suspended, "last_error": t.last_error,
                  "statustext": t.statustext,
                  "battery": "" if t.battery_fraction is None else f"{t.battery_fraction:.2f}"}
        link.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        mission = DiagnosticStatus(name=f"{self.name}: mission", hardware_id=self.name)
        mission.level, mission.message = self.mission_status
        mission.values = [KeyValue(key="steps", value=str(self.energy.steps)),
                          KeyValue(key="battery_wh", value=f"{self.energy.remaining_wh:.4f}"),
                          KeyValue(key="battery_source", value=self.energy.source)]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [link, mission, self._preflight_status(t)]
        self._publish(self.diag_pub, msg)

    def _preflight_status(self, t: Telemetry) -> DiagnosticStatus:
        """``preflight``: ERROR when it keeps the vehicle disarmed, WARN warned or off."""
        status = DiagnosticStatus(name=f"{self.name}: preflight", hardware_id=self.name)
        problems = t.preflight_problems
        if t.preflight == "failed":
            status.level = DiagnosticStatus.ERROR
            status.message = f"failed, vehicle kept disarmed: {'; '.join(problems)}"
        elif t.preflight in ("warned", "off"):
            status.level = DiagnosticStatus.WARN
            status.message = (f"violations (preflight warn): {'; '.join(problems)}"
                              if problems else "off: autopilot failsafes not checked")
        else:
            status.level, status.message = DiagnosticStatus.OK, t.preflight
        status.values = [KeyValue(key="preflight", value=self.config.preflight),
                         KeyValue(key="state", value=t.preflight),
                         KeyValue(key="failsafe", value=t.failsafe)]
        status.values += [KeyValue(key=f"violation {i + 1}", value=line)
                          for i, line in enumerate(problems)]
        return status

    def _set_mission_status(self, level: int, text: str) -> None:
        self.mission_status = (level, text)
        self._log({DiagnosticStatus.OK: "info", DiagnosticStatus.WARN: "warn"}.get(
            level, "error"), text)
        self._on_status(self.controller.telemetry())

    def _on_step(self, t: Telemetry) -> None:
        if t.step == "initial":
            self.energy.start(t.battery_fraction)
            self.mission_status = (DiagnosticStatus.OK, "flying")
        else:
            self.energy.complete(t, self.config.mapping)
        drain = self.energy.drain(t.battery_fraction)
        if drain is not None and drain.differs != self.drain_warned:
            self.drain_warned = drain.differs
            if drain.differs:
                self._set_mission_status(DiagnosticStatus.WARN, "autopilot battery and the "
                                         f"model disagree: {drain.describe()}")
            else:
                self._set_mission_status(DiagnosticStatus.OK, f"drain agrees again: "
                                         f"{drain.describe()}")
        state = self.energy.state(t, self.config.mapping)
        if state is None:
            self._log("warn", "no position telemetry yet: uav/state not published")
            return
        if self.state_pub is not None:   # step: the completed steps, 0 for the initial state
            self._publish(self.state_pub, state_to_msg(replace(state, step=self.energy.steps)))
        if state.done:
            self._finish((state.x_m, state.y_m), drain)

    def _finish(self, point, drain) -> None:
        final = tuple(float(v) for v in self.scenario.final_m)
        where = f"({point[0]:g}, {point[1]:g})"
        energy = f"; {drain.describe()}" if drain is not None else ""
        if point == final:
            self._set_mission_status(DiagnosticStatus.OK, f"mission done after "
                                     f"{self.energy.steps} steps at the final point "
                                     f"{where}{energy}")
        else:
            self._set_mission_status(DiagnosticStatus.ERROR, f"mission FAILED: done after "
                                     f"{self.energy.steps} steps at {where}, away from "
                                     f"final_m ({final[0]:g}, {final[1]:g}){energy}")
        self._report("done" if point == final else "done away from final", point, drain)
        if self.config.land_when_done:
            self._log("info", "mission over: landing where the vehicle is")
        self.controller.end_mission(land=self.config.land_when_done)

    def _report(self, outcome: str, point, drain) -> None:
        """How the mission ended, once, on the latched ``~/mission_report``."""
        final = tuple(float(v) for v in self.scenario.final_m)
        self._publish(self.report_pub, bridge_report(
            self.name, outcome, self.mission_status[1], self.energy.steps, point, final,
            self.energy.remaining_wh, self.energy.source, drain))

    def destroy_node(self):
        """Land if flying (unless ``land_on_exit`` is false), then stop."""
        controller = getattr(self, "controller", None)
        if controller is not None:
            controller.shutdown()
            latency = sorted(controller.setpoint_latency_s)
            if latency:
                self._log("info", f"waypoint -> setpoint latency: p50 "
                          f"{1e3 * latency[len(latency) // 2]:.2f} ms, max "
                          f"{1e3 * latency[-1]:.2f} ms over {len(latency)} targets")
        self._closing = True
        return super().destroy_node()


def main(args=None) -> int:
    """Console script ``mavlink_bridge_node``."""
    return run(MavlinkBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
