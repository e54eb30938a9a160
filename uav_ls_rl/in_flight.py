# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The missions under way in a batched trainer, as its checkpoint keeps them.

A run stops (its episode budget, a time limit, Ctrl-C) with missions under way. A
checkpoint of the learner alone would restart them on resume, with a new fading
generator, and the resumed run would part from the run that was never stopped.
:class:`MissionsInFlight` is the run's live view of those missions; the checkpoint stores
its :meth:`~MissionsInFlight.snapshot` (``TrainState.in_flight``): each mission's points,
spent battery, collected data, steps and done flag, the env's fading generator, the
n-step accumulator's pending steps, how each mission started and the last loss (the
metric rows' ``loss``). :meth:`~MissionsInFlight.restore` puts them back into a fresh env
and accumulator, so that a resumed run under an episode budget ends as the uninterrupted
one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from uav_ls_rl.checkpoint import rng_from_state, rng_state

#: The batched env's per-mission arrays, and the n-step accumulator's.
ENV_ARRAYS = ("point", "spent", "collected", "steps", "done")
NSTEP_ARRAYS = ("point", "spent", "action", "reward", "episode_start")


class MissionsInFlight:
    """The env, the accumulator, each mission's start kind and the last loss of a run."""

    def __init__(self, env, nstep, kind: np.ndarray, last_loss: float):
        self.env, self.nstep, self.kind, self.last_loss = env, nstep, kind, last_loss

    def snapshot(self) -> dict[str, Any]:
        """The missions as tensors, strings and numbers (``torch.load(weights_only=True)``)."""
        return {"env": {name: torch.from_numpy(np.array(getattr(self.env, name)))
                        for name in ENV_ARRAYS},
                "env_rng": rng_state(self.env.rng),
                "nstep": {name: torch.from_numpy(np.array(getattr(self.nstep, name)))
                          for name in NSTEP_ARRAYS},
                "nstep_t": int(self.nstep.t), "kind": [str(k) for k in self.kind],
                "last_loss": float(self.last_loss)}

    @classmethod
    def restore(cls, saved: dict[str, Any], env, nstep) -> "MissionsInFlight":
        """Put a :meth:`snapshot` into a fresh ``env`` and ``nstep`` of the same run.

        ``ValueError`` when the snapshot is not of that shape (a corrupt checkpoint).
        """
        for part, names, arrays in (("env", ENV_ARRAYS, env), ("nstep", NSTEP_ARRAYS, nstep)):
            for name in names:
                fresh = getattr(arrays, name)
                value = saved[part][name].numpy()
                if value.shape != fresh.shape or value.dtype != fresh.dtype:
                    raise ValueError(f"missions in flight: {part}.{name} is {value.dtype}"
                                     f"{list(value.shape)}, not {fresh.dtype}"
                                     f"{list(fresh.shape)}")
                setattr(arrays, name, value.copy())
        kind = np.array(saved["kind"], dtype=object)
        if kind.shape != (env.num_envs,):
            raise ValueError("missions in flight: one start kind per mission expected")
        env.rng = rng_from_state(None, saved["env_rng"])
        nstep.t = int(saved["nstep_t"])
        return cls(env, nstep, kind, float(saved["last_loss"]))
