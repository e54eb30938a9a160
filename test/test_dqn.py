# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Tests of the trainer: replay, n-step returns, target updates, exploring starts, learning.

Training runs here are tiny (a 5 x 5 grid) with episode budgets, so a loaded machine only
makes them slower, never different; the long runs and their timings are in bench/.
"""

import dataclasses
import io

import numpy as np
import pytest
import torch
from conftest import TINY

from uav_ls_rl import dqn, replay
from uav_ls_rl.env import encode_observation
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import scenario_from_dict


@pytest.fixture(scope="module")
def tiny():
    """A 5 x 5 scenario whose optimum lands for 24 of 30 steps."""
    model = MissionModel(scenario_from_dict(TINY))
    optimal, _ = optimal_mission(model)
    return model, optimal


def quick(**changes) -> dqn.DqnConfig:
    """The default preset with small buffers, for tests."""
    base = dict(num_envs=8, buffer_size=20_000, learning_starts=256, batch_size=64,
                eval_every_episodes=50)
    base.update(changes)
    return dataclasses.replace(dqn.DEFAULT, **base)


def test_replay_buffer_wraps_and_keeps_the_newest():
    buffer = replay.ReplayBuffer(5)
    for start, count in ((0, 3), (3, 4)):
        values = np.arange(start, start + count)
        buffer.add(values, values + 100, values % 9, values * 0.5, np.ones(count), values + 1,
                   values + 200)
    assert buffer.size == 5 and buffer.cursor == 2
    assert sorted(buffer.point.tolist()) == [2, 3, 4, 5, 6]
    batch = buffer.sample(np.random.default_rng(0), 400)
    assert set(batch["point"].tolist()) == {2, 3, 4, 5, 6}
    # Rows stay together: every field of a sampled transition belongs to the same add.
    np.testing.assert_array_equal(batch["spent"], batch["point"] + 100)
    np.testing.assert_array_equal(batch["next_spent"], batch["point"] + 200)
    np.testing.assert_allclose(batch["ret"], batch["point"] * 0.5)


def test_replay_buffer_survives_a_checkpoint_round_trip():
    buffer = replay.ReplayBuffer(10)
    values = np.arange(7)
    buffer.add(values, values, values, values * 1.5, values * 0.1, values, values)
    data = io.BytesIO()
    torch.save(buffer.state_dict(), data)
    data.seek(0)
    again = replay.ReplayBuffer.from_state_dict(torch.load(data, weights_only=True))
    assert (again.size, again.cursor, again.capacity) == (7, 7, 10)
    for name in replay.ReplayBuffer.FIELDS:
        np.testing.assert_array_equal(getattr(again, name), getattr(buffer, name))


def _reference_transitions(stream, n, gamma):
    """n-step transitions of one mission's stream, written out the slow, obvious way."""
    out = []
    episode = []
    for step in stream:
        episode.append(step)
        if not step["terminated"]:
            continue
        length = len(episode)
        for tau in range(length):
            k = tau + 1
            while k < length and k < tau + n and not episode[k]["exploratory"]:
                k += 1
            ret = sum(gamma ** (j - tau) * episode[j]["reward"] for j in range(tau, k))
            if k == length:
                discount, nxt = 0.0, episode[length - 1]["next"]
            elif k < tau + n:            # cut before the exploratory action at k
                discount, nxt = gamma ** (k - tau), episode[k]["state"]
            else:
                discount, nxt = gamma ** n, episode[k - 1]["next"]
            first = episode[tau]
            out.append((first["state"], first["action"], round(ret, 9), round(discount, 9),
                        nxt))
        episode = []
    return sorted(out)


@pytest.mark.parametrize("n, gamma, cut", [(1, 0.9, False), (3, 0.5, False), (4, 1.0, True),
                                           (6, 0.8, True)])
def test_nstep_transitions_match_the_definition(n, gamma, cut):
    rng = np.random.default_rng(n)
    num_envs, steps = 3, 60
    streams = [[] for _ in range(num_envs)]
    acc = replay.NStepAccumulator(num_envs, n, gamma)
    emitted = []
    state = rng.integers(0, 1000, size=(num_envs, 2))
    for t in range(steps):
        terminated = rng.random(num_envs) < 0.15
        if t == steps - 1:
            terminated[:] = True
        exploratory = (rng.random(num_envs) < 0.3) if cut else np.zeros(num_envs, bool)
        action = rng.integers(0, 9, num_envs)
        reward = rng.random(num_envs)
        nxt = rng.integers(0, 1000, size=(num_envs, 2))
        for i in range(num_envs):
            streams[i].append({"state": tuple(state[i]), "action": int(action[i]),
                               "reward": float(reward[i]), "next": tuple(nxt[i]),
                               "terminated": bool(terminated[i]),
                               "exploratory": bool(exploratory[i])})
        out = acc.push(state[:, 0], state[:, 1], action, reward, nxt[:, 0], nxt[:, 1],
                       terminated, exploratory if cut else None)
        if out is not None:
            for p, s, a, r, d, np_, ns in zip(*out):
                emitted.append(((int(p), int(s)), int(a), round(float(r), 9),
                                round(float(d), 9), (int(np_), int(ns))))
        fresh = rng.integers(0, 1000, size=(num_envs, 2))
        state = np.where(terminated[:, None], fresh, nxt)
    expected = sorted(t for stream in streams for t in _reference_transitions(stream, n, gamma))
    assert sorted(emitted) == expected


