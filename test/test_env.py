# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The Gymnasium env and the batched env: API conformance and step-for-step agreement."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uav_ls_rl.env import BatchedMissionEnv, RewardConfig, UavLsEnv, encode_observation
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.scenario import load_scenario


@pytest.fixture(scope="module")
def model():
    return MissionModel(load_scenario("paper_fig4_beta0.1"))


@pytest.mark.parametrize("encoding", ["paper", "onehot", "onehot_phase"])
def test_gymnasium_env_checker_passes(model, encoding):
    env = UavLsEnv(model, encoding=encoding)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["point_m"] == [0.0, 0.0] and info["battery_j"] == 31 * 3600


def test_batched_and_gym_env_agree_step_for_step(model):
    """N gym missions and one batch of N, fed the same actions, give the same everything."""
    rng = np.random.default_rng(1)
    num = 6
    batch = BatchedMissionEnv(model, num, rates="expected")
    envs = [UavLsEnv(model, rates="expected") for _ in range(num)]
    obs_b = batch.reset()
    obs_g = [env.reset(seed=i)[0] for i, env in enumerate(envs)]
    assert np.array_equal(obs_b, np.stack(obs_g))
    done = np.zeros(num, dtype=bool)
    steps = 0
    while not done.all():
        mask = batch.safe_action_mask()
        actions = np.array([rng.choice(np.flatnonzero(m)) if m.any() else 0 for m in mask])
        obs_b, rew_b, term_b, info_b = batch.step(actions)
        for i, env in enumerate(envs):
            if done[i]:
                assert rew_b[i] == 0 and not term_b[i]
                continue
            assert np.array_equal(env.action_masks(), mask[i])
            obs, rew, term, trunc, info = env.step(actions[i])
            assert np.array_equal(obs, obs_b[i]) and rew == rew_b[i] and term == term_b[i]
            assert not trunc and info["returned"] == bool(info_b["returned"][i])
        done |= term_b
        steps += 1
    assert steps > 30
    assert np.array_equal(batch.collected, [env.unwrapped.batch.collected[0] for env in envs])
    assert info_b["returned"].all()  # the shield brought every mission home


def test_sampled_rewards_average_to_expected_rates(model):
    batch = BatchedMissionEnv(model, 20_000, rates="sampled", seed=5)
    batch.reset()
    _, reward, _, info = batch.step(np.full(20_000, 2))  # everyone to (100, 100)
    expect = model.collected(model.index_of((100, 100)))
    assert abs(reward.mean() - expect) < 5 * reward.std() / np.sqrt(len(reward))
    assert reward.std() > 0


def test_finished_missions_do_not_move(model):
    batch = BatchedMissionEnv(model, 2, rates="expected")
    batch.reset()
    batch.spent[0] = model.energy.last_spent    # one flying step left for mission 0
    _, _, term, _ = batch.step(np.array([1, 1]))
    assert term.tolist() == [True, False]
    frozen = (batch.point[0], batch.spent[0], batch.collected[0])
    _, reward, term, _ = batch.step(np.array([3, 3]))
    assert (batch.point[0], batch.spent[0], batch.collected[0]) == frozen
    assert reward[0] == 0 and not term[0] and batch.steps.tolist() == [1, 2]


def test_reward_shaping_terms(model):
    rewards = RewardConfig(scale=0.5, off_grid_penalty=3.0, failed_return_penalty=100.0,
                           landing_bonus=7.0)
    batch = BatchedMissionEnv(model, 3, rates="expected", rewards=rewards)
    batch.reset()
    _, reward, _, info = batch.step(np.array([5, 1, 0]))   # off grid / move / hover
    data = info["data"]
    assert reward[0] == pytest.approx(0.5 * data[0] - 3.0) and info["off_grid"][0]
    assert reward[1] == pytest.approx(0.5 * data[1])
    batch.point[:] = model.index_of((600, 600))             # a landing spot
    _, reward, _, info = batch.step(np.array([0, 0, 1]))
    assert info["landed"].tolist() == [True, True, False]
    assert reward[0] == pytest.approx(0.5 * info["data"][0] + 7.0)
    _, reward, _, info = batch.step(np.array([0, 0, 1]))    # the bonus is once per mission
    assert reward[0] == pytest.approx(0.5 * info["data"][0])
    batch.spent[:] = model.energy.last_spent
    _, reward, term, info = batch.step(np.array([0, 0, 0]))
    assert term.all() and not info["returned"].any()
    assert reward[2] == pytest.approx(0.5 * info["data"][2] - 100.0)


def test_observation_encodings(model):
    point = np.array([model.index_of((600, 600)), model.index_of((300, 0))])
    spent = np.array([0, model.energy.last_spent])
    paper = encode_observation(model, point, spent, "paper")
    assert paper.dtype == np.float32
    assert np.allclose(paper[0], [0.6, 0.6, 1.0, 1.0]) and paper[1, 3] == 0
    onehot = encode_observation(model, point, spent, "onehot")
    assert onehot.shape == (2, model.num_points + 2)
    assert onehot[0, point[0]] == 1 and onehot[:, :-2].sum() == 2
    assert np.allclose(onehot[:, -2], paper[:, 2])
