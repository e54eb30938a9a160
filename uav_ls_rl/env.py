# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Gymnasium environment and a batched environment over the rules of :mod:`uav_ls_rl.mission`.

:class:`BatchedMissionEnv` steps ``num_envs`` missions at once with numpy; :class:`UavLsEnv`
is the single-mission Gymnasium view of the same object, so both follow one implementation
of the rules by construction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from uav_ls_rl import features
from uav_ls_rl.mission import NUM_ACTIONS, MissionModel
from uav_ls_rl.scenario import Scenario

BASE_ENCODINGS = ("paper", "onehot", "fourier")
#: A base encoding's name with this suffix adds the battery's phase (:func:`phase_columns`).
PHASE_SUFFIX = "_phase"
OBSERVATION_ENCODINGS = BASE_ENCODINGS + tuple(e + PHASE_SUFFIX for e in BASE_ENCODINGS)
PHASE_SIZE = 2


def base_encoding(encoding: str) -> str:
    """The encoding without its phase columns (``onehot_phase`` -> ``onehot``)."""
    return encoding[:-len(PHASE_SUFFIX)] if encoding.endswith(PHASE_SUFFIX) else encoding


def phase_columns(model: MissionModel, spent: np.ndarray) -> np.ndarray:
    """The battery's phase ``(N, 2)``: spare units over a flying step's, and "no spare".

    Flying steps left drop by one every ``flight_units`` spent; a plan that rests and then
    leaves with the battery used to the last unit leaves at one battery level in every
    ``flight_units / landed_units``, a rule that the battery fraction alone spreads over
    many levels a network must tell apart. The second column is 1 where a landed step now
    costs a flying step.
    """
    energy = model.energy
    spare = energy.spare_units(np.atleast_1d(spent))
    return np.column_stack([spare / energy.flight_units,
                            spare < energy.landed_units]).astype(np.float32)


def observation_size(model: MissionModel, encoding: str) -> int:
    """Length of the observation vector for an encoding."""
    if encoding.endswith(PHASE_SUFFIX) and base_encoding(encoding) in BASE_ENCODINGS:
        return observation_size(model, base_encoding(encoding)) + PHASE_SIZE
    if encoding == "paper":
        return 4
    if encoding == "onehot":
        return model.num_points + 2
    if encoding == "fourier":
        return features.SIZE
    raise ValueError(f"unknown observation encoding {encoding!r}; "
                     f"choose from {', '.join(OBSERVATION_ENCODINGS)}")


def encode_observation(model: MissionModel, point: np.ndarray, spent: np.ndarray,
                       encoding: str) -> np.ndarray:
    """Network input for missions at ``point`` with ``spent`` battery units, ``(N, size)``.

    ``paper``: ``(x, y, battery, landing-spot flag)`` scaled to [0, 1], the paper's input.
    ``onehot``: a one-hot grid position, then battery fraction and landing-spot flag.
    ``fourier``: the grid-independent features of :mod:`uav_ls_rl.features`.
    ``<base>_phase``: the base encoding, then :func:`phase_columns`.
    """
    if encoding.endswith(PHASE_SUFFIX):
        base = encode_observation(model, point, spent, base_encoding(encoding))
        return np.concatenate([base, phase_columns(model, spent)], axis=1)
    if encoding == "fourier":
        return features.encode(model, point, spent)
    point = np.atleast_1d(np.asarray(point))
    battery = np.clip(model.energy.remaining_j(np.atleast_1d(spent)) / model.energy.battery_j,
                      0.0, 1.0)
    flag = model.is_landing_spot[point].astype(np.float32)
    if encoding == "paper":
        size = model.scenario.size_m
        xy = model.points_m[point] / size
        return np.column_stack([xy, battery, flag]).astype(np.float32)
    out = np.zeros((len(point), observation_size(model, encoding)), dtype=np.float32)
    out[np.arange(len(point)), point] = 1.0
    out[:, -2] = battery
    out[:, -1] = flag
    return out


@dataclass(frozen=True)
class RewardConfig:
    """Reward = ``scale`` x collected data of the step, plus optional shaping terms."""

    scale: float = 1.0
    off_grid_penalty: float = 0.0        # subtracted for a move that would leave the grid
    failed_return_penalty: float = 0.0   # subtracted once, when a mission ends away from final
    landing_bonus: float = 0.0           # added once per mission, at the first landed step


