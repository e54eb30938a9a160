# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""An ``sb3`` run of a sweep: a Stable-Baselines3 / sb3-contrib agent on our Gymnasium env.

As in ``bench/bench_sb3.py``: ``maskable_ppo`` (sb3-contrib's ``MaskablePPO``, the battery
shield as its action mask in training and flight, our reward scaling, ``envs`` vectorized
missions, the 100 x 100 network of our default preset) or ``dqn`` (SB3's ``DQN`` with its
defaults; it cannot mask, so ``shield: true`` adds our shield in flight). The budget is
``timesteps`` env steps (rounded up by SB3 to whole rollouts), and ``time_limit_s`` stops
it earlier. The row is the greedy policy's mission with expected rates.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from uav_ls_rl.errors import UserError

ALGORITHMS = ("maskable_ppo", "dqn")
DEFAULT_TIMESTEPS = 100_000
INSTALL_HINT = ("method sb3 needs Stable-Baselines3 and sb3-contrib: pip install '.[sweep]' "
                "(or pip install 'uav_ls_rl[sweep]')")


def require_sb3() -> None:
    """A one-line UserError that says how to install SB3, unless it is installed."""
    try:
        import sb3_contrib  # noqa: F401
        import stable_baselines3  # noqa: F401
    except ImportError:
        raise UserError(INSTALL_HINT) from None


def stop_after(seconds: float | None):
    """An SB3 callback that stops ``learn()`` after a wall-clock budget (None: never)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class StopAfter(BaseCallback):
        def __init__(self):
            super().__init__()
            self.start = time.perf_counter()

        def _on_step(self) -> bool:
            return seconds is None or time.perf_counter() - self.start < seconds

    return StopAfter()


def maskable_ppo(model, options: dict[str, Any], seed: int):
    """The agent: sb3-contrib's MaskablePPO, the shield as its mask; its greedy ``choose``."""
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.env_util import make_vec_env

    from uav_ls_rl import dqn
    from uav_ls_rl.env import UavLsEnv, encode_observation

    rewards = dqn.reward_config(model, dqn.DEFAULT)
    envs = make_vec_env(lambda: UavLsEnv(model, rewards=rewards),
                        n_envs=int(options.get("envs", 8)), seed=seed)
    agent = MaskablePPO("MlpPolicy", envs, seed=seed, verbose=0,
                        n_steps=int(options.get("n_steps", 2048)),
                        policy_kwargs={"net_arch": list(dqn.DEFAULT.hidden)})

    def choose(point, spent):
        obs = encode_observation(model, point, spent, "onehot")[0]
        action, _ = agent.predict(obs, action_masks=model.shield_mask(point, spent),
                                  deterministic=True)
        return int(action)
    return agent, choose


def sb3_dqn(model, options: dict[str, Any], seed: int):
    """SB3 DQN with its defaults, and its greedy policy (``shield``: ours added)."""
    import torch
    from stable_baselines3 import DQN

    from uav_ls_rl.env import UavLsEnv, encode_observation

    agent = DQN("MlpPolicy", UavLsEnv(model), seed=seed, verbose=0)
    shield = bool(options.get("shield", False))

    def choose(point, spent):
        obs = torch.from_numpy(encode_observation(model, point, spent, "onehot"))
        with torch.no_grad():
            q = agent.q_net(obs)[0].numpy()
        return int(np.argmax(np.where(model.shield_mask(point, spent), q, -np.inf)
                             if shield else q))
    return agent, choose


def sb3_run(model, options: dict[str, Any], seed: int) -> dict[str, Any]:
    """Train the agent of ``options`` on ``model``, fly its greedy policy: the row's figures."""
    import torch

    from uav_ls_rl.mission import fly

    require_sb3()
    torch.set_num_threads(1)
    build = maskable_ppo if options.get("algorithm", "maskable_ppo") == "maskable_ppo" \
        else sb3_dqn
    agent, choose = build(model, options, seed)
    start = time.perf_counter()
    agent.learn(total_timesteps=int(options.get("timesteps", DEFAULT_TIMESTEPS)),
                callback=stop_after(options.get("time_limit_s")))
    wall = time.perf_counter() - start
    return {"result": fly(model, choose), "env_steps": int(agent.num_timesteps),
            "env_steps_per_s": agent.num_timesteps / max(wall, 1e-9),
            "stopped": "time" if agent.num_timesteps < int(options.get(
                "timesteps", DEFAULT_TIMESTEPS)) else "timesteps"}
