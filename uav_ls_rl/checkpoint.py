# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The state of a training run (:class:`TrainState`) and its checkpoints.

A checkpoint is written by walking the fields of :class:`TrainState`: each value is stored
by the codec of its type (:data:`CODECS`: networks and the optimizer as state dicts, the
replay buffer as arrays, the numpy generator with its big integers as strings, rows as
lists), so a field added to the dataclass is saved and restored with no further change.
Everything is of the types ``torch.load(weights_only=True)`` reads. A live part of the run
(:class:`Snapshotting`: the fleet trainer's missions in flight, ``in_flight``) is stored
as its snapshot and comes back as that snapshot, for the trainer to put back.

Format 2 (this one) keeps the fields under ``"state"``; format 1, written by earlier
versions, kept the counters in a mapping of their own and still loads
(:func:`upgrade_format_1`); format-2 checkpoints written before a field of
:data:`LATER_FIELDS` existed load with its default. A newer format is refused in one line.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, fields
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np
import torch
from torch import nn

from uav_ls_rl.env import observation_size
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.policy import QNetwork
from uav_ls_rl.replay import ReplayBuffer
from uav_ls_rl.train_config import DqnConfig, config_from_dict

FORMAT = "uav_ls_rl.checkpoint"
FORMAT_VERSION = 2

METRIC_COLUMNS = ("episode", "env_steps", "wall_s", "start", "collected_data", "steps",
                  "epsilon", "loss")
GREEDY_COLUMNS = ("episode", "env_steps", "wall_s", "collected_data", "ratio", "returned")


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
    metrics: list[tuple] = field(default_factory=list)      # per finished mission, METRIC_COLUMNS
    greedy: list[tuple] = field(default_factory=list)       # per greedy check, GREEDY_COLUMNS
    stage_start_episode: int = 0                # epsilon counts episodes from here
    stages: list[tuple] = field(default_factory=list)       # coarse stages (curriculum)
    in_flight: Any = None   # the missions under way (a Snapshotting while training, else saved)


#: Fields that format-2 checkpoints written before them lack: absent, they keep the default.
LATER_FIELDS = ("in_flight",)


@runtime_checkable
class Snapshotting(Protocol):
    """A live part of the run that a checkpoint stores as its :meth:`snapshot`."""

    def snapshot(self) -> dict[str, Any]:
        """Its state in weights_only-loadable types."""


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


def q_state(network: nn.Module) -> dict[str, torch.Tensor]:
    """A detached copy of a network's parameters."""
    return {k: v.detach().clone() for k, v in network.state_dict().items()}


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """A numpy generator's state with its big integers as strings (weights_only-safe)."""
    raw = rng.bit_generator.state
    return {"bit_generator": raw["bit_generator"],
            "state": {k: str(v) for k, v in raw["state"].items()},
            "has_uint32": int(raw["has_uint32"]), "uinteger": int(raw["uinteger"])}


def rng_from_state(_, saved: dict[str, Any]) -> np.random.Generator:
    rng = np.random.default_rng()
    rng.bit_generator.state = {"bit_generator": saved["bit_generator"],
                               "state": {k: int(v) for k, v in saved["state"].items()},
                               "has_uint32": saved["has_uint32"], "uinteger": saved["uinteger"]}
    return rng


def _load_into(fresh, saved):
    fresh.load_state_dict(saved)
    return fresh


#: ``(type, encode(value), decode(fresh value, saved))`` by the type of a field's value in a
#: fresh state; the first that matches applies. Numbers are checked for their type, values
#: that start as None (the best weights and mission, first times) are stored as they are.
CODECS: tuple[tuple[type, Callable[[Any], Any], Callable[[Any, Any], Any]], ...] = (
    (nn.Module, q_state, _load_into),
    (torch.optim.Optimizer, lambda optimizer: optimizer.state_dict(), _load_into),
    (ReplayBuffer, lambda buffer: buffer.state_dict(),
     lambda _, saved: ReplayBuffer.from_state_dict(saved)),
    (np.random.Generator, rng_state, rng_from_state),
    (Snapshotting, lambda live: live.snapshot(), lambda _, saved: saved),
    (list, lambda rows: [list(row) for row in rows], lambda _, rows: [tuple(r) for r in rows]),
    (float, float, lambda _, saved: float(saved)),
    (int, int, lambda _, saved: int(saved)),
)


def _codec(value):
    for kind, encode, decode in CODECS:
        if isinstance(value, kind):
            return encode, decode
    return (lambda v: v), (lambda _, saved: saved)


def checkpoint_dict(state: TrainState, cfg: DqnConfig, scenario_hash: str) -> dict[str, Any]:
    """Everything :func:`state_from_checkpoint` needs, in weights_only-loadable types."""
    return {"format": FORMAT, "format_version": FORMAT_VERSION,
            "scenario_hash": scenario_hash, "config": cfg.to_dict(),
            "torch_rng": torch.get_rng_state(),
            "state": {f.name: _codec(getattr(state, f.name))[0](getattr(state, f.name))
                      for f in fields(TrainState)}}


def save_checkpoint(path, state: TrainState, cfg: DqnConfig, scenario_hash: str,
                    seed: int) -> None:
    """Write :func:`checkpoint_dict` (plus the run's seed) atomically to ``path``."""
    from uav_ls_rl.files import atomic_path
    checkpoint = checkpoint_dict(state, cfg, scenario_hash)
    checkpoint["seed"] = int(seed)
    with atomic_path(path) as tmp:
        torch.save(checkpoint, tmp)


def upgrade_format_1(saved: dict[str, Any]) -> dict[str, Any]:
    """A format-1 checkpoint in format 2: its counters were a mapping beside the fields.

    Format 1 had no ``best_score`` before the curriculum's seeds (the ratio stood for it),
    and no ``stage_start_episode`` or ``stages``; their format-1 defaults apply.
    """
    state = {name: saved[name] for name in ("q_network", "target_network", "optimizer",
                                            "buffer", "rng", "best_state", "best_result",
                                            "metrics", "greedy")}
    counters = dict(saved["counters"])
    counters.setdefault("best_score", counters["best_ratio"])
    counters.setdefault("stage_start_episode", 0)
    state.update(counters, stages=saved.get("stages", []))
    envelope = {k: v for k, v in saved.items() if k not in state and k != "counters"}
    return dict(envelope, format_version=FORMAT_VERSION, state=state)


def state_from_checkpoint(model: MissionModel, saved: dict[str, Any]) -> tuple[DqnConfig,
                                                                               TrainState]:
    """Rebuild configuration and training state from :func:`checkpoint_dict`.

    Restores the torch generator too. A field missing from the checkpoint is a KeyError
    (a corrupt checkpoint); a format newer than this one is a :class:`UserError`.
    """
    version = saved.get("format_version")
    if version == 1:
        saved = upgrade_format_1(saved)
    elif version != FORMAT_VERSION:
        raise UserError(f"checkpoint format {version!r} is not one this version of uav_ls_rl "
                        f"reads (1 to {FORMAT_VERSION}): resume it with the version that "
                        f"wrote it")
    cfg = config_from_dict(saved["config"])
    return cfg, restore_state(new_state(model, cfg, 0), saved)


def restore_state(state: TrainState, saved: dict[str, Any]) -> TrainState:
    """Fill a fresh ``state`` with a format-2 checkpoint's fields; restore the torch generator."""
    values = saved["state"]
    for f in fields(TrainState):
        fresh = getattr(state, f.name)
        if f.name in LATER_FIELDS and f.name not in values:
            continue
        setattr(state, f.name, _codec(fresh)[1](fresh, values[f.name]))
    torch.set_rng_state(saved["torch_rng"])
    return state