class BatchedMissionEnv:
    """``num_envs`` independent missions stepped together (no automatic reset).

    ``rates="sampled"`` draws the fading of docs/model.md on every step (training, ROS channel);
    ``rates="expected"`` uses ``E[R_k]`` (evaluation).
    """

    def __init__(self, model: MissionModel | Scenario, num_envs: int = 1, *,
                 rates: str = "sampled", encoding: str = "onehot",
                 rewards: RewardConfig = RewardConfig(), seed: int | None = None):
        """Create ``num_envs`` missions at the start of the scenario."""
        if rates not in ("sampled", "expected"):
            raise ValueError("rates must be 'sampled' or 'expected'")
        self.model = model if isinstance(model, MissionModel) else MissionModel(model)
        self.num_envs = num_envs
        self.rates = rates
        self.encoding = encoding
        self.obs_size = observation_size(self.model, encoding)
        self.rewards = rewards
        self.rng = np.random.default_rng(seed)
        self.point = np.full(num_envs, self.model.start, dtype=np.int64)
        self.spent = np.zeros(num_envs, dtype=np.int64)
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.landed_steps = np.zeros(num_envs, dtype=np.int64)
        self.collected = np.zeros(num_envs)
        self.landed = np.zeros(num_envs, dtype=bool)
        self.done = np.zeros(num_envs, dtype=bool)

    def reset(self, mask: np.ndarray | None = None, seed: int | None = None) -> np.ndarray:
        """Put the missions selected by ``mask`` (all by default) back at the start."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask)
        self.point[mask] = self.model.start
        for array in (self.spent, self.steps, self.landed_steps, self.collected):
            array[mask] = 0
        self.landed[mask] = False
        self.done[mask] = self.model.energy.exhausted(self.spent[mask])
        return self.observe()

    def observe(self) -> np.ndarray:
        """Encode the current observations, ``(num_envs, obs_size)`` float32."""
        return encode_observation(self.model, self.point, self.spent, self.encoding)

    def safe_action_mask(self) -> np.ndarray:
        """Return the battery shield for every mission, ``(num_envs, 9)`` bool.

        As :meth:`MissionModel.shield_mask`: never all false, as maskable algorithms need.
        """
        return self.model.shield_mask(self.point, self.spent)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step every mission that is not done; returns ``(obs, reward, terminated, info)``.

        ``terminated[i]`` is true on the step that ends mission ``i``; ``info`` holds per-mission
        ``data`` (collected this step), ``off_grid``, ``landed`` and ``returned`` arrays.
        """
        actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)
        if ((actions < 0) | (actions >= NUM_ACTIONS)).any():
            raise ValueError("actions must be integers 0..8")
        live = ~self.done
        model = self.model
        point, spent, landed, off_grid = model.step(self.point, self.spent, actions)
        point = np.where(live, point, self.point)
        spent = np.where(live, spent, self.spent)
        landed &= live
        off_grid &= live
        if self.rates == "sampled":
            data = model.step_s * model.rates.sample_rates(self.rng, point).sum(axis=1)
        else:
            data = model.collected(point)
        data = np.where(live, data, 0.0)
        first_landing = landed & (self.landed_steps == 0)
        self.point, self.spent = point, spent
        self.steps += live
        self.landed_steps += landed
        self.collected += data
        self.landed = landed
        terminated = live & model.energy.exhausted(spent)
        self.done |= terminated
        returned = point == model.final
        cfg = self.rewards
        reward = (cfg.scale * data - cfg.off_grid_penalty * off_grid
                  + cfg.landing_bonus * first_landing
                  - cfg.failed_return_penalty * (terminated & ~returned))
        info = {"data": data, "off_grid": off_grid, "landed": landed, "returned": returned}
        return self.observe(), reward, terminated, info


class UavLsEnv(gym.Env):
    """One mission as a Gymnasium environment (``Discrete(9)`` actions, ``Box`` observations).

    ``action_masks()`` gives the battery shield, in the convention of sb3-contrib's
    maskable algorithms.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario: Scenario | MissionModel, *, rates: str = "sampled",
                 encoding: str = "onehot", rewards: RewardConfig = RewardConfig()):
        """Wrap a batch of one mission."""
        super().__init__()
        self.batch = BatchedMissionEnv(scenario, 1, rates=rates, encoding=encoding,
                                       rewards=rewards)
        self.model = self.batch.model
        self.action_space = gym.spaces.Discrete(NUM_ACTIONS)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (self.batch.obs_size,), np.float32)

    def _info(self) -> dict[str, Any]:
        b = self.batch
        return {"point_m": b.model.points_m[b.point[0]].tolist(),
                "battery_j": float(b.model.energy.remaining_j(b.spent[0])),
                "landed": bool(b.landed[0]), "collected_data": float(b.collected[0]),
                "returned": bool(b.point[0] == b.model.final)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a new mission at ``start_m``."""
        super().reset(seed=seed)
        obs = self.batch.reset(seed=int(self.np_random.integers(2 ** 63)))
        return obs[0], self._info()

    def step(self, action):
        """Fly one step; the episode terminates when the battery is exhausted."""
        if self.batch.done[0]:
            raise RuntimeError("step() called on a finished mission; call reset()")
        obs, reward, terminated, _ = self.batch.step(np.array([int(action)]))
        return obs[0], float(reward[0]), bool(terminated[0]), False, self._info()

    def action_masks(self) -> np.ndarray:
        """Actions the battery shield allows in the current state."""
        return self.batch.safe_action_mask()[0]
