# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What decides a fleet's moves when its nodes fly it: one interface, planners behind it.

A :class:`FleetDecider` maps the fleet's state to joint actions, ``act(points, spent,
active) -> actions`` (arrays over UAVs), the signature :func:`uav_ls_rl.fleet.fly_fleet`
takes, so that the mission flown over DDS and the mission flown in process are decided
by the same object. Each UAV's policy node asks it for the fleet's joint action and sends
its own part. :func:`decider_for` builds the one a node flies with.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from uav_ls_rl import limits
from uav_ls_rl.errors import UserError
from uav_ls_rl.fleet import FleetMissionResult, FleetModel, fly_fleet

#: The planners a fleet can be flown with.
PLANNERS = ("priority", "joint")


class FleetDecider(Protocol):
    """Joint actions for a fleet state; done UAVs' entries are ignored."""

    def act(self, points: np.ndarray, spent: np.ndarray, active: np.ndarray) -> np.ndarray:
        """The joint action, ``(U,)``."""


class PlanFollower:
    """Follows a planned fleet mission: each state of the plan maps to its joint action.

    A state that is not on the plan has no action: ``act`` raises ``ValueError`` (the
    nodes then stop; a plan is only valid on its own path).
    """

    def __init__(self, model: FleetModel, plan: FleetMissionResult):
        self.plan = plan
        self.actions: dict[tuple, np.ndarray] = {}
        step = iter(range(plan.steps + 1))

        def record(points, spent, active):
            t = next(step)
            joint = np.array([uav.actions[t] if t < len(uav.actions) else 0
                              for uav in plan.uavs], dtype=np.int64)
            self.actions[self._key(points, spent, active)] = joint
            return joint

        fly_fleet(model, record)

    @staticmethod
    def _key(points, spent, active) -> tuple:
        active = np.asarray(active, dtype=bool)
        return (tuple(np.where(active, points, -1).tolist()),
                tuple(np.where(active, spent, -1).tolist()))

    def act(self, points, spent, active) -> np.ndarray:
        """The plan's joint action in this state."""
        key = self._key(points, spent, active)
        if key not in self.actions:
            raise ValueError(f"the fleet state points {list(points)}, spent {list(spent)} "
                             "is not on the plan")
        return self.actions[key].copy()


def plan(model: FleetModel, planner: str) -> FleetMissionResult:
    """The planned mission: ``priority`` (any fleet) or ``joint`` (the exact optimum, 1-2 UAVs).

    :class:`UserError` for an unknown planner, a fleet beyond the joint optimum's limit,
    or a scenario where no plan returns every UAV.
    """
    from uav_ls_rl.fleet_planner import joint_plan_states, optimal_fleet_mission
    from uav_ls_rl.fleet_priority import plan_fleet
    if planner not in PLANNERS:
        raise UserError(f"planner {planner!r}: must be one of {', '.join(PLANNERS)}")
    if planner == "priority":
        return plan_fleet(model).result
    if model.size > 2 or model.size == 2 and (joint_plan_states(model)
                                              > limits.MAX_FLEET_PLAN_STATES):
        raise UserError(f"planner joint: the exact joint optimum is for fleets of two within "
                        f"{limits.MAX_FLEET_PLAN_STATES:,} states; use planner priority")
    return optimal_fleet_mission(model)[0]


def decider_for(model: FleetModel, planner: str) -> FleetDecider:
    """The decider the fleet's policy nodes fly with: the planner's joint plan, followed.

    A learned fleet policy plugs in here: any object with :meth:`FleetDecider.act`.
    """
    return PlanFollower(model, plan(model, planner))
