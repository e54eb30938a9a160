# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The deployed policy: a trained Q-network, greedy on Q, masked by the battery shield.

Weights files are ``torch.save`` of a plain dict ``{"format", "metadata", "state_dict"}``
that ``torch.load(weights_only=True)`` reads back: no pickled classes, only dicts, lists,
strings, numbers and tensors. The metadata names the scenario by its content hash, so a
policy is never flown on a scenario it was not trained for.

Used by ``uav-ls-rl evaluate``, the trainer's greedy checks and the ROS ``policy_node``.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from uav_ls_rl.env import OBSERVATION_ENCODINGS, encode_observation, observation_size
from uav_ls_rl.errors import UserError
from uav_ls_rl.files import atomic_path, load_torch_file, shown_path
from uav_ls_rl.limits import MAX_WEIGHTS_BYTES
from uav_ls_rl.mission import NUM_ACTIONS, MissionModel
from uav_ls_rl.network_shape import check_network_shape, parameter_count  # noqa: F401
from uav_ls_rl.scenario import Scenario

#: Value of the ``format`` key of every weights file this package writes.
WEIGHTS_FORMAT = "uav_ls_rl.qnet"
#: Version of the layout; bumped when old files can no longer be read.
WEIGHTS_FORMAT_VERSION = 1
#: Where the shipped weights live (installed as package data).
SHIPPED_WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


class QNetwork(nn.Module):
    """The paper's Q-net: observation -> hidden ReLU layers -> one Q-value per action.

    ``dueling`` splits the last layer into a state value and per-action advantages
    (``Q = V + A - mean(A)``): on fine grids the actions' values differ by about 1% of the
    value itself, and a separate advantage head learns those differences far more precisely.
    """

    def __init__(self, obs_size: int, hidden: tuple[int, ...] = (100, 100),
                 num_actions: int = NUM_ACTIONS, dueling: bool = False):
        super().__init__()
        layers: list[nn.Module] = []
        width = obs_size
        for size in hidden:
            layers += [nn.Linear(width, size), nn.ReLU()]
            width = size
        if dueling:
            self.value = nn.Linear(width, 1)
            self.advantage = nn.Linear(width, num_actions)
        else:
            layers.append(nn.Linear(width, num_actions))
        self.layers = nn.Sequential(*layers)
        self.obs_size = obs_size
        self.hidden = tuple(int(h) for h in hidden)
        self.num_actions = num_actions
        self.dueling = bool(dueling)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Q-values ``(N, num_actions)`` for observations ``(N, obs_size)``."""
        out = self.layers(obs)
        if not self.dueling:
            return out
        advantage = self.advantage(out)
        return self.value(out) + advantage - advantage.mean(dim=1, keepdim=True)


def check_finite_network(network: QNetwork, model: MissionModel, encoding: str) -> None:
    """``ValueError`` unless every weight, and the Q-values on the model's states, are finite.

    The states are 256 grid points spread over the grid at four battery levels: enough to
    catch weights so large that a forward pass overflows.
    """
    for name, tensor in network.state_dict().items():
        if not torch.isfinite(tensor).all():
            raise ValueError(f"{name} holds NaN or infinite values")
    points = np.unique(np.linspace(0, model.num_points - 1, 256).astype(np.int64))
    spent = np.minimum(np.arange(len(points)) % 4 * (max(model.energy.last_spent, 0) // 3),
                       max(model.energy.last_spent, 0))
    with torch.inference_mode():
        q = network(torch.from_numpy(encode_observation(model, points, spent, encoding)))
    if not torch.isfinite(q).all():
        raise ValueError("the network gives NaN or infinite Q-values")


def _plain(value: Any, key: str = "metadata") -> Any:
    """``value`` as plain dicts, lists, str, int, float, bool and None (weights_only-safe)."""
    if value is None or type(value) in (bool, int, float, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):          # str subclasses such as torch's TorchVersion
        return str(value)
    if isinstance(value, dict):
        return {str(k): _plain(v, f"{key}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{key}[{i}]") for i, v in enumerate(value)]
    raise TypeError(f"{key}: {type(value).__name__} cannot be stored in a weights file")


#: The weights file in a ``train`` or ``adapt`` output folder.
POLICY_FILE = "policy.pt"


def resolve_weights(path: str | os.PathLike | None) -> Path | None:
    """A ``--weights`` value as every command reads it: a file, or an output folder's file.

    A folder (what ``train --out`` or ``adapt --out`` wrote) means its :data:`POLICY_FILE`;
    None stays None (the shipped weights of the scenario).
    """
    if path is None:
        return None
    path = Path(path)
    return path / POLICY_FILE if path.is_dir() else path


def save_policy(path: str | os.PathLike, network: QNetwork, metadata: dict) -> None:
    """Write weights plus metadata atomically, in the layout :meth:`QPolicy.load` reads.

    ``metadata`` must hold only plain values (dict, list, str, numbers, bool, None) so that
    the file loads with ``weights_only=True``; the network's shape is added here.
    """
    meta = _plain(dict(metadata))
    meta.update({"obs_size": int(network.obs_size), "hidden": list(network.hidden),
                 "num_actions": int(network.num_actions), "dueling": network.dueling})
    state = {k: v.detach().cpu().clone() for k, v in network.state_dict().items()}
    payload = {"format": WEIGHTS_FORMAT, "format_version": WEIGHTS_FORMAT_VERSION,
               "metadata": meta, "state_dict": state}
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def _read(path: Path) -> dict[str, Any]:
    """Load and check the outer layout of a weights file, or raise a one-line UserError."""
    payload = load_torch_file(path, "weights file", MAX_WEIGHTS_BYTES)
    if (not isinstance(payload, dict) or payload.get("format") != WEIGHTS_FORMAT
            or not isinstance(payload.get("metadata"), dict)
            or not isinstance(payload.get("state_dict"), dict)):
        raise UserError(f"{path}: not a uav_ls_rl weights file (foreign torch file)")
    if payload.get("format_version") != WEIGHTS_FORMAT_VERSION:
        raise UserError(f"{path}: weights format version {payload.get('format_version')!r} "
                        f"is not supported (expected {WEIGHTS_FORMAT_VERSION})")
    return payload


@functools.lru_cache(maxsize=64)
def _metadata_cached(path: str, mtime_ns: int, size: int) -> dict[str, Any] | None:
    try:
        return _read(Path(path))["metadata"]
    except UserError:
        return None


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The metadata of a weights file (UserError if it is not one)."""
    return _read(Path(path))["metadata"]


