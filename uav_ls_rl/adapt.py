# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Adapting a deployed policy to a world that is not its scenario, from measured sum rates.

The :class:`Learner` is built from the *nominal* scenario and the weights trained on it, and
afterwards receives nothing but what a UAV measures: ``(point, spent, action, next_point,
next_spent, measured_sum_rate)`` per step. The grid, UAV and energy of the true world equal
the nominal ones (:func:`check_compatible`), so the learner knows the dynamics and the
battery shield exactly; only the channel is unknown.

Model-based learning (``method="model"`` and ``"dqn"``): the believed sum rate map is the
nominal one at the cell-edge SNR offset that best explains the measurements, times a
correction, a Gaussian-process posterior of ``log(measured / prior)`` over the grid (the
running mean per visited point, shrunk toward the prior by the fading noise, and spread to
unvisited neighbours). Missions are planned on an optimistic map (``beta`` posterior
deviations above the mean, so places not yet measured are worth a visit) whenever that
promises more than ``explore_margin`` over the mean map; the adapted policy for keeps is
the one planned on the mean map. The Q-network is then fitted to the plan: ``"model"``
regresses it onto the exact Q-values of the dynamic program on the map (fitted value
iteration), ``"dqn"`` fine-tunes it with the project's trainer on imagined missions in the
map. ``method="live"`` is model-free: n-step double Q-learning on the flown transitions
only, with epsilon-greedy exploration under the shield.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from uav_ls_rl.adapt_fit import STAGES, FitSettings, KeptCheck, fit_to_plan, greedy_share
from uav_ls_rl.channel import expected_rate
from uav_ls_rl.dqn import (DEFAULT, new_state, q_state, reward_scale, td_update,
                           torch_observation, train)
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import solve
from uav_ls_rl.policy import QNetwork, QPolicy
from uav_ls_rl.replay import NStepAccumulator, ReplayBuffer
from uav_ls_rl.scenario import Scenario

METHODS = ("model", "dqn", "live")

#: Scenario keys that may differ between the nominal scenario and the true world.
WORLD_KEYS = ("users_m", "obstacles", "channel")


def check_compatible(nominal: Scenario, world: Scenario) -> None:
    """One-line :class:`UserError` unless only users, obstacles and channel differ."""
    a, b = nominal.to_dict(), world.to_dict()
    differ = []
    for section in ("grid", "uav"):
        differ += [f"{section}.{k}" for k in a[section] if a[section][k] != b[section][k]]
    if a["landing_spots_m"] != b["landing_spots_m"]:
        differ.append("landing_spots_m")
    if differ:
        raise UserError(f"world '{world.name}' does not match scenario '{nominal.name}' in "
                        f"{', '.join(differ)}: only {', '.join(WORLD_KEYS)} may differ")


@dataclass(frozen=True)
class AdaptConfig:
    """Hyperparameters of the learner (the defaults are the ones benchmarked)."""

    method: str = "model"
    length_cells: float = 1.0        # correlation length of the rate correction, grid cells
    prior_sd: float = 1.0            # prior deviation of the local log rate correction
    level_sd: float = 0.5            # prior deviation of the map-wide log rate correction
    offset_range_db: tuple[float, float] = (-40.0, 20.0)   # cell-edge SNR offsets tried
    beta: float = 0.5                # optimism: posterior deviations added when exploring
    explore_margin: float = 0.02     # explore only if optimism promises this much more
    noise_prior_samples: float = 4.0  # weight of the nominal fading variance per point
    misfit_sd: float = 0.03          # log rate misfit a point mean keeps however often measured
    fit_steps: int = 3000            # gradient steps of a fit stage (paper grid, grows)
    fit_batch: int = 1024
    fit_lr: float = 1e-3
    fit_target: float = 0.998        # a fit stage stops once the net flies this share
    keep_tolerance: float = 0.01     # the kept net must fly within this of the plan
    advantage_weight: float = 10.0   # weight of the plan's advantages in the last fit stage
    fit_stages: tuple[str, ...] = STAGES   # fit stages tried until the kept net flies the plan
    replan_in_mission: bool = True   # re-plan mid-mission on measurements the belief denies
    replan_z: float = 3.0            # ... beyond this many fading deviations (log rate)
    replan_gap_steps: int = 5        # ... at most once per this many steps
    plan_first_mission: bool = False  # fly the prior's plan in mission 1, not the weights
    dqn_episodes: int = 2000         # "dqn": most imagined episodes per fit
    live_epsilon: float = 0.1        # "live": exploration on real missions
    live_updates: int = 400          # "live": gradient steps after each mission
    seed: int = 0


