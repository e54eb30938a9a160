# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The two learners behind one protocol: model-based (belief, plan, fit) and live (TD).

Both are built from the *nominal* scenario and the weights trained on it, and afterwards
receive nothing but what a UAV measures: ``(point, spent, action, next_point, next_spent,
measured_sum_rate)`` per step (:meth:`Learner.observe`). The grid, UAV and energy of the
true world equal the nominal ones (:func:`uav_ls_rl.adapt.config.check_compatible`), so a
learner knows the dynamics and the battery shield exactly; only the channel is unknown.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from typing import Any, Callable, Protocol

import numpy as np
import torch

from uav_ls_rl.adapt.belief import InMissionSurprise, RateBelief, model_with_rates
from uav_ls_rl.adapt.config import METHODS, AdaptConfig
from uav_ls_rl.adapt.fit import FitSettings, KeptCheck, fit_to_plan, greedy_share
from uav_ls_rl.adapt.probe import ProbePlan, best_probe
from uav_ls_rl.dqn import (DEFAULT, new_state, q_state, reward_scale, td_update,
                           torch_observation, train)
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import OptimalPlan, solve
from uav_ls_rl.policy import QNetwork, QPolicy
from uav_ls_rl.replay import NStepAccumulator, ReplayBuffer
from uav_ls_rl.scenario import Scenario

Act = Callable[[int, int], int]


class Learner(Protocol):
    """What ``adapt``, its checkpoint and ``policy_node -p learn:=true`` use of a learner.

    :meth:`observe` takes the UAV's measurements step by step, :meth:`end_mission` learns
    from the mission just flown, :meth:`policy` is what to fly next; :meth:`fit_network`
    fits (seconds) and checks the Q-network to keep, with its check in :attr:`kept_check`.
    """

    missions: int
    log: list[dict[str, Any]]
    measured: list[np.ndarray]
    kept_check: KeptCheck | None
    rng: np.random.Generator

    def observe(self, point: int, spent: int, action: int, next_point: int, next_spent: int,
                measured_sum_rate: float) -> None:
        """Record one step: the state, the action, the next state and its measured sum rate."""

    def policy(self) -> Act:
        """``act(point, spent) -> action`` for the next mission, inside the shield."""

    def end_mission(self) -> dict[str, Any]:
        """Learn from the mission just flown; returns its entry of :attr:`log`."""

    def replay(self, measured: list[np.ndarray]) -> None:
        """Learn from recorded missions (:attr:`measured` of another learner), in order."""

    def fit_network(self) -> QNetwork:
        """Fit the Q-network to keep (cached until the next mission) and check it."""

    def weights(self) -> dict[str, torch.Tensor]:
        """A copy of the parameters of :meth:`fit_network`."""

    def final_policy(self) -> Act:
        """``act(point, spent)`` of the kept network, greedy under the shield."""


def make_learner(nominal: Scenario, network: QNetwork, metadata: dict[str, Any],
                 cfg: AdaptConfig = AdaptConfig()) -> Learner:
    """The learner of ``cfg.method``: :class:`LiveLearner` for ``live``, else the model's."""
    if cfg.method not in METHODS:
        raise UserError(f"unknown adaptation method {cfg.method!r}; choose from "
                        f"{', '.join(METHODS)}")
    return (LiveLearner if cfg.method == "live" else ModelLearner)(nominal, network,
                                                                   metadata, cfg)


def _shielded(model: MissionModel, point: int, spent: int, action: int) -> int:
    """``action`` if the shield allows it, else the first action it allows."""
    mask = model.shield_mask(point, spent)
    return int(action) if mask[action] else int(np.argmax(mask))


def _route(model: MissionModel, plan, point: int, spent: int) -> list[int]:
    """The actions ``plan`` flies from ``(point, spent)`` to the mission's end, in the shield."""
    actions = []
    while not model.energy.exhausted(spent):
        action = _shielded(model, point, spent, plan.best_action(point, spent))
        actions.append(action)
        point, spent = (int(model.next_point[point, action]),
                        spent + int(model.step_cost[point, action]))
    return actions


