# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The trainer's checks: the greedy mission with expected rates, the best weights, finiteness.

Every :data:`~uav_ls_rl.train_config.DqnConfig.eval_every_episodes` missions the trainer
flies its greedy policy with expected rates (:func:`greedy_check`) and keeps the weights
of the best mission so far; those are the ones written to ``policy.pt``. A network that is
no longer finite is never flown or saved (:class:`TrainingDiverged`).
"""

from __future__ import annotations

from uav_ls_rl.checkpoint import TrainState, q_state
from uav_ls_rl.errors import RunFailed
from uav_ls_rl.mission import MissionModel, MissionResult, fly
from uav_ls_rl.policy import QNetwork, QPolicy, check_finite_network
from uav_ls_rl.train_config import DqnConfig


def greedy_mission(model: MissionModel, network: QNetwork, encoding: str,
                   shield: bool) -> MissionResult:
    """Fly the greedy policy of ``network`` with expected rates (the evaluation mission).

    It chooses with :meth:`QPolicy.act`, so the trainer's checks fly exactly what
    ``evaluate`` and ``policy_node`` fly.
    """
    policy = QPolicy(network, model, {"encoding": encoding})
    return fly(model, lambda point, spent: policy.act(point, spent, shield=shield))


def checked_now(state: TrainState) -> bool:
    """Whether the last greedy check was made at the state's current episode count."""
    return bool(state.greedy) and state.greedy[-1][0] == state.episodes


def greedy_check(model: MissionModel, cfg: DqnConfig, state: TrainState,
                 optimal_data: float, wall_s: float) -> float:
    """Fly the current greedy policy with expected rates; record it, keep the best weights.

    Returns its collected data as a fraction of the optimum (0 for a mission that does not
    return: a failed mission). A network that is no longer finite is never flown: it
    raises :class:`TrainingDiverged`.
    """
    check_finite(model, cfg, state, target=False)
    result = greedy_mission(model, state.q_network, cfg.encoding, cfg.shield)
    ratio = result.ratio_to(optimal_data)
    state.greedy.append((state.episodes, state.env_steps, round(wall_s, 3),
                         result.collected_data, ratio, result.returned))
    # Any returned mission beats any failed one; among failed ones, more data is better.
    score = ratio if result.returned else result.collected_data / optimal_data - 1.0
    if score > state.best_score or state.best_state is None:
        state.best_score = score
        state.best_ratio = ratio
        state.best_state = q_state(state.q_network)
        state.best_result = result.to_json()
    if ratio >= 0.99 and state.first_ratio_99_s is None:
        state.first_ratio_99_s = wall_s
        state.first_ratio_99_episode = state.episodes
    return ratio


class TrainingDiverged(RunFailed):
    """The weights or Q-values of a run are no longer finite: nothing more may be saved."""


def check_finite(model: MissionModel, cfg: DqnConfig, state: TrainState,
                 target: bool = True) -> None:
    """Raise :class:`TrainingDiverged` unless the network (and ``target``) is finite.

    The loader's own check (:func:`uav_ls_rl.policy.check_finite_network`): finite weights
    and finite Q-values on the scenario's states. Made before every greedy check and,
    with the target network, before every save.
    """
    networks = [("network", state.q_network)]
    if target:
        networks.append(("target network", state.target_network))
    for label, network in networks:
        try:
            check_finite_network(network, model, cfg.encoding)
        except ValueError as exc:
            raise TrainingDiverged(f"training diverged after {state.episodes} missions "
                                   f"({label}: {exc})") from None
