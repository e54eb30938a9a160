# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The observation encodings of :mod:`uav_ls_rl.env` as torch tensors, for the learners.

The same numbers as :func:`uav_ls_rl.env.encode_observation` (a test holds them equal),
built for batches: what depends on the grid point alone is a table made once per model,
and only the battery columns are computed per call.
"""

from __future__ import annotations

import numpy as np
import torch

from uav_ls_rl.env import (PHASE_SUFFIX, base_encoding, encode_observation, observation_size,
                           phase_columns)
from uav_ls_rl.features import dynamic_columns, static_table
from uav_ls_rl.mission import MissionModel


def torch_observation(model: MissionModel, encoding: str):
    """The torch encoder of ``encoding``: ``(point, spent) -> (N, obs_size)``.

    ``fourier`` has its own form (:class:`TorchFeatures`, three battery-dependent columns);
    the others are one table look-up (:class:`TorchObservation`); a ``_phase`` encoding is
    its base's with the phase columns after it (:class:`TorchPhase`).
    """
    if encoding.endswith(PHASE_SUFFIX):
        return TorchPhase(model, torch_observation(model, base_encoding(encoding)))
    if encoding == "fourier":
        return TorchFeatures(model)
    return TorchObservation(model, encoding)


class TorchObservation:
    """The one-battery-column encodings (``paper``, ``onehot``) as a table look-up."""

    def __init__(self, model: MissionModel, encoding: str):
        points = np.arange(model.num_points)
        full = encode_observation(model, points, np.zeros_like(points), encoding)
        self.battery_column = 2 if encoding == "paper" else observation_size(model, encoding) - 2
        full[:, self.battery_column] = 0.0
        self.table = torch.from_numpy(full)
        self.battery_units = float(model.energy.battery_units)

    def __call__(self, point: np.ndarray, spent: np.ndarray) -> torch.Tensor:
        """Observations ``(N, obs_size)`` for grid points and spent units."""
        obs = self.table[torch.from_numpy(np.asarray(point, dtype=np.int64))].clone()
        battery = (self.battery_units - np.asarray(spent, dtype=np.float32)) / self.battery_units
        obs[:, self.battery_column] = torch.from_numpy(
            np.clip(battery, 0.0, 1.0).astype(np.float32))
        return obs


class TorchFeatures:
    """The ``fourier`` encoding (:func:`uav_ls_rl.features.encode`) with its table in torch."""

    def __init__(self, model: MissionModel):
        self.model = model
        self.table = torch.from_numpy(static_table(model).copy())

    def __call__(self, point: np.ndarray, spent: np.ndarray) -> torch.Tensor:
        """Observations ``(N, SIZE)`` for grid points and spent units."""
        point = np.asarray(point, dtype=np.int64)
        static = self.table[torch.from_numpy(point)]
        dynamic = torch.from_numpy(dynamic_columns(self.model, point, spent))
        return torch.cat([static, dynamic], dim=1)


class TorchPhase:
    """A base encoder followed by :func:`uav_ls_rl.env.phase_columns`."""

    def __init__(self, model: MissionModel, base):
        self.model, self.base = model, base

    def __call__(self, point: np.ndarray, spent: np.ndarray) -> torch.Tensor:
        """Observations ``(N, base size + 2)`` for grid points and spent units."""
        phase = torch.from_numpy(phase_columns(self.model, np.asarray(spent)))
        return torch.cat([self.base(point, spent), phase], dim=1)
