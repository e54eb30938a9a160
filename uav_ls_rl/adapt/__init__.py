# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Adapting a deployed policy to a world that is not its scenario, from measured sum rates.

- :mod:`~uav_ls_rl.adapt.config`: :class:`AdaptConfig` and which worlds may be adapted to;
- :mod:`~uav_ls_rl.adapt.belief`: the believed sum rate map (:class:`RateBelief`) and the
  test that a mission contradicts it (:class:`InMissionSurprise`);
- :mod:`~uav_ls_rl.adapt.learners`: the :class:`Learner` protocol and its two learners,
  :class:`ModelLearner` (plan on the belief, re-plan within a mission, fit the kept
  Q-network to the plan) and :class:`LiveLearner` (model-free n-step double Q-learning on
  the flown transitions); :func:`make_learner` picks one by ``AdaptConfig.method``;
- :mod:`~uav_ls_rl.adapt.fit`: fitting the kept network to a plan and its check;
- :mod:`~uav_ls_rl.adapt.world`: the true world, which only scores and measures;
- :mod:`~uav_ls_rl.adapt.run`: a run of ``uav-ls-rl adapt`` and its checkpoint.
"""

from uav_ls_rl.adapt.belief import InMissionSurprise, RateBelief, model_with_rates
from uav_ls_rl.adapt.config import METHODS, WORLD_KEYS, AdaptConfig, check_compatible
from uav_ls_rl.adapt.fit import KeptCheck
from uav_ls_rl.adapt.learners import Learner, LiveLearner, ModelLearner, make_learner

__all__ = ["METHODS", "WORLD_KEYS", "AdaptConfig", "InMissionSurprise", "KeptCheck",
           "Learner", "LiveLearner", "ModelLearner", "RateBelief", "check_compatible",
           "make_learner", "model_with_rates"]
