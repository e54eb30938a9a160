# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What decides a fleet's moves when its nodes fly it: one interface, planners behind it.

A :class:`FleetDecider` maps the fleet's state to joint actions, ``act(points, spent,
active) -> actions`` (arrays over UAVs), the signature :func:`uav_ls_rl.fleet.fly_fleet`
takes, so that the mission flown over DDS and the mission flown in process are decided
by the same object. Each UAV's policy node asks it for the fleet's joint action and sends
its own part. :func:`decider_for` builds the one a node flies with: a planner's plan
(:class:`PlanFollower`) or learned fleet weights (:class:`LearnedDecider`).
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


class LearnedDecider:
    """A trained fleet policy (:class:`uav_ls_rl.fleet_learn.FleetPolicy`) as a decider.

    The policy tells done UAVs from their spent battery (and gives them action 0); the
    ``active`` the nodes report must agree with it, else the state is not one the policy
    was trained on and ``act`` raises ``ValueError``, as it does where the masks allow no
    joint action (the nodes then stop).
    """

    def __init__(self, policy):
        self.policy = policy

    def act(self, points, spent, active) -> np.ndarray:
        """The policy's greedy masked joint action in this state."""
        from uav_ls_rl.fleet_env import active_of, joint_mask
        model = self.policy.model
        points = np.asarray(points, dtype=np.int64)
        spent = np.asarray(spent, dtype=np.int64)
        active, expected = np.asarray(active, dtype=bool), active_of(model, spent)
        if not np.array_equal(active, expected):
            raise ValueError(f"the fleet's done UAVs {np.flatnonzero(~active).tolist()} are "
                             f"not those of their batteries {np.flatnonzero(~expected).tolist()}")
        if not joint_mask(model, points[None], spent[None]).any():
            raise ValueError(f"no joint action is allowed at points {points.tolist()}, "
                             f"spent {spent.tolist()}")
        return self.policy.act(points, spent)


def decider_for(model: FleetModel, planner: str, weights=None) -> FleetDecider:
    """The decider the fleet's policy nodes fly with.

    With ``weights`` (a fleet weights file or ``train`` output folder): the learned fleet
    policy, loaded with ``weights_only`` and refused in one :class:`UserError` line when it
    holds single-UAV weights or was trained for another fleet; ``planner`` is then not used.
    Without: the planner's joint plan, followed.
    """
    if weights is not None:
        from uav_ls_rl.fleet_learn import FleetPolicy
        from uav_ls_rl.policy import resolve_weights
        return LearnedDecider(FleetPolicy.load(resolve_weights(weights), model.fleet))
    return PlanFollower(model, plan(model, planner))


def fallback_actions(model: FleetModel, points: np.ndarray, spent: np.ndarray, u: int,
                     first: int) -> list[int]:
    """UAV ``u``'s actions in the order its node asks the reservation for them.

    The decider's ``first``, then the others its battery shield allows in the fleet's state
    (:class:`uav_ls_rl.fleet_shield.FleetShield`: around the done UAVs), then the rest: a
    refused move falls back to a safe one wherever one is left.
    """
    from uav_ls_rl.fleet_env import active_of
    points, spent = np.asarray(points)[None], np.asarray(spent)[None]
    safe = model.shield.masks(points, spent, active_of(model, spent))[0, u]
    rest = [a for a in range(len(safe)) if a != first]
    return [first] + [a for a in rest if safe[a]] + [a for a in rest if not safe[a]]