class _Recorder:
    """What both learners share: the mission record, the belief, replay and the kept policy.

    The belief is the same for both: the live learner's kept network is checked against the
    plan of the belief's mean map, as the model-based one's.
    """

    def __init__(self, nominal: Scenario, network: QNetwork, metadata: dict[str, Any],
                 cfg: AdaptConfig):
        self.cfg = cfg
        self.nominal = MissionModel(nominal)
        self.metadata = dict(metadata)
        self.encoding = str(metadata.get("encoding", "onehot"))
        self.encode = torch_observation(self.nominal, self.encoding)
        self.scale = reward_scale(self.nominal, DEFAULT)
        self.belief = RateBelief(self.nominal, cfg)
        self.rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(cfg.seed)
        self._network = copy.deepcopy(network).eval()
        self._kept: QNetwork | None = None
        #: The check of the kept network (None before the first fit and for no mission).
        self.kept_check: KeptCheck | None = None
        self.missions = 0
        self.log: list[dict[str, Any]] = []
        #: Every mission's measured steps, ``(steps, 6)`` arrays: all the learner learned from.
        self.measured: list[np.ndarray] = []
        self._mission: list[tuple] = []

    def observe(self, point: int, spent: int, action: int, next_point: int, next_spent: int,
                measured_sum_rate: float) -> None:
        """Record one step: the state, the action, the next state and its measured sum rate."""
        step = (int(point), int(spent), int(action), int(next_point), int(next_spent),
                float(measured_sum_rate))
        self._mission.append(step)
        self.belief.add(np.array([step[3]]), np.array([step[5]]))
        self._observed(step)

    def _observed(self, step: tuple) -> None:
        """Called after each recorded step (the model-based learner re-plans here)."""

    def end_mission(self) -> dict[str, Any]:
        """Learn from the mission just flown; returns its entry of :attr:`log`."""
        steps = self._mission
        self._mission = []
        self.measured.append(np.array(steps, dtype=float).reshape(-1, 6))
        self.missions += 1
        entry: dict[str, Any] = {"mission": self.missions, "steps": len(steps)}
        self._kept = None
        self.kept_check = None
        entry.update(self._learn(steps))
        self.log.append(entry)
        return entry

    def _learn(self, steps: list[tuple]) -> dict[str, Any]:
        raise NotImplementedError

    def replay(self, measured: list[np.ndarray]) -> None:
        """Learn from recorded missions (:attr:`measured` of another learner), in order."""
        for steps in measured:
            for row in np.asarray(steps, dtype=float).reshape(-1, 6):
                self.observe(*(int(v) for v in row[:5]), float(row[5]))
            self.end_mission()

    def fit_network(self) -> QNetwork:
        """The Q-network to keep and save, fitted now (seconds) and cached until the next mission.

        A new object after each mission, never modified once returned. :attr:`kept_check`
        then says whether its greedy mission on the believed mean map is within
        ``keep_tolerance`` of the plan; if it is not, the network is the best one found and
        must not be presented as adapted.
        """
        if self._kept is None:
            self._kept = self._network if self.missions == 0 else self._fit_kept()
        return self._kept

    def _fit_kept(self) -> QNetwork:
        raise NotImplementedError

    def weights(self) -> dict[str, torch.Tensor]:
        """A copy of the parameters of :meth:`fit_network`."""
        return q_state(self.fit_network())

    def final_policy(self) -> Act:
        """``act(point, spent)`` of the kept network, greedy under the shield."""
        return QPolicy(self.fit_network(), self.nominal, self.metadata).act


