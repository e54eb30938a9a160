# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A run of ``uav-ls-rl adapt``: missions in the true world, and the checkpoint to resume it.

A learner (:class:`uav_ls_rl.adapt.Learner`) is a function of the tuples it measured
(replaying them into a fresh learner gives the same state bit for bit), so the checkpoint holds the
nominal weights, every mission's measured tuples, the scores of the missions flown and the
two random streams (the world's fading, the learner's); :func:`resume` rebuilds the run
exactly where it stopped: a resumed run flies the same missions as one never interrupted.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uav_ls_rl.adapt.config import AdaptConfig, check_compatible
from uav_ls_rl.adapt.learners import make_learner
from uav_ls_rl.adapt.world import Flown, World, fly_mission
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionResult
from uav_ls_rl.policy import QPolicy
from uav_ls_rl.scenario import Scenario

CHECKPOINT_FORMAT = "uav_ls_rl.adapt_checkpoint"


def _rng_json(rng: np.random.Generator) -> str:
    return json.dumps(rng.bit_generator.state)


def _set_rng(rng: np.random.Generator, text: str) -> None:
    rng.bit_generator.state = json.loads(text)


class AdaptRun:
    """The learner, the world and the missions flown so far."""

    def __init__(self, nominal: Scenario, true: Scenario, policy: QPolicy, method: str,
                 seed: int):
        check_compatible(nominal, true)
        self.nominal, self.true = nominal, true
        self.method, self.seed = method, int(seed)
        self.start_state = {k: v.detach().clone() for k, v in policy.network.state_dict().items()}
        self.start_metadata = dict(policy.metadata)
        self.world = World(true, seed=seed)
        self.learner = make_learner(nominal, policy.network, policy.metadata,
                                    AdaptConfig(method=method, seed=seed + 1))
        self.flown: list[Flown] = []

    def fly_next(self) -> Flown:
        """Fly one learning mission and learn from it."""
        self.flown.append(fly_mission(self.world, self.learner.policy(), self.learner.observe))
        self.learner.end_mission()
        return self.flown[-1]

    def checkpoint(self) -> dict[str, Any]:
        """Everything :func:`resume` needs, in ``weights_only``-loadable types.

        Taken before the kept network is fitted, so that fitting for the weights written
        on an interruption does not change what a resumed run does.
        """
        return {"format": CHECKPOINT_FORMAT, "format_version": 1,
                "scenario_hash": self.nominal.content_hash,
                "world_hash": self.true.content_hash, "method": self.method, "seed": self.seed,
                "network": self.start_state, "metadata": self.start_metadata,
                "measured": [torch.from_numpy(m) for m in self.learner.measured],
                "flown": [{"collected_data": f.result.collected_data, "ratio": f.ratio,
                           "returned": f.result.returned} for f in self.flown],
                "learner_rng": _rng_json(self.learner.rng),
                "world_rng": _rng_json(self.world.rng)}


def resume(saved: Any, path: Path, nominal: Scenario, true: Scenario) -> AdaptRun:
    """The run of a checkpoint, checked against the scenario and world (UserError)."""
    if not isinstance(saved, dict) or saved.get("format") != CHECKPOINT_FORMAT:
        raise UserError(f"{path}: not a uav_ls_rl adaptation checkpoint")
    for key, scenario, option in (("scenario_hash", nominal, "--scenario"),
                                  ("world_hash", true, "--world")):
        if saved.get(key) != scenario.content_hash:
            raise UserError(f"{path}: checkpoint is for another {option} (hash "
                            f"{str(saved.get(key))[:12]}), not '{scenario.name}' (hash "
                            f"{scenario.content_hash[:12]})")
    try:
        from uav_ls_rl.mission import MissionModel
        from uav_ls_rl.policy import _checked_network
        model = MissionModel(nominal)
        network = _checked_network(model, saved["metadata"], saved["network"])
        run = AdaptRun(nominal, true, QPolicy(network, model, saved["metadata"]),
                       str(saved["method"]), int(saved["seed"]))
        run.learner.replay([np.asarray(m.numpy(), dtype=float) for m in saved["measured"]])
        run.flown = [Flown(MissionResult(float(f["collected_data"]), [], [], [],
                                         bool(f["returned"])), float(f["ratio"]))
                     for f in saved["flown"]]
        if len(run.flown) != run.learner.missions:
            raise ValueError("missions and measurements disagree")
        _set_rng(run.learner.rng, saved["learner_rng"])
        _set_rng(run.world.rng, saved["world_rng"])
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as exc:
        reason = f"missing key {exc}" if isinstance(exc, KeyError) else (
            str(exc).splitlines()[0][:100] if str(exc) else exc.__class__.__name__)
        raise UserError(f"{path}: corrupt adaptation checkpoint ({reason})") from None
    return run
