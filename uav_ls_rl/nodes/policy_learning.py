# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The learning side of ``policy_node -p learn:=true``: records, hand-over and reports.

:class:`uav_ls_rl.online.OnlineLearner` learns in its own thread; this keeps what the
node must know around it: the learner's index of each received step (the rates come
keyed by step), and, when learning from a mission ends, that mission's report on
``~/mission_report`` again, with ``learning`` adapted or failed
(:func:`uav_ls_rl.nodes.mission_report.learned`).
"""

from __future__ import annotations

import time
from collections import deque
from typing import Callable

from uav_ls_rl.nodes.mission_report import learned

#: Longest wait (wall clock) for the rate measured in a state before deciding in it.
RATE_WAIT_S = 0.5


class PolicyLearning:
    """An :class:`OnlineLearner` behind the node's decisions, reporting what it learned."""

    def __init__(self, node, scenario, policy, seed: int, save_weights: str | None,
                 publish: Callable):
        from uav_ls_rl.online import OnlineLearner
        self.node, self.publish = node, publish
        self.online = OnlineLearner(scenario, policy, seed, save_weights, self.on_learned)
        self.learned_index: dict[int, int] = {}   # step -> the learner's index of its state
        self.early: dict[int, float] = {}   # rates that came before their state (step -> rate)
        self.rated: set[int] = set()        # steps whose rate has come, this mission
        self.state_step, self.state_at = 0, 0.0   # the last state received, and when
        self.pending_index = 0
        self.reports: dict = {}                   # mission -> its latest report
        self.handed_over: deque[int] = deque()   # missions handed to the learner, in order
        self.adapted = 0

    def record_state(self, step: int, point: int, spent: int) -> None:
        """Record a received state (the one the next decision answers)."""
        self.pending_index = self.online.record_state(point, spent)
        self.learned_index[step] = self.pending_index
        self.state_step, self.state_at = step, time.monotonic()
        if step in self.early:
            self.online.measured(self.pending_index, self.early.pop(step))

    def rate_in(self) -> bool:
        """Whether to decide in the last state received: its rate has come (or waited enough).

        ``adapt`` decides in a state after the rate measured there; deciding before it
        would fly one step further on the old plan in every surprise and learn another
        map from the same world (through a building's shadow next to the spot the truth
        rests on, say). Steps without a measurement (the start) do not wait, nor does a
        state whose rate has not come within :data:`RATE_WAIT_S`.
        """
        return (self.state_step == 0 or self.state_step in self.rated
                or time.monotonic() - self.state_at >= RATE_WAIT_S)

    def act(self, point: int, spent: int) -> int:
        """The action of the latest policy for the pending state, recorded."""
        action = int(self.online.act(point, spent))
        self.online.record_action(self.pending_index, action)
        return action

    def measured(self, step: int, rate: float, learn: bool = True) -> None:
        """One step's measured rate, as it arrives: the learner may re-plan within the mission.

        The channel often answers a state before this node has received it: such a rate
        waits for its state (:meth:`record_state`), else the learner would miss it until
        the mission's end and fly another mission than ``adapt`` on the same rates.
        ``learn`` false (answers in conflict): the rate only releases the decision.
        """
        self.rated.add(step)
        if not learn:
            return
        if step in self.learned_index:
            self.online.measured(self.learned_index[step], rate)
        else:
            self.early[step] = rate

    def end_mission(self, mission: int, report, rates_by_step: dict[int, float]) -> None:
        """Hand a finished mission's rates (by step) over to learn from, in the background."""
        self.reports[mission] = report
        self.handed_over.append(mission)
        self.online.end_mission({self.learned_index[step]: rate for step, rate
                                 in rates_by_step.items() if step in self.learned_index})

    def new_mission(self) -> str:
        """Forget the last mission's record; what the next mission flies, in words."""
        self.learned_index, self.early, self.rated = {}, {}, set()
        self.online.new_mission()
        return ("still learning, flying the previous policy" if self.online.busy
                else "flying the adapted policy")

    def on_learned(self, text: str) -> None:
        """The learner's line (from its thread): log it, report the mission it learned from.

        The learner learns from one mission at a time, in order, and counts the missions it
        adapted after: the line is of the oldest mission handed over, adapted if the count
        went up.
        """
        self.node.get_logger().info(text)
        if self.handed_over:
            mission = self.handed_over.popleft()
            adapted, self.adapted = self.online.missions > self.adapted, self.online.missions
            self.reports[mission] = learned(self.reports[mission], adapted, text)
            self.publish(self.reports[mission])
