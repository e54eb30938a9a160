# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The data tally of a mission: the channel's answers summed by the step they name.

A :class:`DataTally` is keyed by channel run, then step, so the figure is exact by
construction: a duplicate answer, or a restarted run replaying the latched history, sets
a step once, and after a restart the newest run's rate counts. Runs whose answers
interleave (two channels answering one mission) are a conflict: a step then counts only
if every run answered it, at the lowest rate, never above what one of them gives. Memory
stays bounded: answers beyond the newest state + ``ahead_steps``, beyond ``max_steps``,
or from more than :data:`MAX_CHANNELS` runs are dropped and counted.

``policy_node``, ``fleet_policy_node``, the observers and the tests' re-tally of a
recording keep one tally each; :func:`tally_report` words what a finished one lacks.
"""

from __future__ import annotations

from uav_ls_rl.nodes.messages import Answer

#: Channel runs one tally keeps answers from; answers from more are dropped and counted.
MAX_CHANNELS = 8
#: How far beyond the newest state an answer may be: a commanding policy sees at most one
#: step (the next state exists only after its command), an observer more when the states
#: reach it late. Further ones answer no state received and are dropped and counted.
AHEAD_STEPS = 100


def longest_mission(model) -> int:
    """An upper bound on a mission's steps: each step spends at least one energy unit."""
    return int(model.energy.last_spent) + 1


class DataTally:
    """Collected data of one mission: ``step_s`` times a sum keyed by channel run and step."""

    def __init__(self, step_s: float, max_steps: int, ahead_steps: int = AHEAD_STEPS):
        self.step_s, self.max_steps, self.ahead_steps = step_s, max_steps, ahead_steps
        self.steps = self.dropped = 0   # steps: the newest state's number, the steps flown
        self.conflict, self.answers = False, {}   # channel run -> {step: sum rate}

    @classmethod
    def of(cls, model, ahead_steps: int = AHEAD_STEPS) -> "DataTally":
        """The tally of a mission of ``model`` (a :class:`MissionModel`)."""
        return cls(model.step_s, longest_mission(model), ahead_steps)

    def add_state(self, step: int) -> None:
        """Count a received state by its ``step``."""
        self.steps = max(self.steps, min(step, self.max_steps))

    def add_rate(self, answer: Answer) -> bool:
        """Tally an answer; false if it was dropped (and counted)."""
        run = self.answers.get(answer.channel)
        if answer.step > min(self.steps + self.ahead_steps, self.max_steps) or (
                run is None and len(self.answers) >= MAX_CHANNELS):
            self.dropped += 1
            return False
        self.conflict |= run is not None and answer.channel != next(reversed(self.answers))
        self.answers.setdefault(answer.channel, {}).setdefault(answer.step, answer.sum_rate)
        return True

    def rates_by_step(self) -> dict[int, float]:
        """Step -> its sum rate, in step order, for the steps flown that the tally covers."""
        runs = list(self.answers.values())
        rates = ({s: min(run[s] for run in runs) for s in runs[0] if all(s in r for r in runs)}
                 if self.conflict else {s: rate for run in runs for s, rate in run.items()})
        return {s: rates[s] for s in sorted(rates) if 1 <= s <= self.steps}

    paired_steps = property(lambda self: len(self.rates_by_step()),
                            doc="How many of the :attr:`steps` flown the tally covers.")
    complete = property(lambda self: self.paired_steps == self.steps,
                        doc="Whether every step flown so far has its rate.")
    collected = property(lambda self: self.step_s * float(sum(self.rates_by_step().values())),
                         doc="Collected data so far, bit/Hz.")


def tally_report(tally: DataTally, sum_rate_intruders: int = 0) -> tuple[list[str], str]:
    """The warnings of a finished mission's tally, and the note of its ``mission done`` line.

    ``sum_rate_intruders``: publishers on ``sum_rate`` that are not channels.
    """
    warnings, notes, runs = [], [], len(tally.answers)
    if runs > 1 and not tally.conflict:
        warnings.append(f"step_sum_rate: {runs} channel runs answered one after the other "
                        f"(channel_node restarted during the mission?): each step is counted "
                        f"once, by the newest run's answer")
    conflicts = [f"{runs} channel runs answered at once"] if tally.conflict else []
    if sum_rate_intruders:
        conflicts.append(f"{sum_rate_intruders} foreign sum_rate publisher(s)")
    if tally.dropped:
        warnings.append(f"step_sum_rate: {tally.dropped} answers dropped: for no state "
                        f"received or from too many channels")
    if not tally.complete:
        warnings.append(f"step_sum_rate: the tally covers {tally.paired_steps} of "
                        f"{tally.steps} steps: INCOMPLETE")
        notes.append(f" (INCOMPLETE: {tally.steps} steps flown)")
    if conflicts:
        warnings.append(f"step_sum_rate: {', '.join(conflicts)}: CONFLICT")
        notes.append(f" (CONFLICT: {', '.join(conflicts)})")
    return warnings, "".join(notes)
