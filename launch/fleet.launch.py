# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A fleet: ``ros2 launch uav_ls_rl fleet.launch.py uavs:=N scenario:=FLEET.yaml [arg:=value]``.

Starts ``reservation_node`` and ``fleet_channel_node`` in the root namespace and, for each
UAV ``k`` of ``uavs``, ``uav_sim_node`` and ``fleet_policy_node`` in ``/uav<k>``, with
``params_file`` (default the installed ``config/params.yaml``) and, on top of it, the
launch arguments below that the line sets. ``uavs`` must be the scenario's fleet size:
the reservation and channel nodes refuse another in one line. An unknown argument or a
bad value stops the launch with one line.
"""

from launch import LaunchDescription
from launch.actions import OpaqueFunction
from launch_ros.actions import Node

from uav_ls_rl.nodes.launch_arguments import declare, given_values, PACKAGE

ARGUMENTS = {
    # name: (type, description)
    "uavs": ("int", "the fleet's size: UAVs in /uav1 .. /uav<uavs> (required)"),
    "scenario": ("str", "fleet scenario YAML path or shipped name"),
    "planner": ("str", "the joint plan the policies follow: priority or joint"),
    "weights": ("str", "fleet weights file or train output folder: the policies fly it "
                "instead of a plan"),
    "expected": ("bool", "fleet_channel_node publishes expected instead of sampled rates"),
    "seed": ("int", "fleet_channel_node fading seed"),
    "step_period_s": ("float", "uav_sim_node: 0 steps at once, > 0 paces in real time"),
    "frame_id": ("str", "frame of the published poses, paths, markers and waypoints"),
    "min_subscribers": ("int", "fleet_policy_node: first command once uav/cmd has this many "
                        "subscribers (more to let observers see every command)"),
}
#: The executables started, with the launch arguments each receives as parameters.
NODES = {
    "reservation_node": ("scenario", "uavs"),
    "fleet_channel_node": ("scenario", "uavs", "expected", "seed"),
    "uav_sim_node": ("scenario", "step_period_s", "frame_id"),
    "fleet_policy_node": ("scenario", "planner", "weights", "frame_id", "min_subscribers"),
}
#: One of each per UAV, in its namespace; the others serve the fleet from the root.
PER_UAV = ("uav_sim_node", "fleet_policy_node")
#: Launch arguments that are not node parameters.
COMMON = ("params_file",)


def _nodes(context):
    values = given_values(context, ARGUMENTS, __file__, COMMON)
    size = values.get("uavs")
    if size is None or not 1 <= size <= 16:
        raise RuntimeError("fleet.launch.py: uavs:=N (1..16, the scenario's fleet size) is "
                           "required")
    params_file = context.launch_configurations["params_file"]

    def node(executable, namespace=None, **fixed):
        params = {name: values[name] for name in NODES[executable] if name in values}
        return Node(package=PACKAGE, executable=executable, name=executable,
                    namespace=namespace, output="screen", emulate_tty=True,
                    parameters=[params_file, {**params, **fixed}])

    started = [node(name) for name in NODES if name not in PER_UAV]
    for k in range(1, size + 1):
        started += [node(name, f"/uav{k}", uav=k) for name in PER_UAV]
    return started


def generate_launch_description():
    """The fleet's shared nodes, then a simulator and a policy per UAV."""
    return LaunchDescription(declare(ARGUMENTS, COMMON) + [OpaqueFunction(function=_nodes)])
