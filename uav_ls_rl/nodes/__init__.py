# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""ROS 2: the nodes (thin shells that wire parameters and topics to the core), the mission
recorder, and the process harness and observer that the demo, tests and benchmarks use.

The only part of the package that imports ROS.
"""