def shipped_weights() -> dict[str, Path]:
    """Shipped weights files by the scenario hash they were trained for."""
    found: dict[str, Path] = {}
    if SHIPPED_WEIGHTS_DIR.is_dir():
        for path in sorted(SHIPPED_WEIGHTS_DIR.glob("*.pt")):
            stat = path.stat()
            meta = _metadata_cached(str(path), stat.st_mtime_ns, stat.st_size)
            if meta is not None and isinstance(meta.get("scenario_hash"), str):
                found.setdefault(meta["scenario_hash"], path)
    return found


def find_shipped_weights(scenario: Scenario) -> Path:
    """The shipped weights for this scenario, or a UserError saying there are none."""
    path = shipped_weights().get(scenario.content_hash)
    if path is None:
        raise UserError(f"no shipped weights for scenario '{scenario.name}' (hash "
                        f"{scenario.content_hash[:12]}); train some with 'uav-ls-rl train "
                        f"--scenario FILE --out DIR' and pass --weights DIR/policy.pt")
    return path


#: Metadata keys that must be real booleans (``shield: "no"`` is not false, it is refused).
BOOLEAN_METADATA = ("shield", "dueling")


def _checked_network(model: MissionModel, meta: dict[str, Any], state: dict) -> QNetwork:
    """The network a weights file describes, or ``ValueError`` saying why it cannot fly.

    The one load-time check of weights: the layout fits the scenario (observation size,
    nine actions, a shape :func:`check_network_shape` admits, real booleans), every tensor
    has its layer's shape and only finite values, and the Q-values it gives on the
    scenario's states are finite (:func:`check_finite_network`).
    """
    encoding = meta["encoding"]
    if encoding not in OBSERVATION_ENCODINGS:
        raise ValueError(f"unknown observation encoding {str(encoding)[:20]!r}")
    obs_size = int(meta["obs_size"])
    if obs_size != observation_size(model, encoding):
        raise ValueError("observation size does not match the scenario")
    if int(meta["num_actions"]) != NUM_ACTIONS:
        raise ValueError(f"num_actions is {int(meta['num_actions'])}, the model has "
                         f"{NUM_ACTIONS} actions")
    if not isinstance(meta["hidden"], list) or not all(type(h) is int for h in meta["hidden"]):
        raise ValueError("hidden must be a list of integers")
    for key in BOOLEAN_METADATA:
        if key in meta and not isinstance(meta[key], bool):
            raise ValueError(f"{key} must be true or false, not "
                             f"{str(meta[key])[:20]!r}")
    hidden = tuple(meta["hidden"])
    dueling = meta.get("dueling", False)
    check_network_shape(obs_size, hidden, NUM_ACTIONS, dueling)
    if not all(isinstance(v, torch.Tensor) and v.is_floating_point() for v in state.values()):
        raise ValueError("state_dict holds a value that is not a float tensor")
    network = QNetwork(obs_size, hidden, NUM_ACTIONS, dueling)
    network.load_state_dict(state)   # RuntimeError on a missing key or a wrong shape
    check_finite_network(network, model, encoding)
    return network.eval()


