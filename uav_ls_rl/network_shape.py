# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What a Q-network may be, counted without building it (no torch).

The loader (:meth:`uav_ls_rl.policy.QPolicy.load`) refuses any other network and the
trainer's configuration check (:func:`uav_ls_rl.train_config.check_training`) refuses to
start one, both through :func:`check_network_shape`.
"""

from __future__ import annotations

from uav_ls_rl.limits import (MAX_HIDDEN_LAYERS, MAX_HIDDEN_WIDTH, MAX_WEIGHTS_BYTES,
                              WEIGHTS_METADATA_BYTES)
from uav_ls_rl.mission import NUM_ACTIONS


def parameter_count(obs_size: int, hidden: tuple[int, ...], num_actions: int = NUM_ACTIONS,
                    dueling: bool = False) -> int:
    """Weights and biases of the :class:`QNetwork` of this shape (counted, not built)."""
    count, width = 0, obs_size
    for size in hidden:
        count += (width + 1) * size
        width = size
    return count + (width + 1) * (num_actions + (1 if dueling else 0))


def check_network_shape(obs_size: int, hidden: tuple[int, ...],
                        num_actions: int = NUM_ACTIONS, dueling: bool = False) -> None:
    """The one rule for what a Q-network may be; ``ValueError`` saying why it may not.

    At most MAX_HIDDEN_LAYERS hidden layers of 1..MAX_HIDDEN_WIDTH units, and parameters
    that fit a weights file that :meth:`QPolicy.load` reads (MAX_WEIGHTS_BYTES). The loader
    refuses any other network and the trainer refuses to start one.
    """
    if (len(hidden) > MAX_HIDDEN_LAYERS
            or not all(type(h) is int and 1 <= h <= MAX_HIDDEN_WIDTH for h in hidden)):
        raise ValueError(f"hidden layers must be at most {MAX_HIDDEN_LAYERS} of 1.."
                         f"{MAX_HIDDEN_WIDTH} units")
    weights_bytes = 4 * parameter_count(obs_size, hidden, num_actions, dueling)
    room = MAX_WEIGHTS_BYTES - WEIGHTS_METADATA_BYTES
    if weights_bytes > room:
        raise ValueError(f"hidden layers {list(hidden)} on {obs_size:,} inputs need "
                         f"{weights_bytes:,} bytes of weights, above the {room:,} a "
                         f"weights file may hold")
