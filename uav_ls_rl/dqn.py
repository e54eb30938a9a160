# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Offline deep Q-learning of the UAV policy (the paper's Algorithm 1 and our faster variant).

CleanRL style: the hyperparameters of each preset are one frozen dataclass, and the whole
training loop is visible in one function, :func:`train`. ``paper`` is Algorithm 1 as
written: the ``(x, y, battery, landing-spot flag)`` input, experience replay, a target
network, exponentially decaying epsilon-greedy, one-step targets and the paper's rewards
(sum rate, out-of-grid and failed-return penalties, a one-off landing reward), shield off.
``default`` adds what makes it reach the dynamic-programming optimum fast: a one-hot grid
position input, the battery shield as an action mask (in acting *and* in the bootstrap
max), 32-step returns cut at exploratory actions, double DQN, exploring starts (random
feasible grid point and battery level, a quarter of them on landing spots), undiscounted
returns, rewards scaled to O(1) and four gradient updates per batched environment step.

``fine`` is for grids finer than the paper's (chosen automatically from
:data:`FINE_GRID_POINTS` points per axis up): the grid-independent ``fourier`` input of
:mod:`uav_ls_rl.features`, rewards scaled with the grid and a coarse-to-fine curriculum
(:mod:`uav_ls_rl.curriculum`).

Training uses sampled fading (``BatchedMissionEnv(rates="sampled")``); the greedy checks
fly the mission with expected rates (:func:`uav_ls_rl.mission.fly`). The weights with the
best greedy mission so far are the ones written to ``policy.pt``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from uav_ls_rl import __version__, features
from uav_ls_rl.env import BatchedMissionEnv, RewardConfig, observation_size
from uav_ls_rl.mission import NUM_ACTIONS, MissionModel, MissionResult, fly
from uav_ls_rl.errors import RunFailed
from uav_ls_rl.policy import QNetwork, QPolicy, check_finite_network
from uav_ls_rl.replay import NStepAccumulator, ReplayBuffer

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
    off_grid_penalty: float = 0.0
    failed_return_penalty: float = 0.0
    landing_bonus: float = 0.0
    eval_every_episodes: int = 100    # greedy check with expected rates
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


#: Fine grids: grid-independent input, Q-values in the units of the 11 x 11 grid, curriculum.
FINE = dataclasses.replace(DEFAULT, preset="fine", encoding="fourier", grid_reward_scale=True,
                           curriculum=True)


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


def torch_observation(model: MissionModel, encoding: str):
    """The trainer's torch encoder of ``encoding``: ``(point, spent) -> (N, obs_size)``.

    ``fourier`` has its own form (:class:`uav_ls_rl.features.TorchFeatures`, three
    battery-dependent columns); the others are one table look-up (:class:`TorchObservation`).
    """
    if encoding == "fourier":
        return features.TorchFeatures(model)
    return TorchObservation(model, encoding)


class TorchObservation:
    """The one-battery-column encodings of :mod:`uav_ls_rl.env`, as a table look-up in torch."""

    def __init__(self, model: MissionModel, encoding: str):
        from uav_ls_rl.env import encode_observation
        points = np.arange(model.num_points)
        full = encode_observation(model, points, np.zeros_like(points), encoding)
        self.battery_column = 2 if encoding == "paper" else observation_size(model, encoding) - 2
        full[:, self.battery_column] = 0.0
        self.table = torch.from_numpy(full)
        self.battery_units = float(model.energy.battery_units)

    def __call__(self, point: np.ndarray, spent: np.ndarray) -> torch.Tensor:
        """Observations ``(N, obs_size)`` for grid points and spent units."""
        obs = self.table[torch.from_numpy(np.asarray(point, dtype=np.int64))].clone()
        battery = (self.battery_units - np.asarray(spent, dtype=np.float32)) / self.battery_units
        obs[:, self.battery_column] = torch.from_numpy(
            np.clip(battery, 0.0, 1.0).astype(np.float32))
        return obs


