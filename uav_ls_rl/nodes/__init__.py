# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""ROS 2: the nodes, the mission recorder, the process harness and the observer.

The nodes are thin shells that wire parameters and topics to the core; the harness and
the observer fly missions for the demo, the tests and the benchmarks. The only part of
the package that imports ROS.
"""
