# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Fly the policy's grid waypoints on an ArduPilot or PX4 autopilot over MAVLink.

No ROS in here: ``mavlink_bridge_node`` is a thin shell around :class:`FlightController`.
One concern per module: :mod:`.url` (the ``fcu_url``), :mod:`.link` (connection and
pump), :mod:`.vehicle` (message intake), :mod:`.telemetry` (the snapshot),
:mod:`.commands` (acks and retries), :mod:`.authority` (the safety decisions),
:mod:`.safety` (judging the vehicle), :mod:`.stream` (the setpoint stream),
:mod:`.autopilots` (modes from pymavlink's tables), :mod:`.phases` (the state machine),
:mod:`.mapping` (grid <-> local NED), :mod:`.energy` (the mission's battery),
:mod:`.config` (parameters), :mod:`.preflight` (the contract on the autopilot's parameters),
:mod:`.geometry` and :mod:`.missions` (fence and rally points, the mission protocol),
:mod:`.vehicle_setup` (the preflight run), :mod:`.reporting` (log and callbacks),
:mod:`.flight` (the flight) and :mod:`.controller` (the facade).
"""

from uav_ls_rl.mavlink.autopilots import AUTOPILOTS
from uav_ls_rl.mavlink.commands import CommandFailed
from uav_ls_rl.mavlink.config import BATTERY_SOURCES, BridgeConfig, parameter_table, parameters
from uav_ls_rl.mavlink.controller import FlightController
from uav_ls_rl.mavlink.energy import MissionEnergy
from uav_ls_rl.mavlink.geometry import MissionGeometry
from uav_ls_rl.mavlink.link import POSITION_ONLY_MASK, LinkLost
from uav_ls_rl.mavlink.mapping import GridMapping, check_waypoint
from uav_ls_rl.mavlink.phases import Phase
from uav_ls_rl.mavlink.preflight import CONTRACT, contract_table
from uav_ls_rl.mavlink.telemetry import Telemetry
from uav_ls_rl.mavlink.url import FcuUrl, parse_fcu_url

__all__ = ["AUTOPILOTS", "BATTERY_SOURCES", "CONTRACT", "BridgeConfig", "CommandFailed",
           "FcuUrl", "FlightController", "GridMapping", "LinkLost", "MissionEnergy",
           "MissionGeometry", "POSITION_ONLY_MASK", "Phase", "Telemetry", "check_waypoint",
           "contract_table", "parameter_table", "parameters", "parse_fcu_url"]
