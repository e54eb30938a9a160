# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Offline deep Q-learning of a fleet policy, and the deployed fleet policy.

One Q-network is shared by every UAV of the fleet; each UAV feeds it its own observation
(:class:`uav_ls_rl.fleet_env.FleetObservation`: its own state, the others' points and
batteries, which UAV it is) and gets nine Q-values. The fleet's Q-value of a joint action
is the sum of its active UAVs' values (a value decomposition, Sunehag et al. 2018), learned
from the fleet's collected data by the single-UAV trainer's own update
(:func:`uav_ls_rl.dqn.td_update`) over joint actions: :class:`JointQ` turns the shared
network into a Q-network over the ``9^U`` joint actions, so the n-step, double-DQN,
masked-bootstrap update is the same code. The masks are the fleet's rules
(:func:`uav_ls_rl.fleet_env.joint_mask`: every UAV's battery shield and separation), in
acting, in the bootstrap max and in the deployed policy: a greedy joint action is always
one the model allows.

Missions start at the starts, at random feasible fleet states (exploring starts), or at
states of a reference mission (``plan_starts``): the joint optimum's where it fits, else the
prioritised planner's. These demonstration starts are the warm start: the network learns
the values along a good joint mission first and improves on them by its own exploration.
The weights whose greedy mission (expected rates, :func:`uav_ls_rl.fleet.fly_fleet`) does
best are kept.

Weights files carry ``format: uav_ls_rl.fleet_qnet`` and ``kind: fleet`` (single-UAV
weights are ``uav_ls_rl.qnet``); :func:`weights_kind` tells them apart, and both load with
``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import copy
import datetime
import math
import os
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from uav_ls_rl.budgets import stop_reason
from uav_ls_rl.checkpoint import (GREEDY_COLUMNS, METRIC_COLUMNS,  # noqa: F401 (re-exported)
                                  TrainState, checkpoint_dict, restore_state)
from uav_ls_rl.dqn import TrainingDiverged, epsilon_at, q_state, td_update, versions
from uav_ls_rl.errors import UserError
from uav_ls_rl.fleet_config import (FLEET_DEFAULT,  # noqa: F401 (re-exported)
                                    FleetDqnConfig, build_fleet_config)
from uav_ls_rl.files import atomic_path, load_torch_file, shown_path
from uav_ls_rl.fleet import FleetMissionResult, FleetModel, fly_fleet
from uav_ls_rl.in_flight import MissionsInFlight
from uav_ls_rl.fleet_env import (MAX_LEARNED_FLEET, BatchedFleetEnv, FleetObservation,
                                 active_of, joint_actions, joint_index, joint_mask,
                                 mission_steps)
from uav_ls_rl.limits import MAX_WEIGHTS_BYTES
from uav_ls_rl.mission import NUM_ACTIONS, draw_allowed
from uav_ls_rl.policy import WEIGHTS_FORMAT, QNetwork, check_network_shape
from uav_ls_rl.replay import NStepAccumulator, ReplayBuffer
from uav_ls_rl.scenario import FleetScenario

#: Value of the ``format`` key of fleet weights files.
FLEET_WEIGHTS_FORMAT = "uav_ls_rl.fleet_qnet"
#: Version of their layout.
FLEET_WEIGHTS_FORMAT_VERSION = 1


def check_learnable(model: FleetModel) -> None:
    """A one-line :class:`UserError` unless the learner takes this fleet."""
    if model.size > MAX_LEARNED_FLEET:
        raise UserError(f"scenario '{model.fleet.name}': the fleet learner takes fleets of up "
                        f"to {MAX_LEARNED_FLEET} UAVs (its masks enumerate 9^U joint "
                        f"actions), not {model.size}")
    _codec_base(model)


def _codec_base(model: FleetModel) -> int:
    """Radix of the spent counts in a packed fleet state (UserError if it cannot pack)."""
    base = max(m.energy.last_spent + max(m.energy.flight_units, m.energy.landed_units) + 1
               for m in model.models)
    if float(base) ** model.size > 2.0 ** 62:
        raise UserError(f"scenario '{model.fleet.name}': battery levels too fine to learn "
                        "a fleet of this size over")
    return int(base)


class FleetStateCodec:
    """Packs a fleet state ``(points, spent)`` into two integers, as the replay stores them."""

    def __init__(self, model: FleetModel):
        """Radices from the grid and the batteries."""
        self.size = model.size
        self.point_radix = model.num_points
        self.spent_radix = _codec_base(model)
        powers = np.arange(model.size - 1, -1, -1)
        self.point_weights = self.point_radix ** powers
        self.spent_weights = self.spent_radix ** powers

    def pack(self, points: np.ndarray, spent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(N, U)`` arrays to ``(N,)`` codes."""
        return ((np.asarray(points) * self.point_weights).sum(axis=-1),
                (np.asarray(spent) * self.spent_weights).sum(axis=-1))

    def unpack(self, point_code: np.ndarray, spent_code: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`pack`."""
        points = np.asarray(point_code)[:, None] // self.point_weights % self.point_radix
        spent = np.asarray(spent_code)[:, None] // self.spent_weights % self.spent_radix
        return points, spent


class JointQ(nn.Module):
    """The fleet's Q over joint actions: the sum of the shared network's per-UAV values.

    Input: the UAVs' observations side by side, ``(N, U * obs_size)``; output:
    ``(N, 9^U)``. Done UAVs (their ``active`` input 0) add nothing.
    """

    def __init__(self, network: QNetwork, size: int, active_column: int):
        super().__init__()
        self.network = network
        self.size = size
        self.active_column = active_column
        self.register_buffer("table", torch.from_numpy(np.array(joint_actions(size))),
                             persistent=False)

    def per_uav(self, obs: torch.Tensor) -> torch.Tensor:
        """Each UAV's nine values, ``(N, U, 9)``, zero for done UAVs."""
        count = obs.shape[0]
        per = obs.reshape(count * self.size, -1)
        q = self.network(per).reshape(count, self.size, NUM_ACTIONS)
        return q * per[:, self.active_column].reshape(count, self.size, 1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Joint Q-values ``(N, 9^U)``."""
        q = self.per_uav(obs)
        total = q[:, 0, self.table[:, 0]]
        for u in range(1, self.size):
            total = total + q[:, u, self.table[:, u]]
        return total


def _joint(network: QNetwork, encode: FleetObservation) -> JointQ:
    return JointQ(network, encode.size, encode.points + 2)


def reward_scale(model: FleetModel, cfg: FleetDqnConfig) -> float:
    """Reward per bit/Hz: the best single step of one UAV alone is ``1 / reward_divisor``."""
    best = max(float(m.collected(np.arange(m.num_points)).max()) for m in model.models)
    return 1.0 / (best * cfg.reward_divisor) if best > 0 else 1.0


def greedy_joint(q: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The best allowed joint action of each row, ``(N,)`` (lowest index on ties)."""
    return np.where(mask, q, -np.inf).argmax(axis=1)


def feasible_fleet_states(model: FleetModel, rng: np.random.Generator, count: int
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Exploring starts: random fleet states, every UAV active and able to return, apart."""
    points = np.empty((0, model.size), dtype=np.int64)
    spent = np.empty((0, model.size), dtype=np.int64)
    while len(points) < count:
        draw = 4 * count + 8
        p = rng.integers(0, model.num_points, size=(draw, model.size))
        s = np.stack([rng.integers(0, m.energy.last_spent + 1, size=draw)
                      for m in model.models], axis=1)
        ok = np.ones(draw, dtype=bool)
        for u, member in enumerate(model.models):
            ok &= member.can_return(p[:, u], s[:, u])
        ok &= (p[:, :, None] != p[:, None, :]).sum(axis=(1, 2)) == model.size * (model.size - 1)
        points, spent = np.concatenate([points, p[ok]]), np.concatenate([spent, s[ok]])
    return points[:count], spent[:count]


def new_fleet_state(model: FleetModel, cfg: FleetDqnConfig, seed: int) -> TrainState:
    """Fresh shared network, target, optimizer and buffer, in the single trainer's state."""
    check_learnable(model)
    torch.manual_seed(seed)
    obs_size = FleetObservation(model).obs_size
    check_network_shape(obs_size, cfg.hidden)
    q_network = QNetwork(obs_size, cfg.hidden)
    optimizer = torch.optim.Adam(q_network.parameters(), lr=cfg.learning_rate,
                                 eps=cfg.adam_eps)
    return TrainState(q_network, copy.deepcopy(q_network), optimizer,
                      ReplayBuffer(cfg.buffer_size), np.random.default_rng(seed))


def train_fleet(model: FleetModel, cfg: FleetDqnConfig, state: TrainState, *,
                reference_data: float, reference: FleetMissionResult | None = None,
                episodes: int | None = None,
                time_limit_s: float | None = None, stop_ratio: float | None = None,
                progress: Callable[..., None] | None = None,
                between_steps: Callable[[TrainState], str | None] | None = None) -> str:
    """Train the shared network until a budget is spent; returns why it stopped.

    ``reference_data`` is what greedy checks are scored against (the joint optimum or the
    planner's figure); ``reference`` that mission, for the demonstration starts and the
    demonstrations in every minibatch (:func:`demonstrations`). Budgets and
    callbacks as :func:`uav_ls_rl.dqn.train`.
    """
    torch.set_num_threads(cfg.torch_threads)
    rng = state.rng
    encode = FleetObservation(model)
    codec = FleetStateCodec(model)
    q_joint = _joint(state.q_network, encode)
    target_joint = _joint(state.target_network, encode)
    saved_flight = state.in_flight if isinstance(state.in_flight, dict) else None
    env = BatchedFleetEnv(model, cfg.num_envs, rates=cfg.rates, scale=reward_scale(model, cfg),
                          failed_return_penalty=cfg.failed_return_penalty,
                          seed=None if saved_flight else int(rng.integers(2 ** 63)))
    nstep = NStepAccumulator(cfg.num_envs, cfg.n_step, cfg.gamma)
    table = joint_actions(model.size)
    demos = None
    if reference is not None and cfg.demo_fraction > 0:
        demos = demonstrations(model, reference, codec, env.scale)
    reference_states = mission_steps(model, reference)[:2] if reference is not None else None
    demo_batch = int(round(cfg.batch_size * cfg.demo_fraction)) if demos is not None else 0

    def observe(points, spent) -> torch.Tensor:
        return torch.from_numpy(encode(points, spent).reshape(len(points), -1))

    def reset(mask: np.ndarray) -> np.ndarray:
        env.reset(mask)
        draw = rng.random(cfg.num_envs)
        explore = mask & (draw < cfg.exploring_starts)
        if explore.any():
            env.point[explore], env.spent[explore] = feasible_fleet_states(
                model, rng, int(explore.sum()))
        demo = mask & ~explore & (draw < cfg.exploring_starts + cfg.plan_starts)
        if demo.any() and reference_states is not None:
            rows = rng.integers(0, len(reference_states[0]) - 1, size=int(demo.sum()))
            env.point[demo] = reference_states[0][rows]
            env.spent[demo] = reference_states[1][rows]
        return np.where(explore, "explore", np.where(demo & (reference_states is not None),
                                                     "plan", "start"))

    if saved_flight:   # a resumed run goes on with the missions its checkpoint kept
        flight = MissionsInFlight.restore(saved_flight, env, nstep)
    else:
        flight = MissionsInFlight(env, nstep, reset(np.ones(cfg.num_envs, dtype=bool)),
                                  float("nan"))
    state.in_flight = flight
    kind, last_loss = flight.kind, flight.last_loss
    start_time = time.perf_counter()
    base_wall = state.wall_s
    next_eval = (state.episodes // cfg.eval_every_episodes + 1) * cfg.eval_every_episodes
    reason = "episodes"
    try:
        while True:
            elapsed = time.perf_counter() - start_time
            state.wall_s = base_wall + elapsed
            flight.kind, flight.last_loss = kind, last_loss   # what a checkpoint keeps
            stop = stop_reason(state, elapsed, episodes, time_limit_s, between_steps)
            if stop is not None:
                reason = stop
                break

            # Act: epsilon-greedy among the joint actions the masks allow.
            epsilon = epsilon_at(cfg, state.episodes)
            points, spent = env.point.copy(), env.spent.copy()
            allowed = joint_mask(model, points, spent)
            with torch.inference_mode():
                q = q_joint(observe(points, spent)).numpy()
            greedy = greedy_joint(q, allowed)
            random_action = draw_allowed(allowed, rng)
            explore = rng.random(cfg.num_envs) < epsilon
            action = np.where(explore, random_action, greedy)
            reward, terminated, _ = env.step(table[action])
            state.env_steps += cfg.num_envs
            packed = nstep.push(*codec.pack(points, spent), action, reward,
                                *codec.pack(env.point, env.spent), terminated,
                                explore & (action != greedy) if cfg.n_step_cut else None)
            if packed is not None:
                state.buffer.add(*packed)

            # Learn: the single-UAV update over joint actions, masked bootstrap.
            if state.buffer.size >= cfg.learning_starts:
                for _ in range(cfg.gradient_steps):
                    batch = state.buffer.sample(rng, cfg.batch_size - demo_batch)
                    if demo_batch:
                        extra = demos.sample(rng, demo_batch)
                        batch = {k: np.concatenate([batch[k], extra[k]]) for k in batch}
                    b_points, b_spent = codec.unpack(batch["point"], batch["spent"])
                    n_points, n_spent = codec.unpack(batch["next_point"], batch["next_spent"])
                    next_mask = torch.from_numpy(joint_mask(model, n_points, n_spent))
                    loss = td_update(q_joint, target_joint, state.optimizer, batch,
                                     observe(b_points, b_spent), observe(n_points, n_spent),
                                     next_mask, double_dqn=cfg.double_dqn,
                                     huber_delta=cfg.huber_delta,
                                     max_grad_norm=cfg.max_grad_norm)
                    state.gradient_steps += 1
                    last_loss = float(loss)
                    if not math.isfinite(last_loss):
                        raise TrainingDiverged(f"fleet training diverged after "
                                               f"{state.episodes} missions (loss {last_loss})")
                    if state.gradient_steps % cfg.target_update_steps == 0:
                        state.target_network.load_state_dict(state.q_network.state_dict())

            if terminated.any():
                wall = round(base_wall + time.perf_counter() - start_time, 3)
                for i in np.flatnonzero(terminated):
                    state.episodes += 1
                    state.metrics.append((state.episodes, state.env_steps, wall, str(kind[i]),
                                          float(env.collected[i]), int(env.steps[i]),
                                          epsilon, last_loss))
                kind = np.where(terminated, reset(terminated), kind)

            if state.episodes >= next_eval:
                next_eval = (state.episodes // cfg.eval_every_episodes + 1) \
                    * cfg.eval_every_episodes
                ratio = fleet_greedy_check(model, state, reference_data,
                                           base_wall + time.perf_counter() - start_time)
                if progress is not None:
                    progress(state, epsilon, ratio)
                if stop_ratio is not None and ratio >= stop_ratio:
                    reason = "ratio"
                    break
    except KeyboardInterrupt:
        reason = "interrupted"
    flight.kind, flight.last_loss = kind, last_loss
    state.wall_s = base_wall + time.perf_counter() - start_time
    if not state.greedy or state.greedy[-1][0] != state.episodes:
        fleet_greedy_check(model, state, reference_data, state.wall_s)
    return reason


def demonstrations(model: FleetModel, reference: FleetMissionResult, codec: FleetStateCodec,
                   scale: float) -> ReplayBuffer:
    """The reference mission's steps as transitions with their whole returns (the warm start).

    Each state of the mission, with the joint action the mission took there and the
    (expected, scaled) data it collected from there to its end: the planner's values along
    its own mission, which the greedy joint action learns to match or beat.
    """
    points, spent, actions = mission_steps(model, reference)
    active = active_of(model, spent[:-1])
    gain = scale * model.collected(points[1:], active)
    ret = np.flip(np.cumsum(np.flip(gain)))
    steps = len(actions)
    buffer = ReplayBuffer(steps)
    packed_points, packed_spent = codec.pack(points[:-1], spent[:-1])
    buffer.add(packed_points, packed_spent, joint_index(actions), ret, np.zeros(steps),
               packed_points, packed_spent)
    return buffer


def check_finite_weights(state: TrainState) -> None:
    """:class:`TrainingDiverged` unless every weight of the shared network is finite."""
    for name, tensor in state.q_network.state_dict().items():
        if not torch.isfinite(tensor).all():
            raise TrainingDiverged(f"fleet training diverged after {state.episodes} missions "
                                   f"({name} is not finite)")


def fleet_greedy_check(model: FleetModel, state: TrainState, reference_data: float,
                       wall_s: float) -> float:
    """Fly the current greedy fleet policy; record it, keep the best weights; its ratio."""
    check_finite_weights(state)
    result = FleetPolicy(state.q_network, model, {}).mission()
    ratio = result.ratio_to(reference_data)
    state.greedy.append((state.episodes, state.env_steps, round(wall_s, 3),
                         result.collected_data, ratio, result.returned))
    score = ratio if result.returned else result.collected_data / reference_data - 1.0
    if score > state.best_score or state.best_state is None:
        state.best_score, state.best_ratio = score, ratio
        state.best_state = q_state(state.q_network)
        state.best_result = result.to_json()
    return ratio


class FleetPolicy:
    """A trained fleet Q-network bound to the fleet it was trained for: the core API.

    ``FleetPolicy.load(path, fleet)`` reads fleet weights (``weights_only``), checked
    against the fleet's content hash, the network's shape and finite values; a bad file
    is a one-line :class:`UserError`.

    ``act(points, spent, active=None) -> actions`` is the fleet's greedy, masked joint
    action: ``points`` are the UAVs' flat grid indices ``(U,)`` (``iy * n + ix``, see
    :meth:`MissionModel.index_of`), ``spent`` their spent battery units ``(U,)``
    (:meth:`Energy.spent_from_remaining_j` converts a reported battery); it returns one
    action 0..8 per UAV, ``(U,)``, the joint action of highest summed Q among those every
    UAV's battery shield and the separation rule allow (done UAVs get 0 and are ignored).
    Arrays ``(N, U)`` give ``(N, U)``. Its signature is the ``choose_actions`` of
    :func:`uav_ls_rl.fleet.fly_fleet`; :meth:`state_of` turns positions in metres and
    batteries in Wh (what ``uav/state`` carries) into ``(points, spent)``.

    The choice is deterministic: nodes that each fly one UAV and see the same fleet state
    compute the same joint action, and each takes its own entry of it.
    """

    def __init__(self, network: QNetwork, model: FleetModel, metadata: dict[str, Any],
                 path: Path | None = None):
        self.network = network
        self.model = model
        self.metadata = metadata
        self.path = path
        self._encode = FleetObservation(model)
        self._joint = _joint(network, self._encode)
        self._table = joint_actions(model.size)

    @classmethod
    def load(cls, weights: str | os.PathLike, fleet: FleetScenario) -> "FleetPolicy":
        """Load fleet weights for ``fleet`` (see the class docstring)."""
        path = Path(weights)
        payload = load_torch_file(path, "weights file", MAX_WEIGHTS_BYTES)
        shown = shown_path(path)
        kind = _kind_of(payload)
        if kind == "single":
            raise UserError(f"{shown}: single-UAV weights; scenario '{fleet.name}' is a fleet "
                            f"of {fleet.size} (train fleet weights for it)")
        if kind != "fleet":
            raise UserError(f"{shown}: not a uav_ls_rl weights file (foreign torch file)")
        if payload.get("format_version") != FLEET_WEIGHTS_FORMAT_VERSION:
            raise UserError(f"{shown}: fleet weights format version "
                            f"{payload.get('format_version')!r} is not supported (expected "
                            f"{FLEET_WEIGHTS_FORMAT_VERSION})")
        meta = payload["metadata"]
        if meta.get("scenario_hash") != fleet.content_hash:
            raise UserError(f"{shown}: weights were trained for scenario "
                            f"'{meta.get('scenario_name')}' (hash "
                            f"{str(meta.get('scenario_hash'))[:12]}), not for '{fleet.name}' "
                            f"(hash {fleet.content_hash[:12]}); train weights for this fleet")
        model = FleetModel(fleet)
        try:
            check_learnable(model)
            network = _checked_network(model, meta, payload["state_dict"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
            raise UserError(f"{shown}: corrupt fleet weights file ({reason[:120]})") from None
        return cls(network, model, meta, path)

    def q_values(self, points, spent) -> np.ndarray:
        """Each UAV's nine Q-values ``(N, U, 9)`` in fleet states ``(N, U)``."""
        obs = self._encode(points, spent)
        with torch.inference_mode():
            return self._joint.per_uav(torch.from_numpy(obs.reshape(len(obs), -1))).numpy()

    def act(self, points, spent, active=None) -> np.ndarray:
        """Greedy masked per-UAV actions (see the class docstring); ``active`` is not needed."""
        points = np.asarray(points, dtype=np.int64)
        spent = np.asarray(spent, dtype=np.int64)
        single = points.ndim == 1
        points, spent = np.atleast_2d(points), np.atleast_2d(spent)
        obs = self._encode(points, spent).reshape(len(points), -1)
        with torch.inference_mode():
            q = self._joint(torch.from_numpy(obs)).numpy()
        actions = self._table[greedy_joint(q, joint_mask(self.model, points, spent))]
        actions = np.where(active_of(self.model, spent), actions, 0)
        return actions[0] if single else actions

    def state_of(self, positions_m, battery_wh) -> tuple[np.ndarray, np.ndarray]:
        """``(points, spent)`` of the UAVs at ``positions_m`` ``(U, 2)`` with ``battery_wh``."""
        points = np.array([m.index_of(p) for m, p in zip(self.model.models, positions_m)])
        spent = np.array([int(m.energy.spent_from_remaining_j(float(b) * 3600.0))
                          for m, b in zip(self.model.models, battery_wh)])
        return points, spent

    def mission(self) -> FleetMissionResult:
        """The greedy fleet mission with expected rates (what ``evaluate`` prints)."""
        return fly_fleet(self.model, self.act)


def _kind_of(payload: Any) -> str | None:
    if not isinstance(payload, dict):
        return None
    if payload.get("format") == WEIGHTS_FORMAT:
        return "single"
    if (payload.get("format") == FLEET_WEIGHTS_FORMAT and payload.get("kind") == "fleet"
            and isinstance(payload.get("metadata"), dict)
            and isinstance(payload.get("state_dict"), dict)):
        return "fleet"
    return None


def weights_kind(path: str | os.PathLike) -> str:
    """``"single"`` or ``"fleet"``: which policy a weights file holds (UserError if neither)."""
    kind = _kind_of(load_torch_file(path, "weights file", MAX_WEIGHTS_BYTES))
    if kind is None:
        raise UserError(f"{shown_path(path)}: not a uav_ls_rl weights file (foreign torch file)")
    return kind


def _checked_network(model: FleetModel, meta: dict[str, Any], state: dict) -> QNetwork:
    """The network fleet weights describe, or ``ValueError`` saying why it cannot fly."""
    obs_size = FleetObservation(model).obs_size
    if int(meta["obs_size"]) != obs_size:
        raise ValueError("observation size does not match the fleet")
    if int(meta["fleet_size"]) != model.size:
        raise ValueError(f"weights for a fleet of {int(meta['fleet_size'])}, not {model.size}")
    if not isinstance(meta["hidden"], list) or not all(type(h) is int for h in meta["hidden"]):
        raise ValueError("hidden must be a list of integers")
    hidden = tuple(meta["hidden"])
    check_network_shape(obs_size, hidden)
    if not all(isinstance(v, torch.Tensor) and v.is_floating_point() for v in state.values()):
        raise ValueError("state_dict holds a value that is not a float tensor")
    network = QNetwork(obs_size, hidden)
    network.load_state_dict(state)
    for name, tensor in network.state_dict().items():
        if not torch.isfinite(tensor).all():
            raise ValueError(f"{name} holds NaN or infinite values")
    points, spent = feasible_fleet_states(model, np.random.default_rng(0), 64)
    policy = FleetPolicy(network, model, meta)
    if not np.isfinite(policy.q_values(points, spent)).all():
        raise ValueError("the network gives NaN or infinite Q-values")
    return network.eval()


def save_fleet_policy(path: str | os.PathLike, network: QNetwork, fleet: FleetScenario,
                      cfg: FleetDqnConfig, training: dict[str, Any]) -> None:
    """Write fleet weights atomically, in the layout :meth:`FleetPolicy.load` reads.

    ``training`` holds plain values only (numbers, strings, booleans, None).
    """
    metadata = {
        "scenario_hash": fleet.content_hash, "scenario_name": fleet.name,
        "scenario": fleet.to_dict(), "fleet_size": fleet.size, "shield": True,
        "obs_size": int(network.obs_size), "hidden": list(network.hidden),
        "num_actions": NUM_ACTIONS, "config": cfg.to_dict(), "versions": versions(),
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"),
        "training": dict(training),
    }
    payload = {"format": FLEET_WEIGHTS_FORMAT, "format_version": FLEET_WEIGHTS_FORMAT_VERSION,
               "kind": "fleet", "metadata": metadata,
               "state_dict": {k: v.detach().cpu().clone()
                              for k, v in network.state_dict().items()}}
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def save_fleet_checkpoint(path: str | os.PathLike, state: TrainState, cfg: FleetDqnConfig,
                          fleet: FleetScenario, seed: int) -> None:
    """The run's checkpoint (:func:`uav_ls_rl.checkpoint.checkpoint_dict`, ``kind: fleet``).

    Only of finite weights (else :class:`TrainingDiverged`): a diverged run keeps the last
    good checkpoint.
    """
    check_finite_weights(state)
    checkpoint = checkpoint_dict(state, cfg, fleet.content_hash)
    checkpoint.update(kind="fleet", seed=int(seed))
    with atomic_path(path) as tmp:
        torch.save(checkpoint, tmp)


def fleet_state_from_checkpoint(model: FleetModel, saved: dict[str, Any]
                                ) -> tuple[FleetDqnConfig, TrainState]:
    """Configuration and state of a fleet checkpoint (its configuration checked as ``--set``).

    A field missing from the checkpoint is a KeyError, missions in flight that do not fit
    the run a ValueError (a corrupt checkpoint).
    """
    values = saved["config"]
    if not isinstance(values, dict):
        raise KeyError("config")
    cfg = build_fleet_config([("checkpoint", values)])
    state = restore_state(new_fleet_state(model, cfg, 0), saved)
    if state.in_flight is not None:   # its missions must fit this run: refused here if not
        MissionsInFlight.restore(state.in_flight, BatchedFleetEnv(model, cfg.num_envs),
                                 NStepAccumulator(cfg.num_envs, cfg.n_step, cfg.gamma))
    return cfg, state


def reference_mission(model: FleetModel) -> tuple[str, FleetMissionResult]:
    """What fleet missions are scored against: ``("optimal", ...)``, else ``("planner", ...)``.

    The exact joint optimum of a fleet of two where its table fits its limit
    (:data:`uav_ls_rl.limits.MAX_FLEET_PLAN_STATES`), else the prioritised planner's mission.
    """
    from uav_ls_rl import limits
    from uav_ls_rl.fleet_planner import joint_plan_states, optimal_fleet_mission
    from uav_ls_rl.fleet_priority import plan_fleet

    if model.size == 2 and joint_plan_states(model) <= limits.MAX_FLEET_PLAN_STATES:
        return "optimal", optimal_fleet_mission(model)[0]
    return "planner", plan_fleet(model).result