def sample_feasible_states(model: MissionModel, rng: np.random.Generator, count: int,
                           spot_fraction: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Exploring starts: uniform feasible states (grid point, battery level).

    From each, the final point is still reachable and another step can start.
    ``spot_fraction`` of them start on a landing spot (the observation's flag tells the
    agent where those are), where the long landed rests need their values learned.
    """
    points = np.empty(0, dtype=np.int64)
    spent = np.empty(0, dtype=np.int64)
    spots = np.flatnonzero(model.is_landing_spot)
    while len(points) < count:
        p = rng.integers(0, model.num_points, size=2 * count + 8)
        if len(spots) and spot_fraction > 0:
            on_spot = rng.random(len(p)) < spot_fraction
            p[on_spot] = rng.choice(spots, size=int(on_spot.sum()))
        s = rng.integers(0, model.energy.last_spent + 1, size=2 * count + 8)
        ok = model.can_return(p, s) & ~model.energy.exhausted(s)
        points, spent = np.concatenate([points, p[ok]]), np.concatenate([spent, s[ok]])
    return points[:count], spent[:count]


def greedy_mission(model: MissionModel, network: QNetwork, encoding: str,
                   shield: bool) -> MissionResult:
    """Fly the greedy policy of ``network`` with expected rates (the evaluation mission).

    It chooses with :meth:`QPolicy.act`, so the trainer's checks fly exactly what
    ``evaluate`` and ``policy_node`` fly.
    """
    policy = QPolicy(network, model, {"encoding": encoding})
    return fly(model, lambda point, spent: policy.act(point, spent, shield=shield))


@dataclass
class TrainState:
    """Everything a run needs to continue after a checkpoint."""

    q_network: QNetwork
    target_network: QNetwork
    optimizer: torch.optim.Optimizer
    buffer: ReplayBuffer
    rng: np.random.Generator
    episodes: int = 0
    env_steps: int = 0
    gradient_steps: int = 0
    wall_s: float = 0.0
    best_ratio: float = -math.inf               # of the kept weights; 0 if it failed to return
    best_score: float = -math.inf
    best_state: dict[str, torch.Tensor] | None = None
    best_result: dict[str, Any] | None = None
    first_ratio_99_s: float | None = None       # wall-clock when greedy first reached 99%
    first_ratio_99_episode: int | None = None
    metrics: list[tuple] = field(default_factory=list)      # per finished mission
    greedy: list[tuple] = field(default_factory=list)       # per greedy check
    stage_start_episode: int = 0                # epsilon counts episodes from here
    stages: list[tuple] = field(default_factory=list)       # coarse stages (curriculum)


METRIC_COLUMNS = ("episode", "env_steps", "wall_s", "start", "collected_data", "steps",
                  "epsilon", "loss")
GREEDY_COLUMNS = ("episode", "env_steps", "wall_s", "collected_data", "ratio", "returned")


def new_state(model: MissionModel, cfg: DqnConfig, seed: int) -> TrainState:
    """Fresh networks, optimizer and buffer for a run."""
    torch.manual_seed(seed)
    q_network = QNetwork(observation_size(model, cfg.encoding), cfg.hidden,
                         dueling=cfg.dueling)
    target = copy.deepcopy(q_network)
    try:   # the fused CPU kernel is ~20% faster per step than the default
        optimizer = torch.optim.Adam(q_network.parameters(), lr=cfg.learning_rate,
                                     eps=cfg.adam_eps, fused=True)
    except (RuntimeError, TypeError):
        optimizer = torch.optim.Adam(q_network.parameters(), lr=cfg.learning_rate,
                                     eps=cfg.adam_eps)
    return TrainState(q_network, target, optimizer, ReplayBuffer(cfg.buffer_size),
                      np.random.default_rng(seed))


def epsilon_at(cfg: DqnConfig, episode: int) -> float:
    """Exponentially decaying exploration rate."""
    decay = math.exp(-episode / cfg.eps_decay_episodes)
    return cfg.eps_end + (cfg.eps_start - cfg.eps_end) * decay


def train(model: MissionModel, cfg: DqnConfig, state: TrainState, *, optimal_data: float,
          episodes: int | None = None, time_limit_s: float | None = None,
          stop_ratio: float | None = None,
          progress: Callable[..., None] | None = None,
          between_steps: Callable[[TrainState], str | None] | None = None) -> str:
    """Run Algorithm 1 (with ``cfg``'s extensions) until a budget is spent.

    Budgets: ``episodes`` (total finished missions, counted over resumes), ``time_limit_s``
    (this call's wall-clock) and ``stop_ratio`` (stop once the greedy mission collects this
    fraction of ``optimal_data``). Returns why it stopped: ``"episodes"``, ``"time"``,
    ``"ratio"`` or ``"interrupted"`` (Ctrl-C; ``state`` is consistent and can be saved).
    ``between_steps(state)`` runs before each batched step, where ``state`` is consistent
    (periodic checkpoints, stop requests): a reason it returns stops training with it.
    ``progress(state, epsilon, ratio)`` runs after each greedy check.

    This is one grid's loop; a configuration with ``curriculum`` trains through
    :func:`uav_ls_rl.curriculum.train`, which runs the coarser grids first and then this.
    """
    if cfg.curriculum:
        raise ValueError("a curriculum configuration trains through curriculum.train, "
                         "which runs its coarse stages before this grid")
    torch.set_num_threads(cfg.torch_threads)
    rng = state.rng
    q_net, target_net, optimizer, buffer = (state.q_network, state.target_network,
                                            state.optimizer, state.buffer)
    encode = torch_observation(model, cfg.encoding)
    env = BatchedMissionEnv(model, cfg.num_envs, rates="sampled", encoding=cfg.encoding,
                            rewards=reward_config(model, cfg), seed=int(rng.integers(2 ** 63)))
    nstep = NStepAccumulator(cfg.num_envs, cfg.n_step, cfg.gamma)
    all_safe = np.ones((cfg.num_envs, NUM_ACTIONS), dtype=bool)

    def reset(mask: np.ndarray) -> np.ndarray:
        """Restart finished missions: at the start, or (exploring starts) anywhere feasible."""
        env.reset(mask)
        explore = mask & (rng.random(cfg.num_envs) < cfg.exploring_starts)
        if explore.any():
            env.point[explore], env.spent[explore] = sample_feasible_states(
                model, rng, int(explore.sum()), cfg.spot_starts)
        return explore

    explored = reset(np.ones(cfg.num_envs, dtype=bool))
    start_time = time.perf_counter()
    base_wall = state.wall_s
    last_loss = float("nan")
    next_eval = (state.episodes // cfg.eval_every_episodes + 1) * cfg.eval_every_episodes
    reason = "episodes"
    try:
        while True:
            elapsed = time.perf_counter() - start_time
            state.wall_s = base_wall + elapsed
            if episodes is not None and state.episodes >= episodes:
                reason = "episodes"
                break
            if time_limit_s is not None and elapsed >= time_limit_s:
                reason = "time"
                break
            if between_steps is not None:
                stop = between_steps(state)
                if stop is not None:
                    reason = stop
                    break

            # Act: epsilon-greedy among the actions the shield allows.
            epsilon = epsilon_at(cfg, state.episodes - state.stage_start_episode)
            point, spent = env.point.copy(), env.spent.copy()
            safe = model.shield_mask(point, spent) if cfg.shield else all_safe
            with torch.inference_mode():
                q = q_net(encode(point, spent)).numpy()
            greedy = np.where(safe, q, -np.inf).argmax(axis=1)
            random_action = (rng.random(safe.shape) * safe).argmax(axis=1)  # uniform in safe
            explore = rng.random(cfg.num_envs) < epsilon
            action = np.where(explore, random_action, greedy)
            _, reward, terminated, _ = env.step(action)
            state.env_steps += cfg.num_envs

            # Store n-step transitions.
            done_transitions = nstep.push(point, spent, action, reward, env.point, env.spent,
                                          terminated, explore & (action != greedy)
                                          if cfg.n_step_cut else None)
            if done_transitions is not None:
                buffer.add(*done_transitions)

            # Learn: double DQN, bootstrap max over shielded actions only.
            if buffer.size >= cfg.learning_starts:
                for _ in range(cfg.gradient_steps):
                    batch = buffer.sample(rng, cfg.batch_size)
                    obs = encode(batch["point"], batch["spent"])
                    next_obs = encode(batch["next_point"], batch["next_spent"])
                    if cfg.shield:
                        next_mask = torch.from_numpy(
                            model.shield_mask(batch["next_point"], batch["next_spent"]))
                    else:
                        next_mask = torch.ones(cfg.batch_size, NUM_ACTIONS, dtype=torch.bool)
                    loss = td_update(q_net, target_net, optimizer, batch, obs, next_obs,
                                     next_mask, double_dqn=cfg.double_dqn,
                                     huber_delta=cfg.huber_delta,
                                     max_grad_norm=cfg.max_grad_norm)
                    state.gradient_steps += 1
                    last_loss = float(loss)
                    if not math.isfinite(last_loss):
                        raise TrainingDiverged(
                            f"training diverged after {state.episodes} missions (the loss "
                            f"is {last_loss}: the Q-values overflow)")
                    if state.gradient_steps % cfg.target_update_steps == 0:
                        target_net.load_state_dict(q_net.state_dict())

            # Finished missions: record, restart.
            if terminated.any():
                wall = base_wall + time.perf_counter() - start_time
                for i in np.flatnonzero(terminated):
                    state.episodes += 1
                    state.metrics.append((state.episodes, state.env_steps, round(wall, 3),
                                          "explore" if explored[i] else "start",
                                          float(env.collected[i]), int(env.steps[i]),
                                          epsilon, last_loss))
                explored = np.where(terminated, reset(terminated), explored)

            # Greedy check with expected rates; keep the best weights.
            if state.episodes >= next_eval:
                next_eval = (state.episodes // cfg.eval_every_episodes + 1) \
                    * cfg.eval_every_episodes
                ratio = greedy_check(model, cfg, state, optimal_data,
                                     base_wall + time.perf_counter() - start_time)
                if progress is not None:
                    progress(state, epsilon, ratio)
                if stop_ratio is not None and ratio >= stop_ratio:
                    reason = "ratio"
                    break
    except KeyboardInterrupt:
        reason = "interrupted"
    state.wall_s = base_wall + time.perf_counter() - start_time
    if not checked_now(state):
        greedy_check(model, cfg, state, optimal_data, state.wall_s)
    return reason


def td_update(q_net: nn.Module, target_net: nn.Module, optimizer: torch.optim.Optimizer,
              batch: dict[str, np.ndarray], obs: torch.Tensor, next_obs: torch.Tensor,
              next_mask: torch.Tensor, *, double_dqn: bool = True, huber_delta: float = 1.0,
              max_grad_norm: float | None = None) -> torch.Tensor:
    """One gradient step of (double) DQN on a batch of n-step transitions; returns the loss.

    The target is ``ret + discount * Q_target(next, a*)`` with ``a*`` the best of the
    allowed actions ``next_mask`` (chosen by ``q_net`` for double DQN); a transition that
    ended the mission (discount 0) has no bootstrap. The trainer and the live learner of
    :mod:`uav_ls_rl.adapt` both learn through it.
    """
    with torch.no_grad():
        next_target = target_net(next_obs).masked_fill(~next_mask, -math.inf)
        if double_dqn:
            pick = q_net(next_obs).masked_fill(~next_mask, -math.inf).argmax(1)
            next_value = next_target.gather(1, pick[:, None])[:, 0]
        else:
            next_value = next_target.max(1).values
        discount = torch.from_numpy(batch["discount"])
        next_value = torch.where(discount > 0, next_value, 0.0)
        target = torch.from_numpy(batch["ret"]) + discount * next_value
    taken = q_net(obs).gather(1, torch.from_numpy(batch["action"])[:, None])[:, 0]
    loss = nn.functional.huber_loss(taken, target, delta=huber_delta)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if max_grad_norm is not None:
        nn.utils.clip_grad_norm_(q_net.parameters(), max_grad_norm)
    optimizer.step()
    return loss.detach()


def checked_now(state: TrainState) -> bool:
    """Whether the last greedy check was made at the state's current episode count."""
    return bool(state.greedy) and state.greedy[-1][0] == state.episodes


def greedy_check(model: MissionModel, cfg: DqnConfig, state: TrainState,
                 optimal_data: float, wall_s: float) -> float:
    """Fly the current greedy policy with expected rates; record it, keep the best weights.

    Returns its collected data as a fraction of the optimum (0 for a mission that does not
    return: a failed mission). A network that is no longer finite is never flown: it
    raises :class:`TrainingDiverged`.
    """
    check_finite(model, cfg, state, target=False)
    result = greedy_mission(model, state.q_network, cfg.encoding, cfg.shield)
    ratio = result.ratio_to(optimal_data)
    state.greedy.append((state.episodes, state.env_steps, round(wall_s, 3),
                         result.collected_data, ratio, result.returned))
    # Any returned mission beats any failed one; among failed ones, more data is better.
    score = ratio if result.returned else result.collected_data / optimal_data - 1.0
    if score > state.best_score or state.best_state is None:
        state.best_score = score
        state.best_ratio = ratio
        state.best_state = q_state(state.q_network)
        state.best_result = result.to_json()
    if ratio >= 0.99 and state.first_ratio_99_s is None:
        state.first_ratio_99_s = wall_s
        state.first_ratio_99_episode = state.episodes
    return ratio


class TrainingDiverged(RunFailed):
    """The weights or Q-values of a run are no longer finite: nothing more may be saved."""


def check_finite(model: MissionModel, cfg: DqnConfig, state: TrainState,
                 target: bool = True) -> None:
    """Raise :class:`TrainingDiverged` unless the network (and ``target``) is finite.

    The loader's own check (:func:`uav_ls_rl.policy.check_finite_network`): finite weights
    and finite Q-values on the scenario's states. Made before every greedy check and,
    with the target network, before every save.
    """
    networks = [("network", state.q_network)]
    if target:
        networks.append(("target network", state.target_network))
    for label, network in networks:
        try:
            check_finite_network(network, model, cfg.encoding)
        except ValueError as exc:
            raise TrainingDiverged(f"training diverged after {state.episodes} missions "
                                   f"({label}: {exc})") from None


def _rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """A numpy generator's state with its big integers as strings (weights_only-safe)."""
    raw = rng.bit_generator.state
    return {"bit_generator": raw["bit_generator"],
            "state": {k: str(v) for k, v in raw["state"].items()},
            "has_uint32": int(raw["has_uint32"]), "uinteger": int(raw["uinteger"])}


def _rng_from_state(saved: dict[str, Any]) -> np.random.Generator:
    rng = np.random.default_rng()
    rng.bit_generator.state = {"bit_generator": saved["bit_generator"],
                               "state": {k: int(v) for k, v in saved["state"].items()},
                               "has_uint32": saved["has_uint32"], "uinteger": saved["uinteger"]}
    return rng


def checkpoint_dict(state: TrainState, cfg: DqnConfig, scenario_hash: str) -> dict[str, Any]:
    """Everything :func:`state_from_checkpoint` needs, in weights_only-loadable types."""
    return {
        "format": "uav_ls_rl.checkpoint", "format_version": 1,
        "scenario_hash": scenario_hash, "config": cfg.to_dict(),
        "q_network": q_state(state.q_network), "target_network": q_state(state.target_network),
        "optimizer": state.optimizer.state_dict(), "buffer": state.buffer.state_dict(),
        "rng": _rng_state(state.rng), "torch_rng": torch.get_rng_state(),
        "counters": {"episodes": state.episodes, "env_steps": state.env_steps,
                     "gradient_steps": state.gradient_steps, "wall_s": state.wall_s,
                     "best_ratio": state.best_ratio, "best_score": state.best_score,
                     "first_ratio_99_s": state.first_ratio_99_s,
                     "first_ratio_99_episode": state.first_ratio_99_episode,
                     "stage_start_episode": state.stage_start_episode},
        "stages": [list(row) for row in state.stages],
        "best_state": state.best_state, "best_result": state.best_result,
        "metrics": [list(row) for row in state.metrics],
        "greedy": [list(row) for row in state.greedy],
    }


def save_checkpoint(path, state: TrainState, cfg: DqnConfig, scenario_hash: str,
                    seed: int) -> None:
    """Write :func:`checkpoint_dict` (plus the run's seed) atomically to ``path``."""
    from uav_ls_rl.files import atomic_path
    checkpoint = checkpoint_dict(state, cfg, scenario_hash)
    checkpoint["seed"] = int(seed)
    with atomic_path(path) as tmp:
        torch.save(checkpoint, tmp)


def q_state(network: nn.Module) -> dict[str, torch.Tensor]:
    """A detached copy of a network's parameters."""
    return {k: v.detach().clone() for k, v in network.state_dict().items()}


def state_from_checkpoint(model: MissionModel, saved: dict[str, Any]) -> tuple[DqnConfig,
                                                                               TrainState]:
    """Rebuild configuration and training state from :func:`checkpoint_dict`."""
    cfg = config_from_dict(saved["config"])
    state = new_state(model, cfg, 0)
    state.q_network.load_state_dict(saved["q_network"])
    state.target_network.load_state_dict(saved["target_network"])
    state.optimizer.load_state_dict(saved["optimizer"])
    state.buffer = ReplayBuffer.from_state_dict(saved["buffer"])
    state.rng = _rng_from_state(saved["rng"])
    torch.set_rng_state(saved["torch_rng"])
    counters = saved["counters"]
    state.episodes = int(counters["episodes"])
    state.env_steps = int(counters["env_steps"])
    state.gradient_steps = int(counters["gradient_steps"])
    state.wall_s = float(counters["wall_s"])
    state.best_ratio = float(counters["best_ratio"])
    state.best_score = float(counters.get("best_score", state.best_ratio))
    state.first_ratio_99_s = counters["first_ratio_99_s"]
    state.first_ratio_99_episode = counters["first_ratio_99_episode"]
    state.stage_start_episode = int(counters.get("stage_start_episode", 0))
    state.stages = [tuple(row) for row in saved.get("stages", [])]
    state.best_state = saved["best_state"]
    state.best_result = saved["best_result"]
    state.metrics = [tuple(row) for row in saved["metrics"]]
    state.greedy = [tuple(row) for row in saved["greedy"]]
    return cfg, state


def versions() -> dict[str, str]:
    """Versions recorded in the weights metadata."""
    import gymnasium
    return {"uav_ls_rl": str(__version__), "torch": str(torch.__version__),
            "numpy": str(np.__version__), "gymnasium": str(gymnasium.__version__)}


def policy_metadata(model: MissionModel, cfg: DqnConfig, state: TrainState, seed: int,
                    stopped: str, result: MissionResult, optimal_data: float) -> dict[str, Any]:
    """The metadata ``policy.pt`` keeps of a training run (``uav-ls-rl train``, sweep rows)."""
    import datetime

    scenario = model.scenario
    return {
        "scenario_hash": scenario.content_hash, "scenario_name": scenario.name,
        "scenario": scenario.to_dict(), "encoding": cfg.encoding, "shield": cfg.shield,
        "preset": cfg.preset, "config": cfg.to_dict(),
        "reward_scale": reward_scale(model, cfg), "versions": versions(),
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"),
        "training": {"seed": seed, "episodes": state.episodes, "env_steps": state.env_steps,
                     "gradient_steps": state.gradient_steps, "wall_s": state.wall_s,
                     "stopped": stopped, "greedy_collected_data": result.collected_data,
                     "greedy_returned": result.returned, "optimal_data": optimal_data,
                     "ratio": result.ratio_to(optimal_data),
                     "first_ratio_99_s": state.first_ratio_99_s,
                     "first_ratio_99_episode": state.first_ratio_99_episode},
    }
