# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``fleet_channel_node``: one channel for a whole fleet, answering each joint step.

It reads every UAV's ``/uav<k>/uav/state`` and, once the fleet's state of a step is
complete (:class:`uav_ls_rl.fleet_steps.FleetSteps`), associates the users with the UAVs
by :meth:`uav_ls_rl.fleet.FleetModel.serving` and answers: each UAV that acted in the step
on ``/uav<k>/step_sum_rate`` (``[step, sum_rate, channel]``, the rates of the users it
serves) and ``/uav<k>/sum_rate``, the fleet on ``/fleet/step_sum_rate`` and
``/fleet/sum_rate``. Rates are the expected ones with ``expected:=true``, else the fading
of each user's associated link is drawn (seeded). A malformed or off-grid state is logged
(throttled) and dropped. Only one channel may answer a fleet: it warns while another run
answers on any of its answer topics or something else publishes on one of its
``sum_rate`` topics (:class:`uav_ls_rl.nodes.channel_guard.ChannelGuard`, as
``channel_node``).
"""

from __future__ import annotations

import secrets
import sys

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64, Float64MultiArray

from uav_ls_rl.fleet import FleetModel
from uav_ls_rl.fleet_steps import FleetSteps
from uav_ls_rl.nodes.channel_guard import ChannelGuard
from uav_ls_rl.nodes.common import declare, RELIABLE, RepeatedWarning, run
from uav_ls_rl.nodes.fleet_wire import (declare_fleet, FLEET_ANSWERS, FLEET_SUM_RATE,
                                        follow_states, uav_namespace)
from uav_ls_rl.nodes.messages import Answer, answer_to_msg, EXACT_INTEGERS


class FleetChannelNode(Node):
    """Association and rates of each joint step, answered per UAV and for the fleet."""

    def __init__(self):
        super().__init__("fleet_channel_node")
        fleet = declare_fleet(self, size=True)
        self.expected = declare(self, "expected", False,
                                "publish expected rates E[R_k] instead of sampled fading")
        seed = declare(self, "seed", 0, "seed of the fading generator", 0, 2 ** 31 - 1)
        self.model = FleetModel(fleet)
        self.rng = np.random.default_rng(seed)
        self.channel = 1 + secrets.randbelow(EXACT_INTEGERS - 1)
        self.steps = FleetSteps(self.model.size)
        self.next_step = 1
        self.dropped = RepeatedWarning(self)
        self.answer_pubs, self.sum_pubs = [], []
        for u in range(self.model.size):
            ns = uav_namespace(u)
            self.answer_pubs.append(self.create_publisher(Float64MultiArray,
                                                          f"{ns}/step_sum_rate", RELIABLE))
            self.sum_pubs.append(self.create_publisher(Float64, f"{ns}/sum_rate", RELIABLE))
        follow_states(self, self.model, self.steps, self.answer_steps, self.dropped)
        self.fleet_answer_pub = self.create_publisher(Float64MultiArray, FLEET_ANSWERS,
                                                      RELIABLE)
        self.fleet_sum_pub = self.create_publisher(Float64, FLEET_SUM_RATE, RELIABLE)
        self.guard = ChannelGuard(self, self.channel, [
            *((f"{uav_namespace(u)}/step_sum_rate", f"{uav_namespace(u)}/sum_rate")
              for u in range(self.model.size)), (FLEET_ANSWERS, FLEET_SUM_RATE)])
        self.get_logger().info(
            f"scenario {fleet.name}: {fleet.size} UAVs, {len(fleet.members[0].users_m)} users"
            f", {'expected rates' if self.expected else f'sampled fading, seed {seed}'}, "
            f"answering as channel {self.channel}")

    def answer_steps(self, u: int, state) -> None:
        """Answer every joint step a UAV's state completed."""
        while (fleet := self.steps.at(self.next_step)) is not None and fleet.acted.any():
            self.answer(fleet)
            self.next_step += 1

    def answer(self, fleet) -> None:
        """Publish the rates of one joint step."""
        model, users = self.model, np.arange(self.model.user_rates.shape[-1])
        server = model.serving(fleet.points, fleet.acted)
        if self.expected:
            rates = model.user_rates[np.arange(model.size), fleet.points]        # (U, K)
        else:
            rates = np.stack([m.rates.sample_rates(self.rng, [int(p)])[0] if acted else
                              np.zeros(len(users)) for m, p, acted
                              in zip(model.models, fleet.points, fleet.acted)])
        served = np.where(server >= 0, rates[np.maximum(server, 0), users], 0.0)
        total = 0.0
        for u in np.flatnonzero(fleet.acted):
            rate = float(served[server == u].sum())
            total += rate
            self.answer_pubs[u].publish(answer_to_msg(Answer(fleet.step, rate, self.channel)))
            self.sum_pubs[u].publish(Float64(data=rate))
        self.fleet_answer_pub.publish(answer_to_msg(Answer(fleet.step, total, self.channel)))
        self.fleet_sum_pub.publish(Float64(data=total))


def main(args: list[str] | None = None) -> int:
    """Console script ``fleet_channel_node``."""
    return run(FleetChannelNode, args)


if __name__ == "__main__":
    sys.exit(main())
