# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Batched fleet missions for the fleet learner: joint steps, joint masks, observations.

Every rule comes from :mod:`uav_ls_rl.fleet` and the UAVs' own
:class:`~uav_ls_rl.mission.MissionModel`: moves and energy from each UAV's model,
association from :meth:`FleetModel.serving`, separation from :func:`fleet.separated`, the
battery shield from :class:`uav_ls_rl.fleet_shield.FleetShield`. This module only composes them:

- a **joint action** of ``U`` UAVs is one index ``sum_u a_u * 9^(U-1-u)`` into
  :func:`joint_actions` (81 for two UAVs);
- :func:`joint_mask` allows a joint action when every active UAV's action passes its
  shield (:mod:`uav_ls_rl.fleet_shield`: its own, with the done UAVs in its way), every
  done UAV stays, and the step keeps the fleet separated; where no joint action passes
  every shield (one UAV boxed in by another), the separated ones that pass the most are
  allowed, so one UAV's trouble frees no other of its shield. "Everyone stays" is always
  separated, so the mask is never empty;
- :class:`BatchedFleetEnv` steps ``num_envs`` fleet missions at once and refuses a joint
  step that breaks separation, as the model requires.
"""

from __future__ import annotations

import functools

import numpy as np

from uav_ls_rl.fleet import FleetModel, separated
from uav_ls_rl.mission import NUM_ACTIONS

#: Fleets the learner takes: the joint masks enumerate 9^U joint actions.
MAX_LEARNED_FLEET = 3


@functools.lru_cache(maxsize=8)
def joint_actions(size: int) -> np.ndarray:
    """Every joint action of a fleet of ``size``, ``(9^size, size)``, first UAV slowest."""
    grids = np.indices((NUM_ACTIONS,) * size).reshape(size, -1).T
    grids.setflags(write=False)
    return grids


def joint_index(actions: np.ndarray) -> np.ndarray:
    """The joint index of per-UAV actions ``(..., U)``."""
    actions = np.asarray(actions, dtype=np.int64)
    size = actions.shape[-1]
    weights = NUM_ACTIONS ** np.arange(size - 1, -1, -1)
    return (actions * weights).sum(axis=-1)


def active_of(model: FleetModel, spent: np.ndarray) -> np.ndarray:
    """Whether each UAV is still active, ``(..., U)``, from its spent units."""
    spent = np.asarray(spent)
    return np.stack([~m.energy.exhausted(spent[..., u]) for u, m in enumerate(model.models)],
                    axis=-1)


def joint_mask(model: FleetModel, points: np.ndarray, spent: np.ndarray) -> np.ndarray:
    """Allowed joint actions ``(N, 9^U)`` of fleet states ``points, spent`` ``(N, U)``.

    Separated, every done UAV staying, and of those the joint actions that pass the most
    active UAVs' battery shields (:class:`uav_ls_rl.fleet_shield.FleetShield`): all of
    them wherever some joint action does.
    """
    points = np.asarray(points, dtype=np.int64)
    spent = np.asarray(spent, dtype=np.int64)
    table = joint_actions(model.size)                       # (A, U)
    active = active_of(model, spent)                        # (N, U)
    own = model.shield.masks(points, spent, active)         # (N, U, 9)
    after = np.empty((len(points), len(table), model.size), dtype=np.int64)
    passing = np.zeros((len(points), len(table)), dtype=np.int64)
    allowed = np.ones((len(points), len(table)), dtype=bool)
    for u, member in enumerate(model.models):
        moved = member.next_point[points[:, u][:, None], table[None, :, u]]
        after[..., u] = np.where(active[:, u, None], moved, points[:, u, None])
        passes = own[:, u][:, table[:, u]]
        passing += passes & active[:, u, None]
        allowed &= passes | active[:, u, None]             # a done UAV stays
    allowed &= separated(points[:, None, :], after)
    best = np.where(allowed, passing, -1).max(axis=1, keepdims=True)
    return allowed & (passing == best)


class BatchedFleetEnv:
    """``num_envs`` fleet missions stepped together (no automatic reset).

    ``rates="sampled"`` draws the fading of each user's associated link on every step
    (training); ``"expected"`` uses ``E[R_k]`` (evaluation). The reward of a step is
    ``scale`` x the fleet's collected data, minus ``failed_return_penalty`` for each UAV
    that is not at its final point when the mission ends.
    """

    def __init__(self, model: FleetModel, num_envs: int, *, rates: str = "sampled",
                 scale: float = 1.0, failed_return_penalty: float = 0.0,
                 seed: int | None = None):
        """Create ``num_envs`` fleet missions at the starts."""
        if rates not in ("sampled", "expected"):
            raise ValueError("rates must be 'sampled' or 'expected'")
        self.model = model
        self.num_envs = num_envs
        self.rates = rates
        self.scale = scale
        self.failed_return_penalty = failed_return_penalty
        self.rng = np.random.default_rng(seed)
        size = model.size
        self.point = np.tile(model.starts, (num_envs, 1))
        self.spent = np.zeros((num_envs, size), dtype=np.int64)
        self.collected = np.zeros(num_envs)
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.done = np.zeros(num_envs, dtype=bool)
        self._users = np.arange(model.user_rates.shape[-1])

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Put the missions selected by ``mask`` (all by default) back at the starts."""
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask)
        self.point[mask] = self.model.starts
        self.spent[mask] = 0
        self.collected[mask] = 0.0
        self.steps[mask] = 0
        self.done[mask] = ~active_of(self.model, self.spent[mask]).any(axis=1)

    @property
    def active(self) -> np.ndarray:
        """Whether each UAV of each mission is active, ``(num_envs, U)``."""
        return active_of(self.model, self.spent)

    def _data(self, after: np.ndarray, active: np.ndarray) -> np.ndarray:
        """The fleet's data of a step that ends at ``after`` (sampled or expected)."""
        model = self.model
        if self.rates == "expected":
            return model.collected(after, active)
        server = model.serving(after, active)                 # (N, K)
        safe = np.maximum(server, 0)
        sampled = np.stack([m.rates.sample_rates(self.rng, after[:, u])
                            for u, m in enumerate(model.models)], axis=1)   # (N, U, K)
        rates = np.take_along_axis(sampled, safe[:, None, :], axis=1)[:, 0]
        return model.step_s * np.where(server >= 0, rates, 0.0).sum(axis=1)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """Step every mission that is not done; returns ``(reward, terminated, info)``.

        ``actions`` are per UAV, ``(num_envs, U)``; those of done UAVs are ignored. A joint
        step that breaks separation raises ``ValueError``. ``info["data"]`` is the fleet's
        data of the step, ``info["returned"]`` whether every UAV is at its final point.
        """
        actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs, self.model.size)
        if ((actions < 0) | (actions >= NUM_ACTIONS)).any():
            raise ValueError("actions must be integers 0..8")
        live = ~self.done
        active = self.active & live[:, None]
        after, spent = self.point.copy(), self.spent.copy()
        for u, member in enumerate(self.model.models):
            nxt, cost, _, _ = member.step(self.point[:, u], self.spent[:, u], actions[:, u])
            after[:, u] = np.where(active[:, u], nxt, self.point[:, u])
            spent[:, u] = np.where(active[:, u], cost, self.spent[:, u])
        broken = live & ~separated(self.point, after)
        if broken.any():
            raise ValueError(f"joint actions {actions[np.argmax(broken)].tolist()} break "
                             "separation")
        data = np.where(live, self._data(after, active), 0.0)
        self.point, self.spent = after, spent
        self.collected += data
        self.steps += live
        terminated = live & ~self.active.any(axis=1)
        self.done |= terminated
        at_final = self.point == self.model.finals[None, :]
        reward = self.scale * data - self.failed_return_penalty * (
            terminated * (~at_final).sum(axis=1))
        return reward, terminated, {"data": data, "returned": at_final.all(axis=1)}


