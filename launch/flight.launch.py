# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A real flight: ``ros2 launch uav_ls_rl flight.launch.py fcu_url:=... [arg:=value ...]``.

Starts ``mavlink_bridge_node`` (publishing ``uav/state`` from the vehicle, in place of
``uav_sim_node``), ``channel_node`` and ``policy_node`` with ``config/params.yaml`` and the
launch arguments below on top of it. An empty argument leaves the parameter at its
default (``altitude_m`` and ``min_step_s``: the scenario's).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = {
    # name: (default, type, description)
    "fcu_url": ("tcp:127.0.0.1:5760", "str", "autopilot link (ArduPilot SITL: "
                "tcp:127.0.0.1:5760; a radio: /dev/ttyUSB0,57600)"),
    "scenario": ("paper_fig3_snr10", "str", "scenario YAML path or shipped name"),
    "weights": ("", "str", "policy weights; empty: the shipped weights for the scenario"),
    "altitude_m": ("", "float", "flying altitude above take-off (m); empty: the scenario's"),
    "origin_north_m": ("0.0", "float", "local NED north of grid (0, 0) (m)"),
    "origin_east_m": ("0.0", "float", "local NED east of grid (0, 0) (m)"),
    "battery_source": ("min", "str", "mission energy: model, autopilot or min"),
    "min_step_s": ("", "float", "shortest step (s); empty: the scenario's step time"),
    "preflight": ("enforce", "str", "autopilot failsafe check before arming: enforce, warn "
                  "or off"),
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
_TYPES = {"str": str, "float": float}


def _nodes(context):
    params_file = PathJoinSubstitution([FindPackageShare("uav_ls_rl"), "config",
                                        "params.yaml"])
    values = {name: context.launch_configurations[name] for name in ARGUMENTS}
    nodes = []
    for executable, names in NODES.items():
        params = {name: _TYPES[ARGUMENTS[name][1]](values[name]) for name in names
                  if values[name] != "" or name == "weights"}
        params.update(FIXED.get(executable, {}))
        nodes.append(Node(package="uav_ls_rl", executable=executable, name=executable,
                          output="screen", emulate_tty=True,
                          parameters=[params_file, params]))
    return nodes


def generate_launch_description():
    """The bridge, the channel and the policy of a real flight."""
    declared = [DeclareLaunchArgument(name, default_value=default, description=text)
                for name, (default, _, text) in ARGUMENTS.items()]
    return LaunchDescription(declared + [OpaqueFunction(function=_nodes)])
