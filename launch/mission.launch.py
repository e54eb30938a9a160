# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""One closed-loop mission: ``ros2 launch uav_ls_rl mission.launch.py [arg:=value ...]``.

Starts ``uav_sim_node``, ``channel_node`` and ``policy_node`` with ``params_file``
(default the installed ``config/params.yaml``) and, on top of it, the launch arguments
below that the line sets; an argument left unset keeps the file's value. ``namespace``
(e.g. ``namespace:=uav1``) puts the topics under ``/uav1/``: several missions share one
ROS graph. An unknown argument or a bad value stops the launch with one line.
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction

from uav_ls_rl.nodes.launch_arguments import declare, nodes

ARGUMENTS = {
    # name: (type, description)
    "scenario": ("str", "scenario YAML path or shipped name"),
    "weights": ("str", "policy weights (shipped params.yaml: the scenario's shipped weights)"),
    "shield": ("bool", "policy only takes actions that keep the final point in reach"),
    "expected": ("bool", "channel_node publishes expected instead of sampled rates"),
    "seed": ("int", "channel_node fading seed"),
    "step_period_s": ("float", "uav_sim_node: 0 steps at once, > 0 paces in real time"),
    "frame_id": ("str", "frame of the published poses, paths, markers and waypoints"),
}
#: The executables started, with the launch arguments each receives as parameters.
NODES = {
    "uav_sim_node": ("scenario", "step_period_s", "frame_id"),
    "channel_node": ("scenario", "expected", "seed"),
    "policy_node": ("scenario", "weights", "shield", "frame_id"),
}
#: Launch arguments that are not node parameters.
COMMON = ("params_file", "namespace")


def _nodes(context):
    return nodes(context, ARGUMENTS, NODES, __file__, common=COMMON)


def generate_launch_description():
    """The three nodes of a simulated mission."""
    return LaunchDescription(declare(ARGUMENTS, COMMON) + [OpaqueFunction(function=_nodes)])