class CorrectedRates:
    """A sum rate map standing in for :class:`uav_ls_rl.channel.RateMaps` in a model.

    Imagined missions collect the map's value exactly (the map is already a mean).
    """

    def __init__(self, sum_rate: np.ndarray):
        self.expected_sum_rate = np.asarray(sum_rate, dtype=float).copy()
        self.expected_sum_rate.setflags(write=False)

    def sample_rates(self, rng: np.random.Generator, point_idx) -> np.ndarray:
        """The map at ``point_idx`` as one column (the env sums over users)."""
        return self.expected_sum_rate[np.asarray(point_idx)][:, None]


def model_with_rates(model: MissionModel, sum_rate: np.ndarray) -> MissionModel:
    """The same grid, dynamics and shield as ``model``, collecting ``sum_rate`` instead."""
    out = copy.copy(model)
    out.rates = CorrectedRates(sum_rate)
    return out


class RateBelief:
    """What the learner believes about the sum rate at every grid point.

    A Gaussian process on the log ratio ``log(measured / nominal)``, with a constant kernel
    (the whole map is off by one factor, as for another cell-edge SNR) plus a
    squared-exponential one over the grid (local changes: buildings, moved users). The
    measurements at one point enter as the log of their running mean, with the variance of
    that log under fading: the nominal squared coefficient of variation per point, shrunk
    toward the one measured, over the count.
    """

    def __init__(self, nominal: MissionModel, cfg: AdaptConfig):
        self.nominal_rate = nominal.rates.expected_sum_rate.astype(float)
        self.prior = self.nominal_rate
        self.tiny = 1e-9 * max(float(self.prior.max()), 1e-300)
        # The nominal map as it would be at other cell-edge SNRs, one row per offset.
        self.offsets_db = np.arange(cfg.offset_range_db[0], cfg.offset_range_db[1] + 0.5, 1.0)
        gain = 10.0 ** (self.offsets_db / 10.0)
        snr = nominal.rates.snr
        self.offset_maps = np.stack([
            expected_rate(snr * g, nominal.rates.fading, nominal.rates.rayleigh_sigma).sum(1)
            for g in gain])
        rng = np.random.default_rng(12345)
        samples = np.stack([nominal.rates.sample_rates(rng, np.arange(nominal.num_points))
                            .sum(axis=1) for _ in range(256)])
        self.cv2_prior = np.maximum(samples.var(axis=0) / (self.prior + self.tiny) ** 2, 1e-4)
        self.prior_samples = cfg.noise_prior_samples
        self.nugget = cfg.misfit_sd ** 2
        self.signal_var = cfg.prior_sd ** 2 + cfg.level_sd ** 2
        dist_sq = ((nominal.points_m[:, None, :] - nominal.points_m[None, :, :]) ** 2).sum(-1)
        length_m = cfg.length_cells * nominal.scenario.cell_m
        self.kernel = (cfg.level_sd ** 2
                       + cfg.prior_sd ** 2 * np.exp(-dist_sq / (2.0 * length_m ** 2)))
        self.count = np.zeros(nominal.num_points)
        self.total = np.zeros(nominal.num_points)
        self.total_sq = np.zeros(nominal.num_points)

    def add(self, point: np.ndarray, sum_rate: np.ndarray) -> None:
        """Record measured sum rates at grid points."""
        np.add.at(self.count, point, 1.0)
        np.add.at(self.total, point, sum_rate)
        np.add.at(self.total_sq, point, np.square(sum_rate))

    def fit_offset(self) -> float:
        """The SNR offset (dB) that best explains the point means (least absolute log error).

        Robust to a few points that differ for local reasons (a building, a moved user):
        every visited point counts once, whatever its number of measurements.
        """
        seen = np.flatnonzero(self.count)
        if len(seen) == 0:
            return 0.0
        mean = self.total[seen] / self.count[seen]
        error = np.abs(np.log(mean + self.tiny) - np.log(self.offset_maps[:, seen] + self.tiny))
        cost = error.sum(axis=1) + 1e-9 * np.abs(self.offsets_db)   # ties: the smallest shift
        best = int(np.argmin(cost))
        self.prior = self.offset_maps[best]
        return float(self.offsets_db[best])

    def log_posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and deviation of ``log(rate / prior rate)`` at every grid point."""
        self.fit_offset()
        seen = np.flatnonzero(self.count)
        if len(seen) == 0:
            return np.zeros_like(self.prior), np.full_like(self.prior,
                                                           math.sqrt(self.signal_var))
        n = self.count[seen]
        mean = self.total[seen] / n + self.tiny
        sample_cv2 = (np.maximum(self.total_sq[seen] / n - mean ** 2, 0.0)
                      * n / np.maximum(n - 1, 1) / mean ** 2)
        cv2 = ((self.prior_samples * self.cv2_prior[seen] + (n - 1) * sample_cv2)
               / (self.prior_samples + n - 1))
        gram = self.kernel[np.ix_(seen, seen)] + np.diag(cv2 / n + self.nugget)
        cross = self.kernel[:, seen]
        factor = np.linalg.cholesky(gram)
        ratio = np.log(mean / (self.prior[seen] + self.tiny))
        alpha = np.linalg.solve(factor.T, np.linalg.solve(factor, ratio))
        half = np.linalg.solve(factor, cross.T)
        var = np.maximum(self.signal_var - (half ** 2).sum(axis=0), 0.0)
        return cross @ alpha, np.sqrt(var)

    def rate_map(self, optimism: float = 0.0) -> np.ndarray:
        """The believed sum rate map; ``optimism`` posterior deviations above the mean."""
        log_mean, log_sd = self.log_posterior()
        return self.prior * np.exp(log_mean + optimism * log_sd)


class InMissionSurprise:
    """Whether this mission's measurements contradict the map its plan assumed.

    Per point, the log of the mean of the rates measured since the last plan is compared
    with the log of the map the flown policy assumed (the nominal map before any plan);
    the deviation counts in units of what fading explains for that many samples (the
    nominal squared coefficient of variation over the count, plus the misfit). Beyond
    ``replan_z`` of them, at most once per ``replan_gap_steps`` steps, the learner
    re-plans.
    """

    def __init__(self, belief: RateBelief, assumed: np.ndarray, cfg: AdaptConfig):
        self.cv2 = belief.cv2_prior
        self.nugget = belief.nugget
        self.tiny = belief.tiny
        self.z = cfg.replan_z
        self.gap = cfg.replan_gap_steps
        self.planned(assumed, 0)

    def planned(self, assumed: np.ndarray | None, step: int) -> None:
        """A new plan from ``assumed`` (None: keep the last map) at mission step ``step``."""
        if assumed is not None:
            self.assumed = np.asarray(assumed, dtype=float)
        self.count = np.zeros_like(self.assumed)
        self.total = np.zeros_like(self.assumed)
        self.last = step if step else -self.gap

    def add(self, point: int, rate: float, step: int) -> bool:
        """Add a measurement; True if it is time to re-plan."""
        self.count[point] += 1.0
        self.total[point] += rate
        if step - self.last < self.gap:
            return False
        n = self.count[point]
        deviation = abs(math.log((self.total[point] / n + self.tiny)
                                 / (self.assumed[point] + self.tiny)))
        return deviation > self.z * math.sqrt(self.cv2[point] / n + self.nugget)


class Learner:
    """Adapts a Q-network policy from the UAV's own measurements, mission after mission.

    Built from the nominal scenario and its trained network only; the true world reaches it
    solely through :meth:`observe`. :meth:`end_mission` runs the learning and returns the new
    weights; :meth:`policy` is what to fly next, :meth:`final_policy` what to keep, and
    :attr:`kept_check` whether the kept network flies what was learned.
    """

    def __init__(self, nominal: Scenario, network: QNetwork, metadata: dict[str, Any],
                 cfg: AdaptConfig = AdaptConfig()):
        if cfg.method not in METHODS:
            raise UserError(f"unknown adaptation method {cfg.method!r}; choose from "
                            f"{', '.join(METHODS)}")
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
        self._plan = None
        self._mean_model: MissionModel | None = None
        self.missions = 0
        self.log: list[dict[str, Any]] = []
        #: Every mission's measured steps, ``(steps, 6)`` arrays: all the learner learned from.
        self.measured: list[np.ndarray] = []
        self._mission: list[tuple] = []
        self._surprise = InMissionSurprise(self.belief, self.nominal.rates.expected_sum_rate,
                                           cfg)
        self._replans = 0
        if cfg.plan_first_mission and cfg.method != "live":
            self._learn_model(explore=False)    # the nominal map: the nominal plan
        if cfg.method == "live":
            self.buffer = ReplayBuffer(200_000)
            self.trainee = copy.deepcopy(self._network).train()
            self.target = copy.deepcopy(self._network)
            self.optimizer = torch.optim.Adam(self.trainee.parameters(), lr=1e-4)

    # -- what the UAV measures -------------------------------------------------------------
    def observe(self, point: int, spent: int, action: int, next_point: int, next_spent: int,
                measured_sum_rate: float) -> None:
        """Record one step: the state, the action, the next state and its measured sum rate.

        Model-based methods re-plan at once, with the remaining battery, when the rates
        measured at a point in this mission contradict what the plan being flown assumed
        by more than fading explains (:class:`InMissionSurprise`).
        """
        step = (int(point), int(spent), int(action), int(next_point), int(next_spent),
                float(measured_sum_rate))
        self._mission.append(step)
        self.belief.add(np.array([step[3]]), np.array([step[5]]))
        if (self.cfg.method != "live" and self.cfg.replan_in_mission
                and self._surprise.add(step[3], step[5], len(self._mission))):
            self._learn_model(explore=False)
            self._surprise.planned(self._mean_model.rates.expected_sum_rate,
                                   len(self._mission))
            self._replans += 1

    def policy(self):
        """``act(point, spent) -> action`` for the next mission, always inside the shield.

        Model-based methods fly the plan of their belief (the exact optimum of the believed
        map, a table look-up) once one exists, the network before that: the plan replaces
        it mid-mission when the first mission re-plans. ``live`` flies its network
        epsilon-greedily among the safe actions.
        """
        model = self.nominal
        greedy = QPolicy(self._network, model, self.metadata)
        if self.cfg.method != "live":
            def act_plan(point, spent):
                plan = self._plan
                if plan is None:
                    return greedy.act(point, spent)
                action = plan.best_action(point, spent)
                safe = model.safe_actions(point, spent)
                return action if safe[action] or not safe.any() else int(np.argmax(safe))
            return act_plan
        rng, epsilon = self.rng, self.cfg.live_epsilon

        def act(point, spent):
            if rng.random() < epsilon:
                safe = np.flatnonzero(model.safe_actions(point, spent))
                if len(safe):
                    return int(rng.choice(safe))
            return greedy.act(point, spent)
        return act

    # -- learning ---------------------------------------------------------------------------
    def end_mission(self) -> dict[str, Any]:
        """Learn from the mission just flown (milliseconds for the model-based methods).

        Returns this mission's entry of :attr:`log`.
        """
        steps = self._mission
        self._mission = []
        self.measured.append(np.array(steps, dtype=float).reshape(-1, 6))
        self.missions += 1
        entry: dict[str, Any] = {"mission": self.missions, "steps": len(steps),
                                 "replans": self._replans}
        self._replans = 0
        self._kept = None
        self.kept_check = None
        if self.cfg.method == "live":
            entry.update(self._learn_live(steps))
        else:
            entry.update(self._learn_model())
        self._surprise.planned(self._mean_model.rates.expected_sum_rate
                               if self._mean_model is not None else None, 0)
        self.log.append(entry)
        return entry

    def replay(self, measured: list[np.ndarray]) -> None:
        """Learn from recorded missions (:attr:`measured` of another learner), in order."""
        for steps in measured:
            for row in np.asarray(steps, dtype=float).reshape(-1, 6):
                self.observe(*(int(v) for v in row[:5]), float(row[5]))
            self.end_mission()

    def network(self) -> QNetwork:
        """The Q-network to keep and save, fitted to the plan of the mean belief (cached).

        A new object after each mission, never modified once returned. After the fit,
        :attr:`kept_check` says whether its greedy mission on the believed map is within
        ``keep_tolerance`` of the plan; if it is not, the network is the best one found
        and must not be presented as adapted.
        """
        if self._kept is None:
            if self.missions == 0:
                self._kept = self._network
            elif self.cfg.method == "live":
                self._kept = self._network
                model = model_with_rates(self.nominal, self.belief.rate_map())
                plan = solve(model)
                share, data, returned = greedy_share(model, self._kept, self.metadata,
                                                     plan.optimal_data)
                self.kept_check = KeptCheck(plan.optimal_data, data, returned,
                                            self.cfg.keep_tolerance,
                                            [{"stage": "live", "steps": 0, "share": share}])
            else:
                start = time.perf_counter()
                self._network, self.kept_check = self._fit(self._mean_model,
                                                           copy.deepcopy(self._network))
                self.log[-1].update({"fit": self.kept_check.share,
                                     "fit_within_tolerance": self.kept_check.within_tolerance,
                                     "fit_stages": self.kept_check.stages,
                                     "fit_s": round(time.perf_counter() - start, 2)})
                self._kept = self._network
        return self._kept

    def weights(self) -> dict[str, torch.Tensor]:
        """A copy of the parameters of :meth:`network`."""
        return q_state(self.network())

    def final_policy(self):
        """``act(point, spent)`` of the kept network, greedy under the shield."""
        return QPolicy(self.network(), self.nominal, self.metadata).act

    def _learn_model(self, explore: bool = True) -> dict[str, Any]:
        """Plan on the belief: optimistic if that promises more, else on the mean map.

        Only between missions (``explore``): within a mission exploring costs the mission.
        """
        self._mean_model = model_with_rates(self.nominal, self.belief.rate_map())
        bold_model = model_with_rates(self.nominal, self.belief.rate_map(self.cfg.beta))
        mean_plan, bold_plan = solve(self._mean_model), solve(bold_model)
        explore = explore and bold_plan.optimal_data > (1.0 + self.cfg.explore_margin) * \
            mean_plan.optimal_data
        self._plan = bold_plan if explore else mean_plan
        return {"explore": bool(explore), "planned_mean": mean_plan.optimal_data,
                "planned_optimistic": bold_plan.optimal_data,
                "offset_db": self.belief.fit_offset()}

    def _fit(self, model: MissionModel, network: QNetwork) -> tuple[QNetwork, KeptCheck]:
        """Fit ``network`` to the optimal plan of ``model`` until it flies it (or say not)."""
        cfg = self.cfg
        plan = solve(model)
        settings = FitSettings(steps=cfg.fit_steps, batch=cfg.fit_batch, lr=cfg.fit_lr,
                               stop_share=cfg.fit_target, tolerance=cfg.keep_tolerance,
                               advantage_weight=cfg.advantage_weight, stages=cfg.fit_stages)

        def trainer(net: QNetwork) -> tuple[QNetwork, str, int]:
            return self._fit_dqn(model, net, plan.optimal_data)
        return fit_to_plan(model, network, plan, self.metadata, self.encode, self.rng,
                           settings, first_stage=trainer if cfg.method == "dqn" else None)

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

    def _learn_live(self, steps: list[tuple]) -> dict[str, Any]:
        """Model-free: n-step double DQN on every transition flown so far."""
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