class ModelLearner(_Recorder):
    """Model-based: plan on the belief, re-plan on surprise, fit the kept net to the plan.

    Missions are planned on an optimistic map (``beta`` posterior deviations above the
    mean, so places not yet measured are worth a visit) whenever that promises more than
    ``explore_margin`` over the mean map. The kept network is fitted to the plan of the
    mean map: ``"model"`` regresses it onto the exact Q-values of the dynamic program,
    ``"dqn"`` first fine-tunes it with the project's trainer on imagined missions.
    """

    def __init__(self, nominal: Scenario, network: QNetwork, metadata: dict[str, Any],
                 cfg: AdaptConfig = AdaptConfig()):
        super().__init__(nominal, network, metadata, cfg)
        self._plan: OptimalPlan | None = None
        self._mean_model: MissionModel | None = None
        self._surprise = InMissionSurprise(self.belief, self.nominal.rates.expected_sum_rate,
                                           cfg)
        self._replans = 0
        self._probe_target: int | None = None    # the place a detour flies to measure
        self._probed: set[int] = set()           # places probed in this mission
        self.probes = 0                          # detours flown in this mission
        if cfg.plan_first_mission:
            self._learn_model(explore=False)    # the nominal map: the nominal plan

    def _observed(self, step: tuple) -> None:
        """Re-plan at once, with the remaining battery, on rates the flown plan denies.

        A contradiction is a point whose rates in this mission differ from what the plan
        being flown assumed by more than fading explains (:class:`InMissionSurprise`). With
        ``replan_gap_on_change`` a re-plan that kept the route to be flown does not make the
        next contradiction wait ``replan_gap_steps``.
        """
        surprised = self._surprise.add(step[3], step[5], len(self._mission))
        if self.cfg.replan_in_mission and (surprised or step[3] == self._probe_target):
            self._probe_target = None
            before = self._plan
            self._learn_model(explore=False, caution=self.cfg.replan_caution)
            if self.cfg.probe_in_mission:
                self._probe(step[3], step[4])
            kept_route = (self.cfg.replan_gap_on_change and before is not None
                          and _route(self.nominal, before, step[3], step[4])
                          == _route(self.nominal, self._plan, step[3], step[4]))
            self._surprise.planned(self._mean_model.rates.expected_sum_rate,
                                   len(self._mission), hold=not kept_route)
            self._replans += 1

    def policy(self) -> Act:
        """The plan of the belief (a table look-up) once one exists, the network before.

        The plan replaces the network mid-mission when the first mission re-plans.
        """
        model = self.nominal
        greedy = QPolicy(self._network, model, self.metadata)

        def act_plan(point, spent):
            if self._plan is None:
                return greedy.act(point, spent)
            return _shielded(model, point, spent, self._plan.best_action(point, spent))
        return act_plan

    def _probe(self, point: int, spent: int) -> None:
        """Fly to measure a place first if that is worth it (:mod:`uav_ls_rl.adapt.probe`).

        Judged on the map ``probe_caution`` deviations below the mean, among the landing
        spots and the ``probe_candidates`` points that map's optimistic side rates highest,
        each place at most once a mission; taken if it is expected to add ``probe_margin``
        of the data the plan expects from here.
        """
        cfg = self.cfg
        rates, log_sd = self.belief.cautious_map(cfg.probe_caution)
        plan = (self._plan if cfg.probe_caution == cfg.replan_caution
                else solve(model_with_rates(self.nominal, rates)))
        hopeful = np.argsort(-(rates * np.exp(2.0 * log_sd)))[:cfg.probe_candidates]
        candidates = [c for c in dict.fromkeys([*np.flatnonzero(self.nominal.is_landing_spot),
                                                *hopeful]) if int(c) not in self._probed]
        probe = best_probe(self.nominal, rates, log_sd, plan, point, spent,
                           np.array(candidates, dtype=int), cfg.probe_margin, cfg.probe_risk)
        if probe is not None:
            self._plan = ProbePlan(self.nominal, point, probe, self._plan)
            self._probe_target = probe.target
            self._probed.add(probe.target)
            self.probes += 1

    def _learn(self, steps: list[tuple]) -> dict[str, Any]:
        entry = {"replans": self._replans, "probes": self.probes, **self._learn_model()}
        self._replans, self.probes, self._probed, self._probe_target = 0, 0, set(), None
        self._surprise.planned(self._mean_model.rates.expected_sum_rate, 0)
        return entry

    def _learn_model(self, explore: bool = True, caution: float = 0.0) -> dict[str, Any]:
        """Plan on the belief: optimistic if that promises more, else on the mean map.

        Only between missions (``explore``): within a mission exploring costs the mission,
        and its re-plans fly the cautious map, ``caution`` deviations below the mean (a
        detour to a place not yet measured must be worth it even if the place disappoints).
        """
        self._mean_model = model_with_rates(self.nominal, self.belief.rate_map())
        bold_model = model_with_rates(self.nominal, self.belief.rate_map(self.cfg.beta))
        mean_plan, bold_plan = solve(self._mean_model), solve(bold_model)
        explore = explore and bold_plan.optimal_data > (1.0 + self.cfg.explore_margin) * \
            mean_plan.optimal_data
        self._plan = bold_plan if explore else mean_plan
        if caution > 0:
            self._plan = solve(model_with_rates(self.nominal,
                                                self.belief.cautious_map(caution)[0]))
        return {"explore": bool(explore), "planned_mean": mean_plan.optimal_data,
                "planned_optimistic": bold_plan.optimal_data,
                "offset_db": self.belief.fit_offset()}

    def _fit_kept(self) -> QNetwork:
        start = time.perf_counter()
        cfg = self.cfg
        model = self._mean_model
        plan = solve(model)
        settings = FitSettings(steps=cfg.fit_steps, batch=cfg.fit_batch, lr=cfg.fit_lr,
                               stop_share=cfg.fit_target, tolerance=cfg.keep_tolerance,
                               advantage_weight=cfg.advantage_weight,
                               margin_weight=cfg.margin_weight, stages=cfg.fit_stages)

        def trainer(net: QNetwork) -> tuple[QNetwork, str, int]:
            return self._fit_dqn(model, net, plan.optimal_data)
        self._network, self.kept_check = fit_to_plan(
            model, copy.deepcopy(self._network), plan, self.metadata, self.encode, self.rng,
            settings, first_stage=trainer if cfg.method == "dqn" else None)
        if self.kept_check.encoding != self.encoding:   # the phase stage's wider input
            self.encoding = self.metadata["encoding"] = self.kept_check.encoding
            self.encode = torch_observation(self.nominal, self.encoding)
        self.log[-1].update({"fit": self.kept_check.share,
                             "fit_within_tolerance": self.kept_check.within_tolerance,
                             "fit_stages": self.kept_check.stages,
                             "fit_s": round(time.perf_counter() - start, 2)})
        return self._network

    def _fit_dqn(self, model: MissionModel, network: QNetwork,
                 optimal_data: float) -> tuple[QNetwork, str, int]:
        """The project's trainer on imagined missions in ``model``, seeded by ``network``."""
        cfg = dataclasses.replace(DEFAULT, eps_start=0.2, eps_decay_episodes=300.0,
                                  learning_starts=1_000, eval_every_episodes=100)
        state = new_state(model, cfg, int(self.rng.integers(2 ** 31)))
        state.q_network.load_state_dict(q_state(network))
        state.target_network.load_state_dict(q_state(network))
        train(model, cfg, state, optimal_data=optimal_data, episodes=self.cfg.dqn_episodes,
              stop_ratio=self.cfg.fit_target)
        trained = copy.deepcopy(network)
        trained.load_state_dict(state.best_state or q_state(state.q_network))
        return trained.eval(), "trainer", int(state.gradient_steps)


