# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Fitting the kept Q-network to a plan, and the check that it flies the plan.

The adapted policy a learner keeps (saves, hands to ``policy_node``, flies as ``final``) is
a Q-network; what it learned is a plan, the exact optimum of its believed map. The network
is kept as *adapted* only once its greedy mission under the shield, flown on that map,
collects within ``tolerance`` of the plan (:class:`KeptCheck`). Until then the fit goes on,
stage after stage (:data:`STAGES`), each with a budget that grows with the grid and the
horizon (:func:`fit_budget`); when every stage is spent, the check says so and the caller
must report it. Nothing here falls back to an earlier network without saying so: the
network returned is the best one found, together with its check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import torch

from uav_ls_rl.dqn import DEFAULT, q_state, reward_scale
from uav_ls_rl.env import PHASE_SUFFIX, observation_size
from uav_ls_rl.mission import MissionModel, fly
from uav_ls_rl.planner import OptimalPlan, action_values
from uav_ls_rl.policy import QNetwork, QPolicy
from uav_ls_rl.torch_encoding import torch_observation

#: Regression stages, in order: warm start from the current weights on the plan's Q-values;
#: a fresh network seeded from the plan's values alone, free of the route the old weights
#: encode (twice the budget); the best so far trained on the plan's Q-values plus its
#: advantages (the ordering of the actions, which is what the greedy mission follows); a
#: fresh network whose input adds the battery's phase (:func:`uav_ls_rl.env.phase_columns`,
#: twice the budget), for a plan that leaves a spot at one battery level in many.
STAGES = ("warm", "fresh", "advantage", "phase")
#: States (battery levels x grid points) at which ``fit_steps`` is the first stage's budget:
#: the paper's 11 x 11 grid and 31 Wh battery.
REFERENCE_STATES = 121 * 349
#: Greedy checks are flown every this many gradient steps.
CHECK_EVERY = 250
#: The warm stage ends after this many checks in a row without a better greedy mission.
PATIENCE_CHECKS = 6
#: The lead the hinge asks of the plan's action, as a share of the largest target Q-value.
MARGIN = 0.01


@dataclass
class KeptCheck:
    """The kept network's greedy mission on the believed mean map against the plan's."""

    plan_data: float
    kept_data: float
    returned: bool
    tolerance: float
    stages: list[dict[str, Any]] = field(default_factory=list)
    #: The kept network's observation encoding (a ``phase`` stage's may differ from the start's).
    encoding: str = "onehot"

    @property
    def share(self) -> float:
        """The kept network's share of the plan (0 if its mission does not return)."""
        if not self.returned or not self.plan_data > 0:
            return 0.0
        return self.kept_data / self.plan_data

    @property
    def within_tolerance(self) -> bool:
        """Whether the kept network flies what was learned."""
        return self.share >= 1.0 - self.tolerance

    def to_json(self) -> dict[str, Any]:
        """The ``kept`` entry of ``uav-ls-rl adapt --json``."""
        return {"share_of_plan": self.share, "within_tolerance": self.within_tolerance,
                "tolerance": self.tolerance, "plan_data": self.plan_data,
                "kept_data": self.kept_data, "returned": self.returned,
                "encoding": self.encoding, "stages": list(self.stages)}

    def problem(self) -> str | None:
        """One line saying why the network is not the adapted policy, or ``None``."""
        if self.within_tolerance:
            return None
        tried = ", ".join(f"{s['stage']} {s['steps']}" for s in self.stages
                          if s["stage"] != "start")
        return (f"the kept Q-network flies {100 * self.share:.1f}% of the plan it was fitted "
                f"to on the believed map, not within {100 * self.tolerance:g}% "
                f"(fit stages and steps: {tried or 'none'})")


def fit_budget(model: MissionModel, levels: int, base_steps: int) -> int:
    """Gradient steps of one fit stage, growing with the grid and the horizon.

    ``base_steps`` on the paper's grid and horizon, times the square root of the number of
    states (battery levels x grid points) over theirs.
    """
    scale = max(1.0, math.sqrt(levels * model.num_points / REFERENCE_STATES))
    return int(math.ceil(base_steps * scale / CHECK_EVERY)) * CHECK_EVERY


def greedy_share(model: MissionModel, network: QNetwork, metadata: dict[str, Any],
                 plan_data: float, visited: list[tuple[int, int]] | None = None,
                 ) -> tuple[float, float, bool]:
    """The network's greedy mission under the shield on ``model``: share, data, returned.

    ``visited``, if given, receives the mission's states ``(point, spent)``.
    """
    def record(point, spent, action, next_point, next_spent):
        visited.append((point, spent))
    result = fly(model, QPolicy(network, model, metadata).act,
                 observe=record if visited is not None else None)
    share = result.collected_data / plan_data if result.returned and plan_data > 0 else 0.0
    return share, float(result.collected_data), bool(result.returned)