def test_exploring_starts_are_feasible_and_spread(tiny):
    model, _ = tiny
    point, spent = dqn.sample_feasible_states(model, np.random.default_rng(1), 2000)
    assert model.can_return(point, spent).all()
    assert not model.energy.exhausted(spent).any()
    assert len(np.unique(point)) == model.num_points
    assert spent.min() < 5 and spent.max() > model.energy.last_spent - 5


@pytest.mark.parametrize("encoding", ["onehot", "paper", "onehot_phase", "paper_phase"])
def test_torch_observation_equals_the_env_encoding(tiny, encoding):
    model, _ = tiny
    rng = np.random.default_rng(2)
    point = rng.integers(0, model.num_points, 300)
    spent = rng.integers(0, model.energy.last_spent + 12, 300)
    fast = dqn.torch_observation(model, encoding)(point, spent).numpy()
    np.testing.assert_allclose(fast, encode_observation(model, point, spent, encoding),
                               atol=1e-6)


def test_target_network_copies_on_schedule(tiny):
    model, optimal = tiny
    every_step = dqn.new_state(model, quick(target_update_steps=1), 0)
    dqn.train(model, quick(target_update_steps=1), every_step,
              optimal_data=optimal.collected_data, episodes=200)
    frozen_cfg = quick(target_update_steps=10 ** 9)
    frozen = dqn.new_state(model, frozen_cfg, 0)
    initial = dqn.q_state(frozen.q_network)
    dqn.train(model, frozen_cfg, frozen, optimal_data=optimal.collected_data, episodes=200)
    assert every_step.gradient_steps > 50 and frozen.gradient_steps > 50
    for key, value in every_step.q_network.state_dict().items():
        torch.testing.assert_close(every_step.target_network.state_dict()[key], value)
    changed = False
    for key, value in frozen.target_network.state_dict().items():
        torch.testing.assert_close(value, initial[key])
        changed |= not torch.equal(frozen.q_network.state_dict()[key], initial[key])
    assert changed, "the online network must have learned something"


def test_default_preset_reaches_the_optimum_on_a_small_scenario(tiny):
    model, optimal = tiny
    state = dqn.new_state(model, quick(), 0)
    reason = dqn.train(model, quick(), state, optimal_data=optimal.collected_data,
                       episodes=2_400, stop_ratio=0.99)
    assert reason == "ratio", f"best greedy ratio only {state.best_ratio:.3f}"
    assert state.best_result["returned"]
    assert state.best_result["landed_steps"] > 0


def test_paper_preset_is_algorithm_1(tiny):
    model, optimal = tiny
    cfg = dataclasses.replace(dqn.PAPER, learning_starts=64, batch_size=32,
                              eval_every_episodes=10)
    assert (cfg.encoding, cfg.shield, cfg.n_step, cfg.double_dqn, cfg.exploring_starts) == \
        ("paper", False, 1, False, 0.0)
    rewards = dqn.reward_config(model, cfg)
    assert rewards.off_grid_penalty > 0 and rewards.failed_return_penalty > 0
    assert rewards.landing_bonus > 0
    state = dqn.new_state(model, cfg, 0)
    assert state.q_network.obs_size == 4
    dqn.train(model, cfg, state, optimal_data=optimal.collected_data, episodes=60)
    assert state.episodes >= 60 and state.gradient_steps > 0
    # No exploring starts: every mission of Algorithm 1 begins at start_m.
    starts = [row for row in state.metrics if row[3] == "start"]
    assert len(starts) == state.episodes


def test_checkpoint_round_trip_restores_the_run(tiny):
    model, optimal = tiny
    cfg = quick()
    state = dqn.new_state(model, cfg, 3)
    dqn.train(model, cfg, state, optimal_data=optimal.collected_data, episodes=30)
    data = io.BytesIO()
    torch.save(dqn.checkpoint_dict(state, cfg, model.scenario.content_hash), data)
    data.seek(0)
    saved = torch.load(data, weights_only=True)
    cfg2, again = dqn.state_from_checkpoint(model, saved)
    assert cfg2 == cfg
    assert (again.episodes, again.env_steps, again.gradient_steps) == \
        (state.episodes, state.env_steps, state.gradient_steps)
    assert str(again.metrics) == str(state.metrics)   # str: nan losses before learning
    assert again.greedy == state.greedy
    for key, value in state.q_network.state_dict().items():
        torch.testing.assert_close(again.q_network.state_dict()[key], value)
        torch.testing.assert_close(again.target_network.state_dict()[key],
                                   state.target_network.state_dict()[key])
    np.testing.assert_array_equal(again.buffer.ret[:again.buffer.size],
                                  state.buffer.ret[:state.buffer.size])
    assert again.rng.integers(2 ** 62) == state.rng.integers(2 ** 62)
    dqn.train(model, cfg2, again, optimal_data=optimal.collected_data, episodes=45)
    assert again.episodes >= 45
    assert [row[0] for row in again.metrics] == list(range(1, again.episodes + 1))
