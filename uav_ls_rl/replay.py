# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Experience replay of the trainers: n-step transitions from lock-step missions, stored small.

A state is stored as ``(grid point, spent energy units)``, two integers, and encoded when a
minibatch is sampled; so the buffer's size does not grow with the grid or the encoding.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class ReplayBuffer:
    """Uniform experience replay of n-step transitions, stored as integers and returns.

    A state is ``(grid point, spent units)``; observations are encoded when sampled, so a
    transition costs a few dozen bytes whatever the encoding.
    """

    FIELDS = ("point", "spent", "action", "ret", "discount", "next_point", "next_spent")

    def __init__(self, capacity: int):
        self.capacity = int(capacity)
        self.point = np.zeros(capacity, dtype=np.int64)
        self.spent = np.zeros(capacity, dtype=np.int64)
        self.action = np.zeros(capacity, dtype=np.int64)
        self.ret = np.zeros(capacity, dtype=np.float32)
        self.discount = np.zeros(capacity, dtype=np.float32)   # gamma^k, 0 when terminal
        self.next_point = np.zeros(capacity, dtype=np.int64)
        self.next_spent = np.zeros(capacity, dtype=np.int64)
        self.size = 0
        self.cursor = 0

    def add(self, point, spent, action, ret, discount, next_point, next_spent) -> None:
        """Append a batch of transitions, overwriting the oldest once full."""
        count = len(point)
        if count == 0:
            return
        idx = (self.cursor + np.arange(count)) % self.capacity
        for name, values in zip(self.FIELDS, (point, spent, action, ret, discount,
                                              next_point, next_spent)):
            getattr(self, name)[idx] = values
        self.cursor = int((self.cursor + count) % self.capacity)
        self.size = int(min(self.size + count, self.capacity))

    def sample(self, rng: np.random.Generator, batch_size: int) -> dict[str, np.ndarray]:
        """A uniform minibatch (with replacement)."""
        idx = rng.integers(0, self.size, size=batch_size)
        return {name: getattr(self, name)[idx] for name in self.FIELDS}

    def state_dict(self) -> dict[str, Any]:
        """Tensors of the filled part, for checkpoints."""
        out: dict[str, Any] = {"capacity": self.capacity, "size": self.size,
                               "cursor": self.cursor}
        for name in self.FIELDS:
            out[name] = torch.from_numpy(getattr(self, name)[:self.size].copy())
        return out

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> "ReplayBuffer":
        """Inverse of :meth:`state_dict`."""
        buffer = cls(int(state["capacity"]))
        size = int(state["size"])
        for name in cls.FIELDS:
            getattr(buffer, name)[:size] = state[name].numpy()
        buffer.size, buffer.cursor = size, int(state["cursor"])
        return buffer


class NStepAccumulator:
    """Turns the lock-step stream of one-step rewards into n-step transitions per mission.

    All missions step together, so slot ``t % n`` of a ring holds step ``t`` of every
    mission; ``episode_start`` says where each mission's current episode began.
    """

    def __init__(self, num_envs: int, n_step: int, gamma: float):
        self.n, self.gamma = n_step, gamma
        self.point = np.zeros((n_step, num_envs), dtype=np.int64)
        self.spent = np.zeros((n_step, num_envs), dtype=np.int64)
        self.action = np.zeros((n_step, num_envs), dtype=np.int64)
        self.reward = np.zeros((n_step, num_envs), dtype=np.float64)
        self.episode_start = np.zeros(num_envs, dtype=np.int64)
        self.t = 0

    def _cut(self, cut: np.ndarray, point: np.ndarray, spent: np.ndarray) -> list[tuple]:
        """Close the pending transitions of the ``cut`` missions, bootstrapping at step t."""
        out = []
        ret = np.zeros(len(point))
        for j in range(1, self.n):       # step tau = t - j, rewards tau .. t-1
            tau = self.t - j
            s = tau % self.n
            ret = self.reward[s] + self.gamma * ret
            emit = cut & (tau >= self.episode_start)
            if emit.any():
                out.append((self.point[s][emit], self.spent[s][emit], self.action[s][emit],
                            ret[emit], np.full(int(emit.sum()), self.gamma ** j),
                            point[emit], spent[emit]))
        self.episode_start[cut] = self.t
        return out

    def push(self, point, spent, action, reward, next_point, next_spent, terminated,
             exploratory=None):
        """Record step ``t`` of every mission; return the transitions that are now complete.

        A transition from step ``tau`` is complete when ``n`` rewards follow it, or when its
        mission terminated (then it is a shorter, terminal transition). A step whose action
        was ``exploratory`` (not the greedy one) cuts the pending returns first, so that no
        n-step return mixes in the reward of a random action (Watkins' cut for Q-learning).
        """
        out = []
        if exploratory is not None and exploratory.any() and self.n > 1:
            out += self._cut(np.asarray(exploratory), point, spent)
        slot = self.t % self.n
        self.point[slot], self.spent[slot] = point, spent
        self.action[slot], self.reward[slot] = action, reward
        ret = np.zeros(len(point))
        for j in range(self.n):          # step tau = t - j
            tau = self.t - j
            s = tau % self.n
            ret = self.reward[s] + self.gamma * ret
            valid = tau >= self.episode_start
            emit = valid & (terminated | (j == self.n - 1))
            if emit.any():
                discount = np.where(terminated, 0.0, self.gamma ** (j + 1))
                out.append((self.point[s][emit], self.spent[s][emit], self.action[s][emit],
                            ret[emit], discount[emit], next_point[emit], next_spent[emit]))
        self.t += 1
        self.episode_start[terminated] = self.t
        if not out:
            return None
        return tuple(np.concatenate(parts) for parts in zip(*out))