class FleetObservation:
    """Each UAV's network input, for one Q-network shared by the fleet.

    UAV ``u`` sees: its own grid point (one-hot), battery fraction, landing-spot flag and
    whether it is active; then each other UAV, in the order ``u+1, u+2, ...`` (wrapping),
    by its point (one-hot), battery fraction and whether it is active; and which UAV it is
    (one-hot over the fleet), since the UAVs have their own starts, finals and batteries.
    """

    def __init__(self, model: FleetModel):
        """Precompute the layout of the fleet's observations."""
        self.model = model
        self.points = model.num_points
        self.size = model.size
        self.own = self.points + 3
        self.other = self.points + 2
        self.obs_size = self.own + (self.size - 1) * self.other + self.size
        self._battery = np.array([float(m.energy.battery_units) for m in model.models])
        self._spots = np.stack([m.is_landing_spot for m in model.models])

    def __call__(self, points: np.ndarray, spent: np.ndarray) -> np.ndarray:
        """Observations ``(N, U, obs_size)`` float32 of fleet states ``(N, U)``."""
        points = np.asarray(points, dtype=np.int64)
        spent = np.asarray(spent, dtype=np.int64)
        count, size, grid = len(points), self.size, self.points
        battery = np.clip((self._battery - spent) / self._battery, 0.0, 1.0)
        active = active_of(self.model, spent).astype(np.float32)
        out = np.zeros((count, size, self.obs_size), dtype=np.float32)
        rows = np.arange(count)
        for u in range(size):
            block = out[:, u]
            block[rows, points[:, u]] = 1.0
            block[:, grid] = battery[:, u]
            block[:, grid + 1] = self._spots[u, points[:, u]]
            block[:, grid + 2] = active[:, u]
            for k in range(1, size):
                j = (u + k) % size
                base = self.own + (k - 1) * self.other
                block[rows, base + points[:, j]] = 1.0
                block[:, base + grid] = battery[:, j]
                block[:, base + grid + 1] = active[:, j]
            block[:, self.obs_size - size + u] = 1.0
        return out


def mission_steps(model: FleetModel, result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Replay a flown fleet mission's states and joint actions.

    ``points, spent`` are ``(T + 1, U)``, from the starts to the end; ``actions`` ``(T, U)``
    (0 for UAVs already done). ``result`` is a
    :class:`~uav_ls_rl.fleet.FleetMissionResult`; each UAV's states are replayed from its
    own actions through its own model.
    """
    steps = result.steps
    points = np.tile(model.starts, (steps + 1, 1))
    spent = np.zeros((steps + 1, model.size), dtype=np.int64)
    actions = np.zeros((steps, model.size), dtype=np.int64)
    for u, (member, uav) in enumerate(zip(model.models, result.uavs)):
        point, used = int(member.start), 0
        for t in range(steps + 1):
            points[t, u], spent[t, u] = point, used
            if t < len(uav.actions):
                actions[t, u] = uav.actions[t]
                nxt, used, _, _ = member.step(point, used, uav.actions[t])
                point, used = int(nxt), int(used)
    return points, spent, actions
