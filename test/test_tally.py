# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The data tally keyed by step: exact, or saying it is incomplete or a conflict."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from uav_ls_rl.nodes.messages import (Answer, answer_from_msg, answer_to_msg, state_from_msg,
                                      state_to_msg, UavState)
from uav_ls_rl.nodes.tally import AHEAD_STEPS, DataTally, MAX_CHANNELS, tally_report

#: Depth of the simulator's latched ``/uav/state`` history (``LATCHED`` in nodes.common).
HISTORY = 10


def _tally(max_steps: int = 1000) -> DataTally:
    return DataTally(step_s=2.0, max_steps=max_steps)


def _fly(rates, restarts, delays, lost=(), duplicated=()):
    """Replay one mission into a tally as the policy receives it.

    ``rates[i]`` is the rate of state ``i`` (0 the initial one). The channel answers each
    state; at each ``(state, gap)`` of ``restarts`` it dies before answering ``state`` and a
    new run (a new channel number) starts ``gap`` states later, answering the latched
    history first. Answer ``i`` arrives ``delays[i % len(delays)]`` states after its state
    (-1: just before it), never before an answer sent earlier; the answers numbered ``lost``
    never arrive, those numbered ``duplicated`` arrive twice.
    """
    answers, channel, dead, state = [], 100, dict(restarts), 0
    while state < len(rates):
        if state in dead:
            back = min(state + dead.pop(state), len(rates) - 1)
            channel += 1
            answers += [(back, old, channel) for old in range(max(0, back - HISTORY + 1), back)]
            state = back
            continue
        answers.append((state, state, channel))
        state += 1
    arrivals, at = [], -1
    for i, (sent_at, step, run) in enumerate(answers):
        at = max(at, sent_at + delays[i % len(delays)])   # in the order they were sent
        if i not in lost:
            arrivals += [(at, i, Answer(step, rates[step], run))] * (
                2 if i in duplicated else 1)
    arrivals.sort(key=lambda a: a[:2])
    tally, pending = _tally(), iter(arrivals)
    upcoming = next(pending, None)
    for state in range(len(rates)):
        while upcoming is not None and upcoming[0] < state:
            tally.add_rate(upcoming[2])
            upcoming = next(pending, None)
        tally.add_state(state)
    while upcoming is not None:
        tally.add_rate(upcoming[2])
        upcoming = next(pending, None)
    return tally


@settings(max_examples=300, deadline=None)
@given(rates=st.lists(st.floats(0.0, 100.0), min_size=2, max_size=60),
       restarts=st.lists(st.tuples(st.integers(1, 59), st.integers(0, 15)), max_size=3,
                         unique_by=lambda r: r[0]),
       delays=st.lists(st.integers(-1, 2), min_size=1, max_size=5),
       lost=st.sets(st.integers(0, 80), max_size=3),
       duplicated=st.sets(st.integers(0, 80), max_size=5))
def test_tally_is_exact_or_incomplete_and_never_above_the_truth(rates, restarts, delays, lost,
                                                                duplicated):
    tally = _fly(rates, restarts, delays, lost, duplicated)
    truth = 2.0 * sum(rates[1:])
    assert not tally.conflict and tally.dropped == 0   # restarts never interleave
    assert tally.collected <= truth * (1 + 1e-12) + 1e-9
    assert tally.paired_steps <= len(rates) - 1 == tally.steps
    if tally.complete:
        assert math.isclose(tally.collected, truth, rel_tol=1e-12, abs_tol=1e-9)
    if not lost and not restarts:
        assert tally.complete


def test_a_restart_that_replays_the_history_counts_each_step_once():
    rates = [float(i + 1) for i in range(40)]
    tally = _fly(rates, [(20, 3)], [0])
    assert len(tally.answers) == 2 and not tally.conflict and tally.complete
    assert tally.collected == 2.0 * sum(rates[1:])


def test_a_restart_after_a_long_gap_is_incomplete_and_counts_only_what_is_sure():
    rates = [1.0] * 60
    tally = _fly(rates, [(10, 30)], [0])
    assert not tally.complete and tally.paired_steps < 59
    assert tally.collected == 2.0 * tally.paired_steps


def _mission(tally, rates, channel, intruder=None, join_at=0):
    """States and the channel's answers; from ``join_at`` ``intruder(step)`` answers too."""
    for step, rate in enumerate(rates):
        tally.add_state(step)
        tally.add_rate(Answer(step, rate, channel))
        if intruder is not None and step >= join_at:
            tally.add_rate(intruder(step))


def test_a_second_channel_answering_at_once_is_a_conflict_never_above_either():
    rates = [float(i % 7) for i in range(50)]
    for join_at in (0, 10, 30):   # 73 times the rates, as a channel of a louder scenario
        for factor in (73.0, 1.0, 0.5):   # louder, identical, quieter
            tally = _tally()
            _mission(tally, rates, 1, lambda s: Answer(s, factor * rates[s], 2), join_at)
            assert tally.conflict and tally.complete == (join_at <= 1)
            both = 2.0 * sum(rates[max(join_at, 1):])   # only the steps both answered
            assert tally.collected == min(factor, 1.0) * both
    tally = _tally()   # answers only one of the two runs gave do not count
    _mission(tally, rates[:20], 1, lambda s: Answer(s, rates[s], 2), 0)
    tally.add_state(20)
    tally.add_rate(Answer(20, 1.0, 2))
    assert tally.conflict and not tally.complete and tally.collected == 2.0 * sum(rates[1:20])


