# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Learning between missions inside a running node: a learner behind ``act``.

``policy_node -p learn:=true`` records the states it received and the actions it sent; at
the end of a mission it hands over the measured sum rate of each state and
:class:`OnlineLearner` learns in a background thread (the same
learner (:func:`uav_ls_rl.adapt.make_learner`) as ``uav-ls-rl adapt``), saves the kept weights
atomically and then swaps the acting policy in one assignment. A decision never waits for
learning: until the swap, the previous policy answers. The weights are saved only when the
kept network flies the plan it was fitted to (:attr:`uav_ls_rl.adapt.Learner.kept_check`);
otherwise one line says so, the file is left as it was and the node keeps flying the plan.
The node also hands over each rate as it arrives (:meth:`OnlineLearner.measured`): while
no learning runs, each complete step goes to the learner at once, which re-plans within the
mission when the rates contradict its plan; steps that arrive while learning runs wait for
the end of the mission.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Callable

from uav_ls_rl.adapt import AdaptConfig, make_learner
from uav_ls_rl.policy import QPolicy, save_policy
from uav_ls_rl.scenario import Scenario


class OnlineLearner:
    """One mission's record, then learning and the policy swap off the decision path."""

    def __init__(self, scenario: Scenario, policy: QPolicy, seed: int = 0,
                 save_weights: str | None = None,
                 report: Callable[[str], None] = print):
        self.learner = make_learner(scenario, policy.network, policy.metadata,
                                    AdaptConfig(seed=seed))
        self.metadata = dict(policy.metadata)
        self.metadata["adapted"] = {"method": "model", "missions": 0, "seed": seed}
        self.save_weights = Path(save_weights) if save_weights else None
        self.report = report
        self.act = self.learner.policy()   # replaced whole by each swap
        self.states: list[tuple[int, int]] = []
        self.actions: dict[int, int] = {}
        self.thread: threading.Thread | None = None
        self.missions = 0
        self.rates: dict[int, float] = {}
        self.fed: set[int] = set()   # states whose step the learner has observed

    def new_mission(self) -> None:
        """Forget the last mission's record (its learning may still be running)."""
        self.states, self.actions, self.rates, self.fed = [], {}, {}, set()

    def record_state(self, point: int, spent: int) -> int:
        """Record a received state; returns its index in the mission."""
        self.states.append((int(point), int(spent)))
        return len(self.states) - 1

    def record_action(self, index: int, action: int) -> None:
        """Record the action sent for state ``index``."""
        self.actions[index] = int(action)

    @property
    def busy(self) -> bool:
        """Whether learning from the last mission is still running."""
        return self.thread is not None and self.thread.is_alive()

    def _step(self, i: int, rate: float) -> tuple | None:
        """The step into state ``i`` with its rate, if its start, action and end are known."""
        if 0 < i < len(self.states) and i - 1 in self.actions:
            return (*self.states[i - 1], self.actions[i - 1], *self.states[i], rate)
        return None

    def measured(self, index: int, rate: float) -> None:
        """The rate measured in state ``index``, during the mission.

        While no learning runs, the complete steps go to the learner at once, which may
        re-plan (the acting policy follows its plan); otherwise they wait.
        """
        self.rates.setdefault(int(index), float(rate))
        if self.busy:
            return
        for i in sorted(set(self.rates) - self.fed):
            step = self._step(i, self.rates[i])
            if step is not None:
                self.learner.observe(*step)
                self.fed.add(i)

    def end_mission(self, rates_by_state: dict[int, float]) -> None:
        """Learn from the mission in the background; ``rates_by_state``: state index -> rate.

        A step is learned from when its start state, its action and the rate measured in
        its end state are all known; those observed during the mission are not again.
        """
        steps = [step for i, rate in sorted(rates_by_state.items()) if i not in self.fed
                 for step in [self._step(i, rate)] if step is not None]
        if self.thread is not None:
            self.thread.join()
        self.thread = threading.Thread(target=self._learn, args=(steps,), daemon=True)
        self.thread.start()

    def _learn(self, steps: list[tuple]) -> None:
        try:
            for step in steps:
                self.learner.observe(*step)
            entry = self.learner.end_mission()
            self.missions += 1
            self.act = self.learner.policy()   # the plan: before the slower network fit
            saved = ""
            if self.save_weights is not None:
                network = self.learner.fit_network()
                check = self.learner.kept_check
                problem = check.problem() if check is not None else "no kept network"
                if problem is None:
                    self.metadata["adapted"]["missions"] = self.missions
                    self.metadata["adapted"]["kept_share_of_plan"] = check.share
                    self.metadata["encoding"] = check.encoding
                    save_policy(self.save_weights, network, self.metadata)
                    saved = f", weights saved to {self.save_weights}"
                else:
                    saved = (f"; NOT ADAPTED: {problem}: weights not saved to "
                             f"{self.save_weights}, flying the plan")
            self.report(f"adapted after mission {self.missions}: {len(steps)} steps learned, "
                        f"{'exploring' if entry.get('explore') else 'exploiting'} next, "
                        f"planned {entry.get('planned_mean', 0.0):.3f} bit/Hz{saved}")
        except Exception as exc:  # noqa: BLE001 - a failed update keeps the old policy
            self.report(f"learning after mission {self.missions + 1} failed, keeping the "
                        f"previous policy: {exc.__class__.__name__}: {exc}")
