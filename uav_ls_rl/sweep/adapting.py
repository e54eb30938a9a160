# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""An ``adapt`` run of a sweep: nominal weights flown and adapted in a drawn true world.

The row scores what ``uav-ls-rl adapt --json`` reports: the nominal optimum's plan flown
in the true world, every learning mission, and the kept network's greedy mission (the
row's ``collected_data`` and ``ratio``), all with expected rates against the true world's
optimum (the row's ``optimum``).
"""

from __future__ import annotations

import json
from typing import Any

#: Learning missions of an adapt run that names none (as the adaptation benchmark).
DEFAULT_MISSIONS = 10


def adapt_missions(nominal, true, policy, learner: str, seed: int, missions: int):
    """Adapt ``policy`` (trained on ``nominal``) in ``true`` for ``missions`` missions.

    The sweep's one call into the adaptation package, as ``uav-ls-rl adapt`` makes it: the
    run it returns holds its world, its learner and the missions flown.
    """
    from uav_ls_rl.adapt.run import AdaptRun

    run = AdaptRun(nominal, true, policy, learner, seed)
    for _ in range(missions):
        run.fly_next()
    return run


def adapt_row(nominal, true, policy, options: dict[str, Any], seed: int) -> dict[str, Any]:
    """Adapt, then score: the row's figures (``result`` is the kept network's mission)."""
    from uav_ls_rl.mission import MissionModel, fly
    from uav_ls_rl.planner import optimal_mission

    missions = int(options.get("missions", DEFAULT_MISSIONS))
    run = adapt_missions(nominal, true, policy, options.get("learner", "model"), seed,
                         missions)
    true_model = run.world.model
    optimum = run.world.optimal_data
    final = fly(true_model, run.learner.final_policy())
    _, nominal_plan = optimal_mission(MissionModel(nominal))
    nominal_ratio = fly(true_model, nominal_plan.best_action).ratio_to(optimum)
    check = run.learner.kept_check
    problem = "no mission was flown" if check is None else check.problem()
    ratios = [flown.ratio for flown in run.flown]
    return {"result": final, "optimum": optimum, "world_hash": true.content_hash,
            "nominal_ratio": nominal_ratio, "mission_1_ratio": ratios[0] if ratios else None,
            "mission_ratios": json.dumps(ratios), "episodes": missions,
            "env_steps": sum(len(flown.result.actions) for flown in run.flown),
            "error": "" if problem is None else f"not adapted: {problem}"[:300]}
