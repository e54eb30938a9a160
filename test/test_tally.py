# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The policy's data tally: right, or saying it is incomplete, whatever the channel does."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from uav_ls_rl.nodes.messages import DataTally

#: Depth of the simulator's latched ``/uav/state`` history (``LATCHED`` in nodes.common).
HISTORY = 10


def _fly(rates, missed_at_start, restarts, interleave, lost=(), history_lost=False):
    """Replay one mission into a tally as the policy receives it.

    ``rates[i]`` is the rate of state ``i`` (state 0 the initial one). The first channel
    answers from state 0 (the policy misses its first ``missed_at_start`` answers); at
    each ``(state, delay)`` of ``restarts`` it dies before answering ``state`` and a new one
    starts ``delay`` states later, answering the latched history first. The answers
    numbered ``lost`` (over the whole mission) never arrive; the node tells which of
    states 0 and 1 the first rate it receives answers, so those two are never lost here
    (reliable delivery loses nothing once matched).
    """
    tally = DataTally(step_s=2.0)
    answers = []              # (after which state it arrives, sequence, rate, source)
    sequence, source, dead = 0, 0, dict(restarts)
    state = 0
    while state < len(rates):
        if state in dead:
            back = min(state + dead.pop(state), len(rates) - 1)
            sequence, source = 1000 * (source + 1), source + 1   # numbers start anywhere
            for old in range(max(0, back - HISTORY + 1), back):   # the latched history
                sequence += 1
                if not history_lost:   # else: sent before the policy matched the new node
                    answers.append((back, sequence, rates[old], source))
            state = back
            continue
        sequence += 1
        answers.append((state + interleave, sequence, rates[state], source))
        state += 1
    last = len(answers) - 1   # the final state's answer arrives: the tally waits for it
    answers = [a for i, a in enumerate(answers)
               if i >= missed_at_start and (i not in lost or i == last)]
    answers.sort(key=lambda a: a[0])   # stable: each stream stays in order
    pending = iter(answers)
    upcoming = next(pending, None)
    for state in range(len(rates)):
        tally.add_state(collecting=state > 0)
        while upcoming is not None and upcoming[0] <= state:
            tally.add_rate(upcoming[2], upcoming[1], upcoming[3])
            upcoming = next(pending, None)
    while upcoming is not None:
        tally.add_rate(upcoming[2], upcoming[1], upcoming[3])
        upcoming = next(pending, None)
    if tally.streams and tally.streams[0][0][2] == 0:   # as policy_node: the channel of
        tally.first_stream_start = missed_at_start      # the first command, state 0 or 1
    return tally


@settings(max_examples=300, deadline=None)
@given(rates=st.lists(st.floats(0.0, 100.0), min_size=2, max_size=60),
       missed=st.integers(0, 1), interleave=st.integers(0, 2),
       restarts=st.lists(st.tuples(st.integers(1, 59), st.integers(0, 15)), max_size=3,
                         unique_by=lambda r: r[0]),
       lost=st.sets(st.integers(2, 80), max_size=3), history_lost=st.booleans())
def test_tally_is_right_or_incomplete_and_never_above_the_truth(rates, missed, interleave,
                                                                restarts, lost, history_lost):
    tally = _fly(rates, missed, restarts, interleave, lost, history_lost)
    truth = 2.0 * sum(rates[1:])
    assert tally.collected <= truth * (1 + 1e-12) + 1e-9
    if not tally.incomplete:
        assert math.isclose(tally.collected, truth, rel_tol=1e-12, abs_tol=1e-9)
    assert tally.paired_steps <= len(rates) - 1


def test_a_restart_that_replays_the_history_counts_each_step_once():
    rates = [float(i + 1) for i in range(40)]
    tally = _fly(rates, 1, [(20, 3)], 0)
    assert tally.restarted and not tally.incomplete
    assert tally.collected == 2.0 * sum(rates[1:])
    assert len(tally.rates) > len(rates)   # the replayed answers did arrive


def test_a_restart_after_a_long_gap_is_incomplete_and_counts_only_what_is_sure():
    rates = [1.0] * 60
    tally = _fly(rates, 1, [(10, 30)], 0)
    assert tally.restarted and tally.incomplete
    assert tally.paired_steps < 59 and tally.collected == 2.0 * tally.paired_steps


def test_without_a_known_start_a_restart_counts_the_last_run_only():
    rates = [float(i) for i in range(30)]
    tally = _fly(rates, 0, [(15, 2)], 0)
    tally.first_stream_start = None
    assert tally.incomplete and tally.collected <= 2.0 * sum(rates[1:])


def test_one_channel_run_pairs_as_before():
    tally = DataTally(step_s=1.0)
    for i in range(5):
        tally.add_state(collecting=i > 0)
    for rate in (2.0, 3.0, 4.0, 5.0):   # the initial state's rate was missed
        tally.add_rate(rate)
    assert tally.complete is False and tally.collected == 14.0 and not tally.incomplete
    tally.add_rate(6.0, None)
    assert tally.complete and tally.collected == 18.0
