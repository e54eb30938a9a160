# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""When ``policy_node`` may command: one commander, not before the graph is ready, fresh states.

A command published before ``/uav/cmd`` matches the simulator's subscription is lost (the
topic is volatile) and the mission would stall; a ``step_sum_rate`` answer sent before the
policy's subscription matches would be missing from its tally. A policy that joins a
running mission gets the simulator's latched history as one burst and must answer only
the newest state, so the gate also waits until ``/uav/state`` has been quiet for
:data:`HISTORY_SETTLE_S`. Two commanders would both answer every state (twice the
commands, the shield of each defeated by the other's moves), so while another node
publishes on ``/uav/cmd`` the policy sends nothing. Without a state for a while it says
so once, and again when states come back.
"""

from __future__ import annotations

import time

from uav_ls_rl.nodes.common import node_named

#: Before the first command, ``/uav/state`` must have been quiet this long (s), so that the
#: whole latched history has arrived (a simulator waiting for a command sends nothing).
HISTORY_SETTLE_S = 0.2


class CommandGate:
    """The start gate, the one-commander rule and the state watchdog of ``/uav/cmd``."""

    def __init__(self, node, cmd_pub, answer_sub, min_subscribers: int,
                 channel_wait_s: float):
        self.node, self.cmd_pub, self.answer_sub = node, cmd_pub, answer_sub
        self.min_subscribers, self.channel_wait_s = min_subscribers, channel_wait_s
        self.open = False
        self.blocked = False   # another commander is on /uav/cmd
        self.stale = False     # no /uav/state for the watchdog's timeout
        self.last_state = time.monotonic()      # the newest well-formed state's arrival
        self.first_state: float | None = None  # arrival of the first state held by the gate

    def state_arrived(self) -> None:
        """Feed the watchdog with a well-formed state."""
        self.last_state = time.monotonic()
        if self.stale:
            self.stale = False
            self.node.get_logger().info("/uav/state is back: commanding again")

    def hold(self) -> None:
        """A state waits for the gate to open (the channel wait counts from the first)."""
        if self.first_state is None:
            self.first_state = time.monotonic()

    def watch(self, timeout_s: float) -> None:
        """Warn once when no state arrived for ``timeout_s``."""
        if not self.stale and time.monotonic() - self.last_state > timeout_s:
            self.stale = True
            self.node.get_logger().warn(f"no /uav/state for {timeout_s:g} s: stopped "
                                        f"commanding until a state arrives")

    def other_commanders(self) -> bool:
        """Whether another node publishes on ``/uav/cmd``; log each change loudly."""
        topic = self.cmd_pub.topic_name
        others = self.node.count_publishers(topic) - 1
        if others > 0 and not self.blocked:
            self.blocked = True
            names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                            for i in self.node.get_publishers_info_by_topic(topic)
                            if node_named(i)}) or ["a node not yet named"]
            self.node.get_logger().error(
                f"another commander publishes on {topic} ({others} other publisher(s) among "
                f"{', '.join(names)}): not commanding; exactly one policy may drive a mission")
        elif others <= 0 and self.blocked:
            self.blocked = False
            self.node.get_logger().warn(f"{topic}: the other commander is gone: commanding "
                                        f"again")
        return self.blocked

    def ready(self) -> bool:
        """Whether the first command may go now; opens the gate for good once it may."""
        if time.monotonic() - self.last_state < HISTORY_SETTLE_S or self.other_commanders():
            return False
        if self.cmd_pub.get_subscription_count() < self.min_subscribers:
            return False
        matched = self.answer_sub.get_publisher_count()
        listed = self.node.count_publishers(self.answer_sub.topic_name)
        if matched == 0 or matched < listed:
            if time.monotonic() - self.first_state < self.channel_wait_s:
                return False   # every answerer the graph lists must be heard from step 1
            if matched == 0:
                self.node.get_logger().warn("no channel answers on step_sum_rate: collected "
                                            "data is not tallied")
            elif matched < listed:
                self.node.get_logger().warn(
                    f"step_sum_rate: {matched} of the {listed} publishers listed are matched "
                    f"after channel_wait_s: the others' answers may be missing from the tally")
        self.open = True
        return True
