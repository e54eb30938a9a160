# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A channel's watch on its own answer topics: only one channel may answer a mission.

Both channels (``channel_node`` for one UAV, ``fleet_channel_node`` for a fleet) publish
answers ``[step, sum_rate, channel]`` on ``step_sum_rate`` topics and plain rates on
``sum_rate`` topics. :class:`ChannelGuard` subscribes to each answer topic and warns while
another run answers there (another channel number, or a malformed answer), and checks
every half second that each ``sum_rate`` topic has no publisher that is not a channel
(:class:`~uav_ls_rl.nodes.common.SumRateIntruders`). Each warning is a
:class:`~uav_ls_rl.nodes.common.RepeatedWarning`, counted and throttled.
"""

from __future__ import annotations

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from uav_ls_rl.nodes.common import RELIABLE_QUEUE, RepeatedWarning, SumRateIntruders
from uav_ls_rl.nodes.messages import answer_from_msg

#: Seconds between the checks of the ``sum_rate`` topics' publishers.
CHECK_PERIOD_S = 0.5


class ChannelGuard:
    """Warnings while another publisher answers on, or feeds, a channel's topics.

    ``topics`` are pairs ``(step_sum_rate topic, sum_rate topic)``, names as the node
    resolves them (relative: in its namespace).
    """

    def __init__(self, node: Node, channel: int, topics: list[tuple[str, str]]):
        self.node, self.channel = node, channel
        self.others, self.foreign_sum_rate = RepeatedWarning(node), RepeatedWarning(node)
        self.intruders = []
        for answers, sum_rate in topics:
            resolved = node.resolve_topic_name(answers)
            node.create_subscription(Float64MultiArray, answers,
                                     lambda msg, t=resolved: self.on_answer(t, msg),
                                     RELIABLE_QUEUE)
            intruders = SumRateIntruders(node)
            intruders.sum_rate = node.resolve_topic_name(sum_rate)
            intruders.answers = resolved
            self.intruders.append(intruders)
        node.create_timer(CHECK_PERIOD_S, self.check_sum_rate)

    def on_answer(self, topic: str, msg: Float64MultiArray) -> None:
        """Warn while another channel run answers on ``topic``."""
        try:
            answer = answer_from_msg(msg)
        except ValueError:
            answer = None
        if answer is not None and answer.channel == self.channel:
            return
        whose = "malformed" if answer is None else f"channel {answer.channel}"
        self.others(f"another publisher answers on {topic} ({whose}): only one channel may "
                    f"answer a mission; its tally is CONFLICT")

    def check_sum_rate(self) -> None:
        """Warn while a ``sum_rate`` topic has a publisher that is not a channel."""
        for intruders in self.intruders:
            extra = intruders.count()
            if extra:
                self.foreign_sum_rate(
                    f"{extra} other publisher(s) on {intruders.sum_rate}: subscribers of "
                    f"plain sum_rate get their messages mixed with this channel's (the "
                    f"policy tallies step_sum_rate only)")
