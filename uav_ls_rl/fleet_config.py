# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The fleet learner's configuration, and the ``--config`` / ``--set`` layers that change it.

:class:`FleetDqnConfig` uses the single-UAV trainer's names (:class:`DqnConfig`) where a
setting means the same, and each such value is checked by the same rule
(``train_config``'s field check: types, ranges, fractions). The fleet's own settings are
``plan_starts`` and ``demo_fraction`` (fractions) and ``rates`` (``sampled`` or
``expected``). Like ``train_config`` it imports no torch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from uav_ls_rl.errors import UserError
from uav_ls_rl.limits import quoted
from uav_ls_rl.train_config import _check as check_field, DqnConfig, refuse_unknown

#: How the learner's missions draw the users' rates.
FLEET_RATES = ("sampled", "expected")
#: The fleet's own fractions, in [0, 1].
_FLEET_FRACTIONS = ("plan_starts", "demo_fraction")


@dataclass(frozen=True)
class FleetDqnConfig:
    """Every hyperparameter of one fleet training run (the names of :class:`DqnConfig`)."""

    hidden: tuple[int, ...] = (128, 128)
    num_envs: int = 32
    gamma: float = 1.0
    n_step: int = 32
    n_step_cut: bool = True
    double_dqn: bool = True
    exploring_starts: float = 0.5     # missions started in a random feasible fleet state
    plan_starts: float = 0.3          # missions started on the reference mission
    demo_fraction: float = 0.25       # of each minibatch: the reference mission's own steps
    learning_rate: float = 1e-3
    adam_eps: float = 1e-8
    batch_size: int = 256
    buffer_size: int = 200_000
    learning_starts: int = 2_000
    gradient_steps: int = 2
    target_update_steps: int = 100
    huber_delta: float = 1.0
    max_grad_norm: float = 10.0
    eps_start: float = 1.0
    eps_end: float = 0.02
    eps_decay_episodes: float = 300.0
    reward_divisor: float = 10.0
    failed_return_penalty: float = 1.0   # per UAV away from its final point at the end
    eval_every_episodes: int = 50
    rates: str = "sampled"
    torch_threads: int = 1

    to_dict = DqnConfig.to_dict   # plain values for the weights metadata and checkpoints


#: The fleet learner's configuration.
FLEET_DEFAULT = FleetDqnConfig()


def fleet_field_names() -> tuple[str, ...]:
    """The settable fields, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(FleetDqnConfig))


def _checked(name: str, value: Any, source: str) -> Any:
    default = getattr(FLEET_DEFAULT, name)
    if name == "rates" and value not in FLEET_RATES:
        raise UserError(f"{source}: rates: must be one of {', '.join(FLEET_RATES)}, got "
                        f"{quoted(value)}")
    if name in _FLEET_FRACTIONS:
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not 0 <= value <= 1:
            raise UserError(f"{source}: {name}: must be a number in [0, 1], got "
                            f"{quoted(value)}")
        return float(value)
    return check_field(name, value, default, source)


def build_fleet_config(layers: list[tuple[str, dict[str, Any]]]) -> FleetDqnConfig:
    """:data:`FLEET_DEFAULT` with each ``(source, values)`` layer applied in order.

    An unknown field or a bad value is a one-line :class:`UserError` naming its source.
    """
    changes: dict[str, Any] = {}
    for source, values in layers:
        refuse_unknown(source, values, fleet_field_names(), "fleet learner's fields")
        changes.update({name: _checked(name, value, source) for name, value in values.items()})
    cfg = dataclasses.replace(FLEET_DEFAULT, **changes)
    if cfg.learning_starts > cfg.buffer_size:
        raise UserError(f"learning_starts: {cfg.learning_starts:,} is above buffer_size "
                        f"{cfg.buffer_size:,}: the buffer would never hold enough to learn")
    if cfg.exploring_starts + cfg.plan_starts > 1:
        raise UserError(f"exploring_starts + plan_starts: {cfg.exploring_starts:g} + "
                        f"{cfg.plan_starts:g} is above 1 (they are shares of the missions)")
    return cfg
