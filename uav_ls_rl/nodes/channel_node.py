# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``channel_node``: the users' rates at the UAV's position, one answer per ``uav/state``.

For every state received it publishes the K rates on ``user_rates`` and their sum on
``sum_rate`` (relative names: the node's namespace): under freshly drawn fading
(``RateMaps.sample_rates``, seeded) or, with ``expected:=true``, the exact expected
rates that evaluation uses. A malformed or off-grid state is logged and dropped, so it
gets no answer.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from uav_ls_rl.mission import MissionModel
from uav_ls_rl.nodes.common import DEFAULT_SCENARIO, declare, LATCHED_QUEUE, RELIABLE, run
from uav_ls_rl.nodes.messages import grid_point, state_from_msg
from uav_ls_rl.scenario import load_scenario


class ChannelNode(Node):
    """Looks up (expected) or samples (fading) the rates at each reported position."""

    def __init__(self):
        super().__init__("channel_node")
        scenario = load_scenario(declare(
            self, "scenario", DEFAULT_SCENARIO, "scenario YAML path or shipped name"))
        self.expected = declare(self, "expected", False,
                                "publish expected rates E[R_k] instead of sampled fading")
        seed = declare(self, "seed", 0, "seed of the fading generator", 0, 2 ** 31 - 1)
        self.model = MissionModel(scenario)
        self.rng = np.random.default_rng(seed)
        self.rates_pub = self.create_publisher(Float64MultiArray, "user_rates", RELIABLE)
        self.sum_pub = self.create_publisher(Float64, "sum_rate", RELIABLE)
        self.create_subscription(Float64MultiArray, "uav/state", self.on_state, LATCHED_QUEUE)
        self.get_logger().info(
            f"scenario {scenario.name}: {len(scenario.users_m)} users, "
            f"{'expected rates' if self.expected else f'{scenario.fading} fading, seed {seed}'}")

    def on_state(self, msg: Float64MultiArray) -> None:
        """Answer one state with its rates; drop what is malformed."""
        try:
            state = state_from_msg(msg)
            point = grid_point(self.model, state.x_m, state.y_m)
        except ValueError as exc:
            self.get_logger().warn(f"dropped /uav/state: {exc}")
            return
        if self.expected:
            rates = self.model.rates.expected_rates[point]
            total = float(self.model.rates.expected_sum_rate[point])
        else:
            rates = self.model.rates.sample_rates(self.rng, [point])[0]
            total = float(rates.sum())
        out = Float64MultiArray()
        out.layout.dim = [MultiArrayDimension(label="user", size=len(rates), stride=len(rates))]
        out.data = rates.tolist()
        self.rates_pub.publish(out)
        self.sum_pub.publish(Float64(data=total))


def main(args: list[str] | None = None) -> int:
    """Console script ``channel_node``."""
    return run(ChannelNode, args)


if __name__ == "__main__":
    sys.exit(main())
