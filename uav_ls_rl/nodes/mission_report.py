# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``policy_node``'s tally of a mission and its report on the latched ``~/mission_report``.

:class:`MissionTally` is the node's record of one mission: it decodes the channel's answers
into a :class:`DataTally`, warns about dropped answers, channels answering at once and
foreign ``sum_rate`` publishers, times the decisions and the loop, knows when the mission
may be reported (every answer in, or ``tally_wait_s`` after the last) and makes the report.

The report is one ``diagnostic_msgs/DiagnosticStatus`` per mission:
topic ``~/mission_report`` (``/policy_node/mission_report`` in the root namespace,
``/uav1/policy_node/mission_report`` under ``__ns:=/uav1``), reliable and transient local
(depth 10): a subscriber that joins after the mission still gets the last reports.
``name`` is ``policy_node: mission K``; ``level`` OK, or WARN for an INCOMPLETE or
CONFLICT tally or failed learning; ``message`` the text of the ``mission done:`` log line;
``values`` (strings) the figures under :data:`KEYS` (``loop_steps_per_s``: the states'
rate as the node received them, from the first step's to the last). With ``learn`` the
report of mission K is published twice: at its end with ``learning: learning``, and once
learning from it ended with ``adapted`` or ``failed`` and the learner's line in
``learning_report``.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from uav_ls_rl.nodes.messages import answer_from_msg
from uav_ls_rl.nodes.tally import DataTally, longest_mission, tally_report

#: The report's topic relative to the mission's namespace (the node's ``~/mission_report``).
REPORT_TOPIC = "policy_node/mission_report"
#: The report's values: the collected data, the steps flown and covered, the tally's state,
#: the decision latency, the loop rate and where learning from the mission stands.
KEYS = ("mission", "collected_bit_per_hz", "steps", "paired_steps", "complete", "conflict",
        "decisions", "latency_p50_ms", "latency_p99_ms", "loop_steps_per_s", "learning",
        "learning_report")
#: ``learning``: off (no learn), learning (in the background), adapted, failed.
LEARNING = ("off", "learning", "adapted", "failed")


class MissionTally(DataTally):
    """One mission's record as ``policy_node`` keeps it, with the warnings a user must see.

    ``warnings``: the node's two :class:`RepeatedWarning` for malformed and dropped answers.
    """

    def __init__(self, node, model, intruders, warnings):
        # ahead_steps=1: the next state exists only once the policy has commanded
        super().__init__(model.step_s, longest_mission(model), ahead_steps=1)
        self.node, self.intruders, (self.bad_answer, self.untallied) = node, intruders, warnings
        self.last_rate = 0.0   # monotonic time of the newest tallied answer
        self.sum_rate_intruders, self.conflict_warned = 0, False
        self.closed = False    # reported: later answers are not tallied
        self.done_at: float | None = None   # monotonic time the done state arrived
        self.latency_s: list[float] = []     # each timed decision's latency
        self.first_step = self.newest_step = None   # (step, arrival) of states past step 0

    def add_state(self, step: int) -> None:
        """Count a received state and time the loop from the first step's state."""
        super().add_state(step)
        if step >= 1 and (self.newest_step is None or step > self.newest_step[0]):
            self.newest_step = (step, time.monotonic())
            self.first_step = self.first_step or self.newest_step

    def due(self, wait_s: float) -> bool:
        """Whether the done mission may be reported: every answer in, or ``wait_s`` since."""
        return self.done_at is not None and (
            self.complete or time.monotonic() - max(self.done_at, self.last_rate) >= wait_s)

    def on_answer(self, msg):
        """Tally one ``step_sum_rate`` message: its answer, None if malformed, dropped or late."""
        try:
            answer = answer_from_msg(msg)
        except ValueError as exc:
            self.bad_answer(f"dropped step_sum_rate: {exc}")
            return None
        if self.closed:
            return None
        if not self.add_rate(answer):
            self.untallied(f"dropped step_sum_rate: channel {answer.channel} answers step "
                           f"{answer.step}, beyond the states received (or too many channels)")
            return None
        self.last_rate = time.monotonic()
        if self.conflict and not self.conflict_warned:
            self.conflict_warned = True
            self.node.get_logger().warn(
                f"{len(self.answers)} channel runs answer this mission at once on "
                f"{self.intruders.answers}: only one may; a step counts only if every "
                f"run answered it, at the lowest of their rates: CONFLICT")
        return answer

    def check_sum_rate(self, settled: bool = False) -> None:
        """Note, and warn once, a ``sum_rate`` publisher that is not a channel."""
        extra = self.intruders.count(settled)
        if extra > self.sum_rate_intruders:
            self.node.get_logger().warn(
                f"{extra} publisher(s) on {self.intruders.sum_rate} that are not channels: "
                f"their rates are not tallied (only step_sum_rate is): CONFLICT")
        self.sum_rate_intruders = max(self.sum_rate_intruders, extra)

    def steps_per_s(self) -> float:
        """The loop's rate: steps over the time from the first step's state to the newest."""
        if self.newest_step is None or self.newest_step == self.first_step:
            return float("nan")
        (first, t0), (newest, t1) = self.first_step, self.newest_step
        return (newest - first) / max(t1 - t0, 1e-9)

    def report(self, mission: int, learning: str) -> DiagnosticStatus:
        """The mission's report; its warnings and ``mission done:`` line are logged."""
        self.closed = True
        self.check_sum_rate(settled=True)
        report, warnings = mission_report(self.node.get_name(), mission, self, self.latency_s,
                                          self.sum_rate_intruders, learning,
                                          self.steps_per_s())
        for warning in warnings:
            self.node.get_logger().warn(warning)
        self.node.get_logger().info(f"mission done: {report.message}")
        return report


def mission_report(node_name: str, mission: int, tally: DataTally, latency_s: list[float],
                   sum_rate_intruders: int, learning: str,
                   steps_per_s: float = float("nan")) -> tuple[DiagnosticStatus, list[str]]:
    """The report of a finished mission, and the tally's warnings to log."""
    warnings, gap = tally_report(tally, sum_rate_intruders)
    lat_ms = np.array(latency_s or [float("nan")]) * 1e3
    p50, p99 = np.percentile(lat_ms, 50), np.percentile(lat_ms, 99)
    status = DiagnosticStatus(name=f"{node_name}: mission {mission}", hardware_id=node_name)
    status.level = DiagnosticStatus.WARN if gap else DiagnosticStatus.OK
    status.message = (f"collected {tally.collected:.6f} bit/Hz over {tally.paired_steps} steps"
                      f"{gap}; decision latency p50 {p50:.3f} ms p99 {p99:.3f} ms over "
                      f"{len(latency_s)} decisions")
    values = {"mission": mission, "collected_bit_per_hz": repr(tally.collected),
              "steps": tally.steps, "paired_steps": tally.paired_steps,
              "complete": tally.complete, "conflict": tally.conflict or sum_rate_intruders > 0,
              "decisions": len(latency_s), "latency_p50_ms": f"{p50:.3f}",
              "latency_p99_ms": f"{p99:.3f}", "loop_steps_per_s": f"{steps_per_s:.1f}",
              "learning": learning, "learning_report": ""}
    status.values = [KeyValue(key=k, value=str(v).lower() if isinstance(v, bool) else str(v))
                     for k, v in values.items()]
    return status, warnings


def learned(report: DiagnosticStatus, adapted: bool, text: str) -> DiagnosticStatus:
    """The report of the same mission once learning from it ended (``text``: the learner's)."""
    values = dict(report_values(report), learning="adapted" if adapted else "failed",
                  learning_report=text)
    level = report.level if adapted else max(report.level, DiagnosticStatus.WARN)
    return DiagnosticStatus(name=report.name, hardware_id=report.hardware_id, level=level,
                            message=report.message,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


def report_values(status: DiagnosticStatus) -> dict[str, str]:
    """A report's values by key."""
    return {kv.key: kv.value for kv in status.values}
