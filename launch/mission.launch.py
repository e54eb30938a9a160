# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""One closed-loop mission: ``ros2 launch uav_ls_rl mission.launch.py [arg:=value ...]``.

Starts ``uav_sim_node``, ``channel_node`` and ``policy_node`` with ``config/params.yaml``
and the launch arguments below on top of it, in ``namespace`` (e.g. ``namespace:=uav1``
puts the topics under ``/uav1/``: several missions share one ROS graph).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = {
    # name: (default, type, description)
    "scenario": ("paper_fig3_snr10", str, "scenario YAML path or shipped name"),
    "weights": ("", str, "policy weights; empty: the shipped weights for the scenario"),
    "shield": ("true", bool, "policy only takes actions that keep the final point in reach"),
    "expected": ("false", bool, "channel_node publishes expected instead of sampled rates"),
    "seed": ("0", int, "channel_node fading seed"),
    "step_period_s": ("0.0", float, "uav_sim_node: 0 steps at once, > 0 paces in real time"),
    "frame_id": ("map", str, "frame of the published poses, paths, markers and waypoints"),
}
#: The executables started, with the launch arguments each receives as parameters.
NODES = {
    "uav_sim_node": ("scenario", "step_period_s", "frame_id"),
    "channel_node": ("scenario", "expected", "seed"),
    "policy_node": ("scenario", "weights", "shield", "frame_id"),
}


def generate_launch_description():
    """The three nodes of a simulated mission."""
    params_file = LaunchConfiguration("params_file")
    arg = {name: ParameterValue(LaunchConfiguration(name), value_type=kind)
           for name, (_, kind, _) in ARGUMENTS.items()}
    declared = [
        DeclareLaunchArgument(
            "params_file", description="node parameters",
            default_value=PathJoinSubstitution([FindPackageShare("uav_ls_rl"), "config",
                                                "params.yaml"])),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the nodes and their topics"),
    ]
    declared += [DeclareLaunchArgument(name, default_value=default, description=text)
                 for name, (default, _, text) in ARGUMENTS.items()]

    nodes = [Node(package="uav_ls_rl", executable=executable, name=executable,
                  namespace=LaunchConfiguration("namespace"), output="screen", emulate_tty=True,
                  parameters=[params_file, {name: arg[name] for name in names}])
             for executable, names in NODES.items()]
    return LaunchDescription(declared + nodes)
