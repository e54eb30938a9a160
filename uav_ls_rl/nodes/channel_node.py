# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``channel_node``: the users' rates at the UAV's position, one answer per ``uav/state``.

For every state received it publishes the K rates on ``user_rates``, their sum on
``sum_rate`` and the answer on ``step_sum_rate``: ``[step, sum_rate, channel]``, naming
the state's ``step`` and this run (relative names: the node's namespace). The rates come
from freshly drawn fading (``RateMaps.sample_rates``, seeded) or, with ``expected:=true``,
are the exact expected rates that evaluation uses. A malformed or off-grid state is
logged (throttled, with a count) and dropped, so it gets no answer. Only one channel may
answer a mission: it warns while another run answers on ``step_sum_rate`` or something
else publishes on ``sum_rate``.
"""

from __future__ import annotations

import secrets
import sys

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from uav_ls_rl.mission import MissionModel
from uav_ls_rl.nodes.channel_guard import ChannelGuard
from uav_ls_rl.nodes.common import (DEFAULT_SCENARIO, declare, LATCHED_QUEUE, RELIABLE,
                                    RepeatedWarning, run)
from uav_ls_rl.nodes.messages import (Answer, answer_to_msg, EXACT_INTEGERS, grid_point,
                                      state_from_msg)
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
        self.channel = 1 + secrets.randbelow(EXACT_INTEGERS - 1)   # this run, on the wire
        self.dropped = RepeatedWarning(self)
        self.rates_pub = self.create_publisher(Float64MultiArray, "user_rates", RELIABLE)
        self.sum_pub = self.create_publisher(Float64, "sum_rate", RELIABLE)
        self.answer_pub = self.create_publisher(Float64MultiArray, "step_sum_rate", RELIABLE)
        self.create_subscription(Float64MultiArray, "uav/state", self.on_state, LATCHED_QUEUE)
        self.guard = ChannelGuard(self, self.channel, [("step_sum_rate", "sum_rate")])
        self.get_logger().info(
            f"scenario {scenario.name}: {len(scenario.users_m)} users, "
            f"{'expected rates' if self.expected else f'{scenario.fading} fading, seed {seed}'}"
            f", answering as channel {self.channel}")

    def on_state(self, msg: Float64MultiArray) -> None:
        """Answer one state with its rates; drop what is malformed."""
        try:
            state = state_from_msg(msg)
            point = grid_point(self.model, state.x_m, state.y_m)
        except ValueError as exc:
            self.dropped(f"dropped /uav/state: {exc}")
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
        self.answer_pub.publish(answer_to_msg(Answer(state.step, total, self.channel)))


def main(args: list[str] | None = None) -> int:
    """Console script ``channel_node``."""
    return run(ChannelNode, args)


if __name__ == "__main__":
    sys.exit(main())