class QPolicy:
    """A trained Q-network bound to the scenario it was trained for.

    ``act`` is greedy on Q; with ``shield`` it only picks among ``model.shield_mask``, so
    the final point stays within battery reach (beyond return, the mask falls back to plain
    greedy).
    """

    def __init__(self, network: QNetwork, model: MissionModel, metadata: dict[str, Any],
                 path: Path | None = None):
        self.network = network.eval()
        self.model = model
        self.metadata = metadata
        self.path = path
        self.encoding: str = metadata["encoding"]
        self._all_actions = np.arange(NUM_ACTIONS)

    @classmethod
    def load(cls, weights: str | os.PathLike | None, scenario: Scenario) -> "QPolicy":
        """Load weights for ``scenario``; ``None`` picks the shipped weights whose hash matches.

        Weights adapted by ``uav-ls-rl adapt`` also load for the world they were adapted to.

        Raises a one-line :class:`UserError` if none are shipped, if the file is corrupt or
        foreign, or if it was trained for another scenario.
        """
        path = find_shipped_weights(scenario) if weights is None else Path(weights)
        payload = _read(path)
        meta = payload["metadata"]
        trained_for = meta.get("scenario_hash")
        adapted = meta.get("adapted")
        adapted_to = adapted.get("world_hash") if isinstance(adapted, dict) else None
        if scenario.content_hash not in (trained_for, adapted_to):
            raise UserError(
                f"{path}: weights were trained for scenario '{meta.get('scenario_name')}' "
                f"(hash {str(trained_for)[:12]}), not for '{scenario.name}' (hash "
                f"{scenario.content_hash[:12]}); train weights for this scenario")
        model = MissionModel(scenario)
        try:
            network = _checked_network(model, meta, payload["state_dict"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
            raise UserError(f"{shown_path(path)}: corrupt weights file ({reason[:120]})") \
                from None
        return cls(network, model, meta, path)

    def q_values(self, point, spent) -> np.ndarray:
        """Q-values ``(N, 9)`` for missions at flat grid ``point`` with ``spent`` units."""
        obs = encode_observation(self.model, point, spent, self.encoding)
        with torch.inference_mode():
            return self.network(torch.from_numpy(obs)).numpy()

    def act(self, point, spent, shield: bool = True):
        """Greedy action(s) 0..8: an int for scalar inputs, an array for arrays."""
        scalar = np.ndim(point) == 0 and np.ndim(spent) == 0
        point_arr = np.atleast_1d(np.asarray(point, dtype=np.int64))
        spent_arr = np.atleast_1d(np.asarray(spent, dtype=np.int64))
        point_arr, spent_arr = np.broadcast_arrays(point_arr, spent_arr)
        q = self.q_values(point_arr, spent_arr)
        if shield:
            q = np.where(self.model.shield_mask(point_arr, spent_arr), q, -np.inf)
        action = q.argmax(axis=1)
        return int(action[0]) if scalar else action
