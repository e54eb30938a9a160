# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Missions one after the other with a learning ``policy_node`` (``demo --learn``, tests).

After each mission it waits until ``policy_node``'s ``~/mission_report`` of it says that
learning from it ended, scores the mission in the true world and starts the next one
through ``uav_sim_node``'s ``~/start_mission`` service.
"""

from __future__ import annotations

import time

from std_srvs.srv import Trigger

from uav_ls_rl.adapt.world import Flown
from uav_ls_rl.mission import MissionResult
from uav_ls_rl.nodes.harness import (FOLLOWED_TOPICS, NodeFailed, NodeGroup, Observing,
                                     start_mission, wait_until)
from uav_ls_rl.nodes.messages import grid_point
from uav_ls_rl.nodes.mission_report import report_values


def _learned(observer, mission: int) -> bool:
    """Whether the policy reported that learning from ``mission`` ended; a failure raises."""
    report = observer.reports.get(mission)
    values = report_values(report) if report is not None else {}
    if values.get("learning") == "failed":
        raise NodeFailed(f"policy_node: {values['learning_report']}")
    return values.get("learning") == "adapted"


def fly_missions(world, domain: int, node_params: dict, log_dir, missions: int,
                 timeout_s: float, progress: bool = True):
    """Start the nodes, fly the missions, start each next one once the policy has learned.

    Returns each mission's :class:`Flown` and ``policy_node``'s final report of it.
    """
    model = world.model
    flown, reports = [], []
    with Observing(domain, model, topics=FOLLOWED_TOPICS) as (observer, _):
        client = observer.create_client(Trigger, "/uav_sim_node/start_mission")
        with NodeGroup(domain, log_dir) as group:
            deadline = time.monotonic() + timeout_s
            start_mission(group, observer, node_params, deadline)
            first = 0
            for k in range(1, missions + 1):
                wait_until(group, deadline, f"mission {k} did not end and get learned from",
                           lambda: observer.done and len(observer.states) > first
                           and _learned(observer, k))
                states = [s for _, s in observer.states[first:]]
                points = [grid_point(model, s.x_m, s.y_m) for s in states]
                data = float(sum(model.collected(p) for p in points[1:]))
                result = MissionResult(data, [[s.x_m, s.y_m] for s in states], [],
                                       [s.landed for s in states[1:]],
                                       points[-1] == model.final)
                flown.append(Flown(result, world.ratio(result)))
                reports.append(observer.reports[k])
                if progress:
                    print(f"  mission {k}: {100 * flown[-1].ratio:.1f}% of the optimum",
                          flush=True)
                if k == missions:
                    break
                first = len(observer.states)
                if not client.wait_for_service(timeout_sec=10.0):
                    raise NodeFailed("uav_sim_node offers no ~/start_mission service")
                future = client.call_async(Trigger.Request())
                wait_until(group, deadline, "~/start_mission did not answer", future.done)
                if not future.result().success:
                    raise NodeFailed(f"~/start_mission refused: {future.result().message}")
    return flown, reports
