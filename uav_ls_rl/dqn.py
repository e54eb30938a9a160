# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Offline deep Q-learning of the UAV policy (the paper's Algorithm 1 and our faster variant).

CleanRL style: the hyperparameters of each preset are one frozen dataclass
(:class:`~uav_ls_rl.train_config.DqnConfig`, with the presets in :mod:`uav_ls_rl.train_config`),
and the whole training loop is visible in one function, :func:`train`. ``paper`` is Algorithm 1 as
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
fly the mission with expected rates (:mod:`uav_ls_rl.train_checks`). The weights with the
best greedy mission so far are the ones written to ``policy.pt``. What the loop needs
around it lives beside it: the run's state and its checkpoints in
:mod:`uav_ls_rl.checkpoint`, the torch encoders in :mod:`uav_ls_rl.torch_encoding`, replay
and n-step returns in :mod:`uav_ls_rl.replay`; this module re-exports their public names.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from uav_ls_rl import __version__
from uav_ls_rl.budgets import stop_reason
from uav_ls_rl.checkpoint import (GREEDY_COLUMNS, METRIC_COLUMNS, TrainState, checkpoint_dict,
                                  new_state, q_state, save_checkpoint, state_from_checkpoint)
from uav_ls_rl.env import BatchedMissionEnv
from uav_ls_rl.mission import NUM_ACTIONS, MissionModel, MissionResult, draw_allowed
from uav_ls_rl.planner import OptimalPlan
from uav_ls_rl.policy import QNetwork
from uav_ls_rl.replay import NStepAccumulator, ReplayBuffer
from uav_ls_rl.torch_encoding import TorchObservation, torch_observation
from uav_ls_rl.train_checks import (TrainingDiverged, check_finite, checked_now, greedy_check,
                                    greedy_mission)
from uav_ls_rl.train_config import (DEFAULT, FINE, FINE_GRID_POINTS, PAPER, PRESETS,
                                    DqnConfig, auto_preset, config_from_dict, preset,
                                    reward_config, reward_scale)

__all__ = [
    "DEFAULT", "FINE", "FINE_GRID_POINTS", "GREEDY_COLUMNS", "METRIC_COLUMNS", "PAPER",
    "PRESETS", "DqnConfig", "QNetwork", "ReplayBuffer", "TorchObservation", "TrainState",
    "TrainingDiverged", "auto_preset", "check_finite", "checked_now", "checkpoint_dict",
    "config_from_dict", "epsilon_at", "greedy_check", "greedy_mission", "new_state",
    "preset", "q_state", "reward_config", "reward_scale", "sample_feasible_states",
    "save_checkpoint", "state_from_checkpoint", "td_update", "torch_observation", "train",
    "versions",
]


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


def epsilon_at(cfg: DqnConfig, episode: int) -> float:
    """Exponentially decaying exploration rate."""
    decay = math.exp(-episode / cfg.eps_decay_episodes)
    return cfg.eps_end + (cfg.eps_start - cfg.eps_end) * decay


def train(model: MissionModel, cfg: DqnConfig, state: TrainState, *, optimal_data: float,
          episodes: int | None = None, time_limit_s: float | None = None,
          stop_ratio: float | None = None,
          progress: Callable[..., None] | None = None,
          between_steps: Callable[[TrainState], str | None] | None = None,
          plan: OptimalPlan | None = None, plan_share: float = 0.0) -> str:
    """Run Algorithm 1 (with ``cfg``'s extensions) until a budget is spent.

    Budgets: ``episodes`` (total finished missions, counted over resumes), ``time_limit_s``
    (this call's wall-clock) and ``stop_ratio`` (stop once the greedy mission collects this
    fraction of ``optimal_data``). Returns why it stopped: ``"episodes"``, ``"time"``,
    ``"ratio"`` or ``"interrupted"`` (Ctrl-C; ``state`` is consistent and can be saved).
    ``between_steps(state)`` runs before each batched step, where ``state`` is consistent
    (periodic checkpoints, stop requests): a reason it returns stops training with it.
    ``progress(state, epsilon, ratio)`` runs after each greedy check. With an optimal
    ``plan`` of ``model`` (:func:`uav_ls_rl.planner.solve`), ``plan_share`` of the missions
    are flown by it from wherever they start (``"plan"`` in the metrics): their n-step
    returns are the optimum's own, so the values of the optimal route and rest are in the
    replay whatever the network's greedy plan is (the curriculum's stages,
    :mod:`uav_ls_rl.curriculum`). With ``cfg.route_share`` that share of the missions from
    the start first fly a shortest route, drawn step by step among the shielded moves that
    bring them nearer, to a landing spot drawn at random (``"route"``), and the network
    flies on from there: the routes to every spot are in the replay, not only to the one
    the greedy mission rests at. The greedy checks fly the network alone.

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

    planned = np.zeros(cfg.num_envs, dtype=bool)   # missions flown by ``plan``
    spots = np.flatnonzero(model.is_landing_spot)
    route_to = np.full(cfg.num_envs, -1)   # the landing spot a mission flies to first (-1)
    routed = np.zeros(cfg.num_envs, dtype=bool)   # missions that started with a route

    def reset(mask: np.ndarray) -> np.ndarray:
        """Restart finished missions: at the start, or (exploring starts) anywhere feasible."""
        env.reset(mask)
        explore = mask & (rng.random(cfg.num_envs) < cfg.exploring_starts)
        if explore.any():
            env.point[explore], env.spent[explore] = sample_feasible_states(
                model, rng, int(explore.sum()), cfg.spot_starts)
        if plan is not None:
            planned[mask] = rng.random(int(mask.sum())) < plan_share
        route_to[mask], routed[mask] = -1, False
        if cfg.route_share > 0 and len(spots):
            routed[mask] = ~explore[mask] & (rng.random(int(mask.sum())) < cfg.route_share)
            route_to[mask & routed] = rng.choice(spots, int((mask & routed).sum()))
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
            stop = stop_reason(state, elapsed, episodes, time_limit_s, between_steps)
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
            random_action = draw_allowed(safe, rng)
            explore = rng.random(cfg.num_envs) < epsilon
            action = np.where(explore, random_action, greedy)
            if planned.any():
                optimal = plan.actions(point, spent)
                follow = planned & safe[np.arange(cfg.num_envs), optimal]
                action, explore = np.where(follow, optimal, action), explore & ~follow
            route_to[route_to == point] = -1   # arrived: the network flies on
            if (route_to >= 0).any():   # a shortest route drawn step by step: many routes
                nearer = model.nearer(point, np.maximum(route_to, 0)) & safe
                toward = draw_allowed(nearer, rng)
                follow = (route_to >= 0) & ~planned & nearer.any(axis=1)
                action, explore = np.where(follow, toward, action), explore & ~follow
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
                                          "plan" if planned[i] else
                                          "route" if routed[i] else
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