class PlanTargets:
    """The plan's exact Q-values as regression targets, and the states the plan flies."""

    def __init__(self, model: MissionModel, plan: OptimalPlan):
        q_all = action_values(plan) * reward_scale(model, DEFAULT)   # (levels, points, 9)
        valid = np.isfinite(q_all)
        self.levels = plan.levels
        self.level_idx, self.point_idx = np.nonzero(valid.any(axis=2))
        self.points = model.num_points
        path: list[tuple[int, int]] = []
        fly(model, plan.best_action, observe=lambda p, s, a, n, ns: path.append((p, s)))
        self.path_level, self.path_points = self._levels_points(path)
        self.flown_level = np.empty(0, dtype=np.int64)   # level * points + point
        self.target = torch.from_numpy(np.where(valid, q_all, 0.0).astype(np.float32))
        self.valid = torch.from_numpy(valid)
        self.best = torch.from_numpy(plan.action.astype(np.int64))

    def _levels_points(self, states: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
        """The battery level indices and points of ``(point, spent)`` states."""
        points, spent = np.array(states, dtype=np.int64).reshape(-1, 2).T
        return np.searchsorted(self.levels, spent), points

    def add_visited(self, visited: list[tuple[int, int]]) -> None:
        """Keep the states a network's greedy mission flew (where its errors matter)."""
        levels, points = self._levels_points(visited)
        self.flown_level = np.unique(np.concatenate([self.flown_level, levels * self.points
                                                     + points]))

    def batch(self, rng: np.random.Generator, size: int) -> tuple[np.ndarray, np.ndarray, int]:
        """Uniform over the feasible states, then the plan's path and the networks' flights.

        Returns the levels, the points, and where the uniform part ends.
        """
        share = 3 if len(self.flown_level) else 2
        uniform = size // share
        pick = rng.integers(0, len(self.level_idx), size=uniform)
        on_path = rng.integers(0, len(self.path_level), size=size // share)
        levels = [self.level_idx[pick], self.path_level[on_path]]
        points = [self.point_idx[pick], self.path_points[on_path]]
        if len(self.flown_level):
            flown = self.flown_level[rng.integers(0, len(self.flown_level),
                                                  size=size - uniform - len(on_path))]
            levels.append(flown // self.points)
            points.append(flown % self.points)
        return np.concatenate(levels), np.concatenate(points), uniform


def regress(network: QNetwork, targets: PlanTargets, encode, rng: np.random.Generator, *,
            steps: int, lr: float, batch: int, advantage_weight: float, margin_weight: float,
            stop: Callable[[QNetwork, list], float], stop_share: float,
            patience: int | None = None) -> tuple[dict, float, int]:
    """Regress ``network`` onto the plan's Q-values (plus advantages if weighted).

    On the plan's path and on the states the network's own greedy missions flew, a hinge
    (weighted ``margin_weight``) asks the plan's action to lead every worse one by its
    true gap, up to :data:`MARGIN` of the largest target: the greedy mission follows the
    ordering of the actions, which a small regression error can flip where gaps are small.
    ``stop(network, visited)`` is the greedy share, checked every :data:`CHECK_EVERY` steps,
    filling ``visited`` with the states flown; the stage ends at ``stop_share``, after
    ``steps``, or after ``patience`` checks in a row without a better mission; returns the
    best weights seen, their share and the steps taken.
    """
    optimizer = torch.optim.Adam(network.parameters(), lr=lr)
    best, best_share = q_state(network), -math.inf
    margin = MARGIN * float(targets.target.abs().max())
    step = since_better = 0
    for step in range(steps + 1):
        if step % CHECK_EVERY == 0:
            visited: list[tuple[int, int]] = []
            share = stop(network, visited)
            if margin_weight > 0:
                targets.add_visited(visited)
            since_better += 1
            if share > best_share:
                best, best_share, since_better = q_state(network), share, 0
            if share >= stop_share or step == steps or (
                    patience is not None and since_better > patience):
                break
        levels, points, uniform = targets.batch(rng, batch)
        q = network(encode(points, targets.levels[levels]))
        mask = targets.valid[levels, points]
        goal = targets.target[levels, points]
        loss = ((q - goal)[mask] ** 2).mean()
        best_action = targets.best[levels, points][:, None]
        if advantage_weight > 0:
            # The gap of every action to the plan's own, whose sign the greedy mission uses.
            gap = q - q.gather(1, best_action)
            goal_gap = goal - goal.gather(1, best_action)
            loss = loss + advantage_weight * ((gap - goal_gap)[mask] ** 2).mean()
        if margin_weight > 0:
            q_lead = (q.gather(1, best_action) - q)[uniform:]
            goal_lead = (goal.gather(1, best_action) - goal)[uniform:]
            worse = mask[uniform:] & (goal_lead > 0)
            shortfall = torch.relu(torch.clamp(goal_lead, max=margin) - q_lead)[worse]
            if shortfall.numel():
                loss = loss + margin_weight * (shortfall ** 2).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return best, float(best_share), step


@dataclass(frozen=True)
class FitSettings:
    """The fit's knobs (from :class:`uav_ls_rl.adapt.config.AdaptConfig`)."""

    steps: int = 3000
    batch: int = 1024
    lr: float = 1e-3
    stop_share: float = 0.998
    tolerance: float = 0.01
    advantage_weight: float = 10.0
    margin_weight: float = 10.0
    stages: tuple[str, ...] = STAGES


def fit_to_plan(model: MissionModel, network: QNetwork, plan: OptimalPlan,
                metadata: dict[str, Any], encode, rng: np.random.Generator,
                settings: FitSettings,
                first_stage: Callable[[QNetwork], tuple[QNetwork, str, int]] | None = None,
                ) -> tuple[QNetwork, KeptCheck]:
    """Fit ``network`` to ``plan`` until it flies the plan or the stages are spent.

    Returns the best network found (``network`` itself, changed in place, unless a
    ``phase`` stage's network with its wider input is the best) and its check, whose
    ``encoding`` is the returned network's.

    ``first_stage(network) -> (network, name, steps)`` runs before the regression stages
    (``method="dqn"``: the trainer seeded by the kept weights).
    """
    plan_data = plan.optimal_data
    encoding = str(metadata["encoding"])
    phased = encoding + PHASE_SUFFIX

    def share_of(net: QNetwork, visited: list | None = None, kind: str = encoding) -> float:
        return greedy_share(model, net, {**metadata, "encoding": kind}, plan_data, visited)[0]

    stages: list[dict[str, Any]] = []
    best_state, best_share = q_state(network), share_of(network)
    stages.append({"stage": "start", "steps": 0, "share": best_share})
    if first_stage is not None and best_share < 1.0 - settings.tolerance:
        trained, name, steps = first_stage(network)
        share = share_of(trained)
        stages.append({"stage": name, "steps": steps, "share": share})
        if share > best_share:
            best_state, best_share = q_state(trained), share
        network.load_state_dict(best_state)
    # The best of the stages on the start's input; the phase stage's network beside it.
    phase_net, phase_share = None, -math.inf
    budget = fit_budget(model, len(plan.levels), settings.steps)
    targets = None
    for name in settings.stages:
        if max(best_share, phase_share) >= 1.0 - settings.tolerance:
            break
        if name == "phase" and encoding.endswith(PHASE_SUFFIX):
            continue   # the input already has the phase: the fresh stage was this one
        targets = targets or PlanTargets(model, plan)
        stage_encode, kind = encode, encoding
        if name in ("fresh", "phase"):
            if name == "phase":
                stage_encode, kind = torch_observation(model, phased), phased
            with torch.random.fork_rng():
                torch.manual_seed(int(rng.integers(2 ** 31)))
                trainee = QNetwork(observation_size(model, kind), network.hidden,
                                   dueling=network.dueling)
        else:
            trainee = network
            trainee.load_state_dict(best_state)
        state, share, steps = regress(
            trainee, targets, stage_encode, rng,
            steps=budget * (1 if name in ("warm", "advantage") else 2),
            lr=settings.lr, batch=settings.batch,
            advantage_weight=settings.advantage_weight if name == "advantage" else 0.0,
            margin_weight=settings.margin_weight,
            stop=lambda net, visited, kind=kind: share_of(net, visited, kind),
            stop_share=settings.stop_share,
            # Trained weights that resist the new plan: on to a fresh network early.
            patience=PATIENCE_CHECKS if name == "warm" else None)
        stages.append({"stage": name, "steps": steps, "share": share})
        if name == "phase":
            trainee.load_state_dict(state)
            phase_net, phase_share = trainee, share
        elif share > best_share:
            best_state, best_share = state, share
    if phase_net is not None and phase_share > best_share:
        kept, kind = phase_net, phased
    else:
        kept, kind = network, encoding
        network.load_state_dict(best_state)
    kept.eval()
    share, kept_data, returned = greedy_share(model, kept, {**metadata, "encoding": kind},
                                              plan_data)
    return kept, KeptCheck(plan_data, kept_data, returned, settings.tolerance, stages, kind)