class LiveLearner(_Recorder):
    """Model-free: n-step double Q-learning on the flown transitions only.

    Flies its network epsilon-greedily among the shielded actions; its kept network is the
    trained one, checked against the plan of the belief's mean map like the model's.
    """

    def __init__(self, nominal: Scenario, network: QNetwork, metadata: dict[str, Any],
                 cfg: AdaptConfig = AdaptConfig(method="live")):
        super().__init__(nominal, network, metadata, cfg)
        self.buffer = ReplayBuffer(200_000)
        self.trainee = copy.deepcopy(self._network).train()
        self.target = copy.deepcopy(self._network)
        self.optimizer = torch.optim.Adam(self.trainee.parameters(), lr=1e-4)

    def policy(self) -> Act:
        """The network, epsilon-greedy among the actions the shield allows."""
        model, rng, epsilon = self.nominal, self.rng, self.cfg.live_epsilon
        greedy = QPolicy(self._network, model, self.metadata)

        def act(point, spent):
            if rng.random() < epsilon:
                return int(rng.choice(np.flatnonzero(model.shield_mask(point, spent))))
            return greedy.act(point, spent)
        return act

    def _learn(self, steps: list[tuple]) -> dict[str, Any]:
        """N-step double DQN on every transition flown so far."""
        if steps:
            arr = np.array(steps, dtype=float)
            point, spent, action, nxt, nxt_spent = (arr[:, i].astype(np.int64)
                                                    for i in range(5))
            reward = arr[:, 5] * self.nominal.step_s * self.scale
            acc = NStepAccumulator(1, DEFAULT.n_step, 1.0)
            last = len(steps) - 1
            for t in range(len(steps)):
                out = acc.push(point[t:t + 1], spent[t:t + 1], action[t:t + 1],
                               reward[t:t + 1], nxt[t:t + 1], nxt_spent[t:t + 1],
                               np.array([t == last]))
                if out is not None:
                    self.buffer.add(*out)
        net, target, model = self.trainee, self.target, self.nominal
        losses = []
        for update in range(self.cfg.live_updates if self.buffer.size else 0):
            batch = self.buffer.sample(self.rng, 256)
            next_obs = self.encode(batch["next_point"], batch["next_spent"])
            mask = torch.from_numpy(model.shield_mask(batch["next_point"], batch["next_spent"]))
            obs = self.encode(batch["point"], batch["spent"])
            loss = td_update(net, target, self.optimizer, batch, obs, next_obs, mask)
            losses.append(float(loss))
            if (update + 1) % 100 == 0:
                target.load_state_dict(net.state_dict())
        self._network = copy.deepcopy(net).eval()
        return {"loss": float(np.mean(losses)) if losses else None}

    def _fit_kept(self) -> QNetwork:
        """No fit: the trained network, checked against the belief's mean plan."""
        model = model_with_rates(self.nominal, self.belief.rate_map())
        plan = solve(model)
        share, data, returned = greedy_share(model, self._network, self.metadata,
                                             plan.optimal_data)
        self.kept_check = KeptCheck(plan.optimal_data, data, returned, self.cfg.keep_tolerance,
                                    [{"stage": "live", "steps": 0, "share": share}],
                                    self.encoding)
        return self._network
