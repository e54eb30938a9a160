# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 nodes: thin shells that wire parameters and topics to the core."""
