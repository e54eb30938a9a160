# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The topic contract of a mission: relative names, message types, which are latched.

Names are relative, so a node started with ``--ros-args -r __ns:=/uav1`` publishes
``/uav1/uav/state``; in the root namespace they resolve to ``/uav/state``, ... .
``/diagnostics`` stays absolute: one aggregated topic per ROS graph, each status naming
its node. The observer and the recorder read this table; the nodes name their topics
where they create them.
"""

from __future__ import annotations

import importlib

#: relative topic -> (message type, latched: transient local on the publisher side)
TOPICS = {
    "uav/state": ("std_msgs/msg/Float64MultiArray", True),
    "uav/pose": ("geometry_msgs/msg/PoseStamped", False),
    "uav/battery": ("sensor_msgs/msg/BatteryState", False),
    "uav/cmd": ("std_msgs/msg/UInt8", False),
    "uav/waypoint": ("geometry_msgs/msg/PoseStamped", False),
    "user_rates": ("std_msgs/msg/Float64MultiArray", False),
    "sum_rate": ("std_msgs/msg/Float64", False),
    "step_sum_rate": ("std_msgs/msg/Float64MultiArray", False),
    "uav/path": ("nav_msgs/msg/Path", True),
    "scenario/markers": ("visualization_msgs/msg/MarkerArray", True),
}
DIAGNOSTICS = ("/diagnostics", ("diagnostic_msgs/msg/DiagnosticArray", False))


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Name``."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)
