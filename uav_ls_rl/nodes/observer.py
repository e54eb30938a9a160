# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""An outside subscriber to a mission's topics, in one namespace: the demo's and tests' eyes.

It keeps every message by topic, decodes the states and commands with their arrival
times, tallies collected data from ``step_sum_rate`` as ``policy_node`` does
(:class:`DataTally`) and keeps ``policy_node``'s latest report of each mission
(``~/mission_report``, :mod:`uav_ls_rl.nodes.mission_report`).
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from uav_ls_rl.nodes.common import LATCHED_QUEUE, RELIABLE_QUEUE
from uav_ls_rl.nodes.messages import answer_from_msg, grid_point, state_from_msg
from uav_ls_rl.nodes.mission_report import REPORT_TOPIC, report_values
from uav_ls_rl.nodes.tally import DataTally
from uav_ls_rl.nodes.topics import message_class, TOPICS


class TopicLog(dict):
    """Messages by relative topic; the root-namespace names (``"/uav/state"``) work too."""

    def __missing__(self, key):
        if isinstance(key, str) and key.startswith("/") and key[1:] in self:
            return self[key[1:]]
        raise KeyError(key)


def _relative(topic: str) -> str:
    return topic[1:] if topic.startswith("/") and topic[1:] in TOPICS else topic


class MissionObserver(Node):
    """Subscribes to ``only`` these topics of the contract (default: all) in ``namespace``."""

    def __init__(self, context, model, name: str = "mission_observer", only=None,
                 namespace: str = ""):
        super().__init__(name, context=context, namespace=namespace or None)
        self.model = model
        self.tally = DataTally.of(model)
        self.states = []          # (arrival perf_counter, UavState)
        self.commands = []        # (arrival perf_counter, action)
        self.received = TopicLog()
        self.subscriptions_by_topic = {}
        wanted = None if only is None else {_relative(t) for t in only}
        for topic, (type_name, latched) in TOPICS.items():
            self.received[topic] = []
            if wanted is not None and topic not in wanted:
                continue
            self.subscriptions_by_topic[topic] = self.create_subscription(
                message_class(type_name), topic, self._recorder(topic),
                LATCHED_QUEUE if latched else RELIABLE_QUEUE)
        self.reports: dict[int, DiagnosticStatus] = {}   # mission -> the policy's latest report
        self.create_subscription(DiagnosticStatus, REPORT_TOPIC, self._on_report, LATCHED_QUEUE)

    def _on_report(self, msg: DiagnosticStatus) -> None:
        mission = report_values(msg).get("mission", "")
        if mission.isdigit():
            self.reports[int(mission)] = msg

    def _recorder(self, topic):
        def record(msg):
            now = time.perf_counter()
            self.received[topic].append(msg)
            if topic == "uav/state":
                try:
                    state = state_from_msg(msg)
                except ValueError:
                    return   # not a mission state: the nodes drop it as well
                self.states.append((now, state))
                self.tally.add_state(state.step)
            elif topic == "uav/cmd":
                self.commands.append((now, int(msg.data)))
            elif topic == "step_sum_rate":
                try:
                    self.tally.add_rate(answer_from_msg(msg))
                except ValueError:
                    pass   # not an answer: the nodes drop it as well
        return record

    def matched(self, topic: str) -> int:
        """How many publishers this observer's subscription to ``topic`` matched."""
        return self.subscriptions_by_topic[_relative(topic)].get_publisher_count()

    @property
    def done(self) -> bool:
        """Whether the latest state is the mission's last."""
        return bool(self.states) and self.states[-1][1].done

    def result(self):
        """The observed mission as a :class:`MissionResult`, and its timing."""
        from uav_ls_rl.mission import MissionResult
        trajectory = [[s.x_m, s.y_m] for _, s in self.states]
        steps = len(self.states) - 1
        final = self.model.points_m[self.model.final].tolist()
        result = MissionResult(
            self.tally.collected, trajectory,
            [a for _, a in self.commands][:steps],
            [s.landed for _, s in self.states[1:]], trajectory[-1] == final)
        expected = sum(float(self.model.collected(grid_point(self.model, s.x_m, s.y_m)))
                       for _, s in self.states[1:])
        # steps/s of the loop alone: from the first step's state to the last
        elapsed = self.states[-1][0] - self.states[1][0] if steps > 1 else 0.0
        return result, expected, elapsed


def make_observer(context, model, name: str = "mission_observer", topics=None,
                  namespace: str = ""):
    """A :class:`MissionObserver` of ``topics`` (default all) in ``namespace``."""
    return MissionObserver(context, model, name, topics, namespace)
