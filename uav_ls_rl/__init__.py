# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""UAV base station trajectories with landing spots, learned by a Q-network.

The core (everything in this package except ``uav_ls_rl.nodes``) imports no ROS; the
command line loads none either (``uav-ls-rl demo`` imports the process harness,
``uav_ls_rl.nodes.harness``, only when it runs). ``test/test_core_no_ros.py`` checks both.
"""

__version__ = "0.1.0"
