# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Learning between missions inside a running node: the :class:`Learner` behind ``act``.

``policy_node -p learn:=true`` records the states it received and the actions it sent; at
the end of a mission it hands over the measured sum rate of each state and
:class:`OnlineLearner` learns in a background thread (the same
:class:`uav_ls_rl.adapt.Learner` as ``uav-ls-rl adapt``), saves the kept weights
atomically and then swaps the acting policy in one assignment. A decision never waits for
learning: until the swap, the previous policy answers. The weights are saved only when the
kept network flies the plan it was fitted to (:attr:`uav_ls_rl.adapt.Learner.kept_check`);
otherwise one line says so, the file is left as it was and the node keeps flying the plan.
The node hands the measurements over after the mission, so its learner re-plans between
missions only.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Callable

from uav_ls_rl.adapt import AdaptConfig, Learner
from uav_ls_rl.policy import QPolicy, save_policy
from uav_ls_rl.scenario import Scenario


class OnlineLearner:
    """One mission's record, then learning and the policy swap off the decision path."""

    def __init__(self, scenario: Scenario, policy: QPolicy, seed: int = 0,
                 save_weights: str | None = None,
                 report: Callable[[str], None] = print):
        self.learner = Learner(scenario, policy.network, policy.metadata,
                               AdaptConfig(seed=seed, replan_in_mission=False))
        self.metadata = dict(policy.metadata)
        self.metadata["adapted"] = {"method": "model", "missions": 0, "seed": seed}
        self.save_weights = Path(save_weights) if save_weights else None
        self.report = report
        self.act = self.learner.policy()   # replaced whole by each swap
        self.states: list[tuple[int, int]] = []
        self.actions: dict[int, int] = {}
        self.thread: threading.Thread | None = None
        self.missions = 0

    def new_mission(self) -> None:
        """Forget the last mission's record (its learning may still be running)."""
        self.states, self.actions = [], {}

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

    def end_mission(self, rates_by_state: dict[int, float]) -> None:
        """Learn from the mission in the background; ``rates_by_state``: state index -> rate.

        A step is learned from when its start state, its action and the rate measured in
        its end state are all known.
        """
        steps = [(*self.states[i - 1], self.actions[i - 1], *self.states[i], rate)
                 for i, rate in sorted(rates_by_state.items())
                 if 0 < i < len(self.states) and i - 1 in self.actions]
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
                network = self.learner.network()
                check = self.learner.kept_check
                problem = check.problem() if check is not None else "no kept network"
                if problem is None:
                    self.metadata["adapted"]["missions"] = self.missions
                    self.metadata["adapted"]["kept_share_of_plan"] = check.share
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
