# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A real flight: ``ros2 launch uav_ls_rl flight.launch.py fcu_url:=... [arg:=value ...]``.

Starts ``mavlink_bridge_node`` (publishing ``uav/state`` from the vehicle, in place of
``uav_sim_node``), ``channel_node`` and ``policy_node`` with ``params_file`` (default the
installed ``config/params.yaml``) and, on top of it, the launch arguments below that the
line sets; an argument left unset keeps the file's value (``altitude_m`` and
``min_step_s`` unset in the file: the scenario's). Every other bridge parameter (timeouts,
flight-safety checks, ...) comes from the ``mavlink_bridge_node`` section of the params
file, so a new one needs no change here. An unknown argument or a bad value stops the
launch with one line.
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction

from uav_ls_rl.nodes.launch_arguments import declare, nodes

ARGUMENTS = {
    # name: (type, description)
    "fcu_url": ("str", "autopilot link (ArduPilot SITL: tcp:127.0.0.1:5760; a radio: "
                "/dev/ttyUSB0,57600)"),
    "scenario": ("str", "scenario YAML path or shipped name"),
    "weights": ("str", "policy weights (shipped params.yaml: the scenario's shipped weights)"),
    "altitude_m": ("float", "flying altitude above take-off (m)"),
    "origin_north_m": ("float", "local NED north of grid (0, 0) (m)"),
    "origin_east_m": ("float", "local NED east of grid (0, 0) (m)"),
    "battery_source": ("str", "mission energy: model, autopilot or min"),
    "min_step_s": ("float", "shortest step (s)"),
    "preflight": ("str", "autopilot failsafe check before arming: enforce, warn or off"),
}
#: The executables started, with the launch arguments each receives as parameters.
NODES = {
    "mavlink_bridge_node": ("fcu_url", "scenario", "altitude_m", "origin_north_m",
                            "origin_east_m", "battery_source", "min_step_s", "preflight"),
    "channel_node": ("scenario",),
    "policy_node": ("scenario", "weights"),
}
#: Fixed for a flight: the bridge stands in for the simulator.
FIXED = {"mavlink_bridge_node": {"publish_state": True}}
#: Launch arguments that are not node parameters.
COMMON = ("params_file",)


def _nodes(context):
    return nodes(context, ARGUMENTS, NODES, __file__, fixed=FIXED, common=COMMON)


def generate_launch_description():
    """The bridge, the channel and the policy of a real flight."""
    return LaunchDescription(declare(ARGUMENTS, COMMON) + [OpaqueFunction(function=_nodes)])