def test_a_flood_before_the_mission_is_dropped_and_memory_stays_bounded():
    tally = _tally(max_steps=300)
    tally.add_state(0)
    for i in range(10_000):   # a foreign publisher numbering answers as it likes
        tally.add_rate(Answer(i % 5000, 50.0, 9))
    ahead = AHEAD_STEPS + 1   # steps 0..AHEAD_STEPS may come before state 1
    assert tally.dropped == 10_000 - 2 * ahead
    assert sum(map(len, tally.answers.values())) == ahead
    rates = [3.0] * 20
    _mission(tally, rates, 1)
    assert not tally.conflict and tally.complete and tally.collected == 2.0 * 3.0 * 19
    for channel in range(10, 10 + 2 * MAX_CHANNELS):   # a new channel number every message
        tally.add_rate(Answer(5, 1.0, channel))
    assert len(tally.answers) == MAX_CHANNELS
    tally.add_state(10 ** 9)   # a state beyond any mission counts up to max_steps only
    assert tally.steps == 300
    tally.add_rate(Answer(299, 1.0, 1))
    tally.add_rate(Answer(301, 1.0, 1))
    assert len(tally.answers[1]) == 21


def test_the_wire_carries_the_step_and_refuses_what_is_not_a_state_or_answer():
    state = UavState(100.0, 0.0, 30.5, False, True, False, 12)
    msg = state_to_msg(state)
    assert msg.layout.dim[0].label == "x_m,y_m,battery_wh,landed,ls_available,done,step"
    assert state_from_msg(msg) == state
    answer = Answer(12, 3.25, 2 ** 52 - 1)
    assert answer_from_msg(answer_to_msg(answer)) == answer
    bad_step = state_to_msg(state)
    bad_step.data = list(bad_step.data[:6]) + [1.5]
    relabelled = answer_to_msg(answer)
    relabelled.layout.dim[0].label = "a,b,c"
    for bad, text in ((bad_step, "step must be a whole number"),
                      (relabelled, "layout is labelled"),
                      (answer_to_msg(Answer(1, -1.0, 1)), "negative")):
        try:
            (state_from_msg if bad is bad_step else answer_from_msg)(bad)
        except ValueError as exc:
            assert text in str(exc)
        else:
            raise AssertionError(f"accepted: {text}")


def test_the_report_names_restarts_gaps_conflicts_and_drops():
    tally = _fly([1.0] * 60, [(10, 30)], [0])
    warnings, note = tally_report(tally)
    assert note == " (INCOMPLETE: 59 steps flown)"
    assert any("2 channel runs answered one after the other" in w for w in warnings)
    tally = _tally()
    _mission(tally, [1.0] * 5, 1, lambda s: Answer(s, 1.0, 2))
    tally.add_rate(Answer(400, 1.0, 1))
    warnings, note = tally_report(tally, sum_rate_intruders=1)
    assert note == " (CONFLICT: 2 channel runs answered at once, 1 foreign sum_rate publisher(s))"
    assert any("1 answers dropped" in w for w in warnings)
    assert tally_report(_fly([1.0] * 5, [], [0])) == ([], "")


def test_the_mission_report_carries_the_tally_and_how_learning_ended():
    """``~/mission_report``'s status: figures as strings, WARN on CONFLICT or failed learning."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from uav_ls_rl.nodes.mission_report import learned, mission_report, report_values

    tally = _fly([1.5] * 8, [], [0])
    report, warnings = mission_report("policy_node", 2, tally, [0.001, 0.003], 0, "learning")
    values = report_values(report)
    assert (report.name, report.level, warnings) == ("policy_node: mission 2",
                                                     DiagnosticStatus.OK, [])
    assert report.message.startswith("collected 21.000000 bit/Hz over 7 steps; decision")
    assert report.message.endswith("over 2 decisions")
    assert float(values["collected_bit_per_hz"]) == tally.collected == 21.0
    assert (values["steps"], values["paired_steps"], values["complete"], values["conflict"],
            values["learning"]) == ("7", "7", "true", "false", "learning")
    assert float(values["latency_p50_ms"]) == 2.0
    adapted = learned(report, True, "adapted after mission 2: ...")
    assert (adapted.level, adapted.message) == (DiagnosticStatus.OK, report.message)
    assert report_values(adapted)["learning"] == "adapted"
    failed = learned(report, False, "learning after mission 2 failed ...")
    assert failed.level == DiagnosticStatus.WARN
    assert report_values(failed)["learning_report"] == "learning after mission 2 failed ..."
    both = _tally()
    _mission(both, [1.0] * 5, 1, lambda s: Answer(s, 1.0, 2))
    conflict, warnings = mission_report("policy_node", 1, both, [], 1, "off")
    assert conflict.level == DiagnosticStatus.WARN
    assert report_values(conflict)["conflict"] == "true"
    assert "CONFLICT" in conflict.message and warnings
