# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The true world a policy is flown in, and adaptation runs of a learner inside it.

:class:`World` is the only object that holds the true scenario: it samples the sum rate a
receiver would measure (fading drawn per step) and scores missions with expected rates
against the true optimum. Missions are flown by :func:`uav_ls_rl.mission.fly` on the true
model; a learner never gets a reference to the world: :func:`fly_mission` hands it the
measured tuples only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_ls_rl.mission import MissionModel, MissionResult, fly
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import Scenario


class World:
    """The true scenario: dynamics, sampled measurements and the scoring optimum."""

    def __init__(self, scenario: Scenario, seed: int = 0):
        self.model = MissionModel(scenario)
        self.rng = np.random.default_rng(seed)
        self.optimal, _ = optimal_mission(self.model)

    @property
    def optimal_data(self) -> float:
        """The true world's optimum (expected rates), for scoring only."""
        return self.optimal.collected_data

    def measure(self, point: int) -> float:
        """Sum rate measured at a grid point under freshly drawn fading, bit/s/Hz."""
        return float(self.model.rates.sample_rates(self.rng, np.array([point])).sum())

    def ratio(self, result: MissionResult) -> float:
        """Share of the true optimum (:meth:`MissionResult.ratio_to`)."""
        return result.ratio_to(self.optimal_data)


@dataclass
class Flown:
    """One mission in the world: expected data of its trajectory and its share of the optimum."""

    result: MissionResult
    ratio: float

    def to_json(self) -> dict:
        """The fields of ``uav-ls-rl adapt --json``."""
        return {"collected_data": self.result.collected_data, "ratio": self.ratio,
                "returned": self.result.returned}


def fly_mission(world: World, act, observe=None) -> Flown:
    """Fly ``act(point, spent)`` once from the start until the battery is exhausted.

    ``observe(point, spent, action, next_point, next_spent, measured_sum_rate)`` is called
    after every step with a fresh measurement; the data is scored with expected rates on
    the trajectory flown.
    """
    def measured(point, spent, action, nxt, nxt_spent):
        observe(point, spent, action, nxt, nxt_spent, world.measure(nxt))
    result = fly(world.model, act, observe=None if observe is None else measured)
    return Flown(result, world.ratio(result))


def adapt_in_world(learner, world: World, missions: int,
                   progress=None) -> tuple[list[Flown], Flown]:
    """Fly ``missions`` learning missions, then the greedy mission of the kept policy."""
    flown = []
    for k in range(missions):
        flown.append(fly_mission(world, learner.policy(), learner.observe))
        learner.end_mission()
        if progress is not None:
            progress(k + 1, flown[-1])
    final = fly_expected(world, learner.final_policy())
    return flown, final


def fly_expected(world: World, act) -> Flown:
    """The evaluation mission: greedy, scored with expected rates, no learning."""
    return fly_mission(world, act)
