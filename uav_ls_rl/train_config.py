# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Training configurations: the hyperparameters, the presets, the command line and YAML files.

:class:`DqnConfig` holds every hyperparameter of one run (CleanRL style: one frozen
dataclass), :data:`DEFAULT`, :data:`PAPER` and :data:`FINE` are the presets. This module
imports no torch: printing, checking or building a configuration loads no network code.

Every field of :class:`DqnConfig` can be set, by ``--set FIELD=VALUE`` or by a YAML
mapping ``FIELD: VALUE`` (``--config FILE.yaml``). The set of fields, their types and
their defaults come from the dataclass itself, so a field added there is settable here
with no further change. Values are checked for type and range (every integer within
``limits.TRAINING_INT_RANGES``); an unknown field or a bad value is a one-line
:class:`UserError`. :func:`check_training` then checks the whole configuration against
the scenario (the network's shape, the memory estimate) before anything is allocated.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uav_ls_rl.env import OBSERVATION_ENCODINGS, RewardConfig
from uav_ls_rl.errors import UserError
from uav_ls_rl.files import load_user_yaml, parse_user_yaml, shown_path
from uav_ls_rl.limits import TRAINING_INT_RANGES, quoted
from uav_ls_rl.mission import MissionModel

PRESETS = ("default", "paper", "fine")
#: Grids with at least this many points per axis train with the ``fine`` preset by default.
FINE_GRID_POINTS = 21


@dataclass(frozen=True)
class DqnConfig:
    """Every hyperparameter of one training run (see :data:`DEFAULT` and :data:`PAPER`)."""

    preset: str = "default"
    encoding: str = "onehot"          # network input, see uav_ls_rl.env.encode_observation
    hidden: tuple[int, ...] = (100, 100)
    dueling: bool = False             # value + advantage heads (uav_ls_rl.policy.QNetwork)
    shield: bool = True               # battery shield as action mask, acting and bootstrap
    num_envs: int = 32                # missions stepped together
    gamma: float = 1.0                # the objective is the undiscounted collected data
    n_step: int = 32                  # n-step returns
    n_step_cut: bool = True           # cut n-step returns at exploratory actions
    double_dqn: bool = True
    exploring_starts: float = 0.75    # fraction of missions started in a random feasible state
    spot_starts: float = 0.25         # fraction of those started on a landing spot
    route_share: float = 0.0          # fraction of the missions from the start that first
    #                                   fly the shortest route to a random landing spot
    learning_rate: float = 1e-3
    adam_eps: float = 1e-8
    batch_size: int = 256
    buffer_size: int = 200_000        # transitions
    learning_starts: int = 2_000      # transitions in the buffer before the first update
    gradient_steps: int = 4           # per batched env step
    target_update_steps: int = 100    # gradient steps between hard target-network copies
    huber_delta: float = 1.0
    max_grad_norm: float = 10.0
    eps_start: float = 1.0            # epsilon = end + (start - end) exp(-episode / decay)
    eps_end: float = 0.02
    eps_decay_episodes: float = 600.0
    # Rewards, in units of the largest expected data one step can collect (x 1/divisor).
    reward_divisor: float = 10.0
    grid_reward_scale: bool = False   # divisor x cells/10 on grids finer than 11 x 11
    curriculum: bool = False          # train coarser grids of the scenario first
    coarse_true_spots: bool = False   # curriculum's coarse grids: spots at true positions
    #                                   (False: snapped to the coarse points)
    coarse_shift: bool = False        # curriculum's coarse grids: origin moved onto the spots
    coarse_fine_attempts: int = 0     # last coarse grid: train until this many candidates
    #                                   (its seed counts) reach its optimum, seed the asked
    #                                   grid from the one that flies it best (0: off)
    coarse_plan_share: float = 0.0    # curriculum's coarse grids: missions flown by that
    #                                   grid's optimal plan (0: none)
    last_plan_share: float = 0.0      # curriculum's last stage: missions flown by the
    #                                   asked grid's optimal plan (0: none)
    off_grid_penalty: float = 0.0
    failed_return_penalty: float = 0.0
    landing_bonus: float = 0.0
    eval_every_episodes: int = 100    # greedy check with expected rates
    stall_episodes: int = 0           # curriculum's last stage: escape after this many
    #                                   missions without a better greedy mission (0: never)
    torch_threads: int = 1

    def to_dict(self) -> dict[str, Any]:
        """Plain values for the weights metadata and checkpoints."""
        out = dataclasses.asdict(self)
        out["hidden"] = list(self.hidden)
        return out


#: Our best configuration.
DEFAULT = DqnConfig()

#: The paper's Algorithm 1 as written (values it does not state are ours: docs/training.md).
PAPER = DqnConfig(
    preset="paper", encoding="paper", shield=False, num_envs=16, gamma=0.99, n_step=1,
    n_step_cut=False, double_dqn=False, exploring_starts=0.0, spot_starts=0.0,
    learning_rate=1e-4, batch_size=32, gradient_steps=1, buffer_size=100_000,
    learning_starts=1_000, target_update_steps=1_000, eps_start=1.0, eps_end=0.01,
    eps_decay_episodes=5_000.0, reward_divisor=1.0, off_grid_penalty=1.0,
    failed_return_penalty=100.0, landing_bonus=10.0,
)


#: Fine grids: grid-independent input, Q-values in the units of the 11 x 11 grid, curriculum
#: on coarse grids shifted onto the landing spots, a quarter of each coarse stage's missions
#: flown by that grid's optimal plan (docs/training.md, "Stalls in the last stage"). The last
#: stage learns the asked grid on its own: its plan missions (``last_plan_share``) would
#: show it the very optimum that its stop and every report are measured against.
FINE = dataclasses.replace(DEFAULT, preset="fine", encoding="fourier", grid_reward_scale=True,
                           curriculum=True, coarse_shift=True, coarse_plan_share=0.25)


def preset(name: str) -> DqnConfig:
    """The configuration of a named preset."""
    return {"default": DEFAULT, "paper": PAPER, "fine": FINE}[name]


def auto_preset(model: MissionModel) -> str:
    """The preset for a scenario when none is named: ``fine`` from FINE_GRID_POINTS up."""
    return "fine" if model.n >= FINE_GRID_POINTS else "default"


def config_from_dict(values: dict[str, Any]) -> DqnConfig:
    """Rebuild a configuration stored by :meth:`DqnConfig.to_dict` (checkpoints)."""
    known = {f.name for f in dataclasses.fields(DqnConfig)}
    kwargs = {k: v for k, v in values.items() if k in known}
    kwargs["hidden"] = tuple(kwargs.get("hidden", DEFAULT.hidden))
    return DqnConfig(**kwargs)


def reward_scale(model: MissionModel, cfg: DqnConfig) -> float:
    """Reward per bit/Hz: the best single step's expected data is ``1 / reward_divisor``."""
    best_step = float(model.collected(np.arange(model.num_points)).max())
    divisor = cfg.reward_divisor
    if cfg.grid_reward_scale:   # a mission of k times the steps: rewards 1/k, same Q-values
        divisor *= max(1.0, (model.n - 1) / 10.0)
    return 1.0 / (best_step * divisor) if best_step > 0 else 1.0


def reward_config(model: MissionModel, cfg: DqnConfig) -> RewardConfig:
    """The environment's rewards: scaled data plus the preset's penalties and bonus."""
    return RewardConfig(scale=reward_scale(model, cfg), off_grid_penalty=cfg.off_grid_penalty,
                        failed_return_penalty=cfg.failed_return_penalty,
                        landing_bonus=cfg.landing_bonus)


#: Fields that are fractions in [0, 1].
_FRACTIONS = {"exploring_starts", "spot_starts", "route_share", "eps_start", "eps_end",
              "coarse_plan_share", "last_plan_share"}
#: Numeric fields that may be 0 (every other number must be positive).
_MAY_BE_ZERO = {"off_grid_penalty", "failed_return_penalty",
                "landing_bonus"} | _FRACTIONS


def field_names() -> tuple[str, ...]:
    """The settable fields, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(DqnConfig))


def _check(name: str, value: Any, default: Any, source: str) -> Any:
    """``value`` converted to the type of the field's default, or a one-line UserError."""
    def fail(reason: str) -> UserError:
        return UserError(f"{source}: {name}: {reason}")

    shown = quoted(value)

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise fail(f"must be true or false, got {shown}")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise fail(f"must be a string, got {shown}")
        if name == "encoding" and value not in OBSERVATION_ENCODINGS:
            raise fail(f"must be one of {', '.join(OBSERVATION_ENCODINGS)}, got {shown}")
        if name == "preset" and value not in PRESETS:
            raise fail(f"must be one of {', '.join(PRESETS)}, got {shown}")
        return value
    if isinstance(default, tuple):
        if (not isinstance(value, (list, tuple)) or not value
                or not all(type(v) is int and v > 0 for v in value)):
            raise fail(f"must be a non-empty list of positive integers, got {shown}")
        return tuple(value)
    if isinstance(value, str) and isinstance(default, float):
        try:                  # YAML 1.1 reads 1e-3 (no dot) as a string
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(f"must be a number, got {shown}")
    if isinstance(default, int):
        if not isinstance(value, int):
            raise fail(f"must be an integer, got {shown}")
        low, high = TRAINING_INT_RANGES[name]
        if not low <= value <= high:
            raise fail(f"must be in {low:,}..{high:,}, got {shown}")
        return value
    elif not math.isfinite(value):
        raise fail(f"must be finite, got {shown}")
    if name in _FRACTIONS and not 0 <= value <= 1:
        raise fail(f"must be in [0, 1], got {shown}")
    if name == "gamma" and not 0 < value <= 1:
        raise fail(f"must be in (0, 1], got {shown}")
    if name in _MAY_BE_ZERO and value < 0:
        raise fail(f"must not be negative, got {shown}")
    if name not in _MAY_BE_ZERO and not value > 0:
        raise fail(f"must be positive, got {shown}")
    return type(default)(value)


def parse_assignments(assignments: list[str]) -> dict[str, Any]:
    """``["n_step=8", "hidden=[64, 64]"]`` as a mapping; values are read as YAML scalars."""
    values: dict[str, Any] = {}
    for text in assignments:
        name, sep, raw = text.partition("=")
        if not sep or not name.strip():
            raise UserError(f"--set {quoted(text)}: expected FIELD=VALUE")
        values[name.strip()] = (parse_user_yaml(raw, f"--set {quoted(name.strip())}")
                                if raw.strip() else "")
    return values


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The mapping of a ``--config`` YAML file (a one-line UserError if it is not one).

    Read by :func:`uav_ls_rl.files.load_user_yaml`, within the limits of every user file.
    """
    data = load_user_yaml(path, "config file")
    if data is None:
        return {}
    if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
        raise UserError(f"{shown_path(path)}: must be a mapping of DqnConfig fields to values")
    return data


def refuse_unknown(source: str, values: dict[str, Any], known: tuple[str, ...],
                   fields: str) -> None:
    """A one-line UserError naming the first of ``values`` not in ``known`` (and a close one)."""
    unknown = sorted(set(values) - set(known))
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), known, n=1)
        hint = f", did you mean {close[0]!r}?" if close else ""
        raise UserError(f"{source}: unknown field {quoted(unknown[0])}{hint} (the {fields}, "
                        f"as --print-config shows them)")


def build_config(preset_name: str | None, layers: list[tuple[str, dict[str, Any]]]) -> DqnConfig:
    """The preset (``default`` if None) with each ``(source, values)`` layer applied in order.

    A layer may name the base preset with ``preset`` (it must agree with ``preset_name``
    and any earlier layer); the base is chosen first, then every other value applied.
    """
    chosen = preset_name
    for source, values in layers:
        refuse_unknown(source, values, field_names(), "DqnConfig fields")
        if "preset" in values:
            name = _check("preset", values["preset"], "default", source)
            if chosen is not None and name != chosen:
                raise UserError(f"{source}: preset {name!r} contradicts the preset "
                                f"{chosen!r} given before")
            chosen = name
    base = preset(chosen or "default")
    changes = {name: _check(name, value, getattr(base, name), source)
               for source, values in layers for name, value in values.items()
               if name != "preset"}
    cfg = dataclasses.replace(base, **changes)
    if cfg.learning_starts > cfg.buffer_size:
        raise UserError(f"learning_starts: {cfg.learning_starts:,} is above buffer_size "
                        f"{cfg.buffer_size:,}: the buffer would never hold enough to learn")
    return cfg


def check_training(cfg: DqnConfig, model) -> None:
    """Refuse, before anything is allocated or written, a run that could not end well.

    The network must be one the loader reads back (:func:`network_shape.check_network_shape`,
    the one rule for both), a one-hot input must fit its table, and replay, batch,
    missions, n-step and network together must fit the memory estimate of
    :func:`limits.check_training_memory`. Each refusal is one line naming the key.
    """
    from uav_ls_rl.env import base_encoding, observation_size
    from uav_ls_rl.limits import check_onehot, check_training_memory
    from uav_ls_rl.network_shape import check_network_shape, parameter_count

    if base_encoding(cfg.encoding) == "onehot":
        check_onehot(model)
    obs_size = observation_size(model, cfg.encoding)
    try:
        check_network_shape(obs_size, cfg.hidden, dueling=cfg.dueling)
    except ValueError as exc:
        raise UserError(f"hidden: {exc}: no loader would read the weights") from None
    check_training_memory(cfg, obs_size, parameter_count(obs_size, cfg.hidden,
                                                         dueling=cfg.dueling),
                          len(model.scenario.users_m))
    _check_rewards(cfg, model)


def _check_rewards(cfg: DqnConfig, model) -> None:
    """Refuse rewards so large that returns or Q-values would overflow float32."""
    from uav_ls_rl.limits import MAX_STEP_REWARD

    best_step = float(model.collected(np.arange(model.num_points)).max())
    rewards = {"reward_divisor": reward_scale(model, cfg) * best_step,
               "off_grid_penalty": cfg.off_grid_penalty,
               "failed_return_penalty": cfg.failed_return_penalty,
               "landing_bonus": cfg.landing_bonus}
    for key, reward in rewards.items():
        if not reward <= MAX_STEP_REWARD:
            raise UserError(f"{key}: gives a reward of {reward:.3g} per step, above the "
                            f"limit {MAX_STEP_REWARD:g} (returns and Q-values would "
                            f"overflow)")


def config_yaml(cfg: DqnConfig) -> str:
    """A configuration as the YAML that ``--config`` reads back."""
    import yaml
    return yaml.safe_dump(cfg.to_dict(), sort_keys=False, default_flow_style=None)
