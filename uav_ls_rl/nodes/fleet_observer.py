# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""An outside subscriber to a fleet's topics: the fleet demo's and tests' eyes.

It follows every UAV's ``uav/state``, ``uav/cmd`` and ``step_sum_rate`` and the fleet's
``/fleet/step_sum_rate``, tallies each (:class:`DataTally`, as the policies do), rebuilds
the joint steps (:class:`FleetSteps`) and checks each of them with
:func:`uav_ls_rl.fleet.separated`: :attr:`FleetObserver.broken` lists the steps where
two UAVs met or swapped. :attr:`FleetObserver.reports` holds each policy's latched
``~/mission_report`` once it came.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, UInt8

from uav_ls_rl.fleet import FleetMissionResult, FleetModel, separated
from uav_ls_rl.fleet_steps import FleetSteps
from uav_ls_rl.mission import MissionResult
from uav_ls_rl.nodes.common import LATCHED_QUEUE, RELIABLE_QUEUE
from uav_ls_rl.nodes.fleet_wire import (FLEET_ANSWERS, follow_states, POLICY_REPORT,
                                        RESERVE_SERVICE, uav_namespace)
from uav_ls_rl.nodes.harness import Observing
from uav_ls_rl.nodes.messages import answer_from_msg
from uav_ls_rl.nodes.tally import DataTally


class FleetObserver(Node):
    """Every UAV's states, commands and answers, the fleet's tally and its separation."""

    def __init__(self, context, model: FleetModel, name: str = "fleet_observer"):
        super().__init__(name, context=context)
        self.model = model
        size = model.size
        self.steps = FleetSteps(size)
        self.tallies = [DataTally.of(m) for m in model.models]
        self.fleet_tally = DataTally(model.step_s, max(t.max_steps for t in self.tallies))
        self.commands: list[list[int]] = [[] for _ in range(size)]
        self.landed: list[dict[int, bool]] = [{} for _ in range(size)]
        self.checked = 0        # joint steps checked for separation
        self.broken: list[int] = []
        self.reports: list[DiagnosticStatus | None] = [None] * size   # each policy's report
        self.subs = {f"{uav_namespace(u)}/uav/state": sub for u, sub in enumerate(
            follow_states(self, model, self.steps, self.on_state))}
        for u in range(size):
            ns = uav_namespace(u)
            self.subs[f"{ns}/{POLICY_REPORT}"] = self.create_subscription(
                DiagnosticStatus, f"{ns}/{POLICY_REPORT}",
                lambda m, u=u: self.reports.__setitem__(u, m), LATCHED_QUEUE)
            self.subs[f"{ns}/step_sum_rate"] = self.create_subscription(
                Float64MultiArray, f"{ns}/step_sum_rate",
                lambda m, u=u: self.on_answer(self.tallies[u], m), RELIABLE_QUEUE)
        self.subs[FLEET_ANSWERS] = self.create_subscription(
            Float64MultiArray, FLEET_ANSWERS, lambda m: self.on_answer(self.fleet_tally, m),
            RELIABLE_QUEUE)
        self.reserve = self.create_client(SetParametersAtomically, RESERVE_SERVICE)
        self.started: set[int] = set()     # UAVs whose first state came
        self.create_timer(0.05, self.follow_commands)

    def matched(self, topic: str) -> int:
        """Publishers matched by the subscription to ``topic`` (an absolute name)."""
        return self.subs[topic].get_publisher_count()

    def on_state(self, u: int, state) -> None:
        """Record a state; check every joint step it completes (the nodes drop bad ones)."""
        self.started.add(u)
        self.follow_commands()
        self.landed[u][state.step] = state.landed
        self.tallies[u].add_state(state.step)
        self.fleet_tally.add_state(max(self.tallies[v].steps for v in range(self.model.size)))
        while True:
            before, after = self.steps.at(self.checked), self.steps.at(self.checked + 1)
            if before is None or after is None or not after.acted.any():
                break
            if not separated(before.points, after.points):
                self.broken.append(self.checked + 1)
            self.checked += 1

    def follow_commands(self) -> None:
        """Subscribe to a UAV's ``uav/cmd`` once its first state came and its answers match.

        A policy that waits for this subscriber of its ``uav/cmd`` then cannot start before
        the observer holds the mission's start and hears the channel's answers to the UAV
        and to the fleet, however late discovery brings them on a loaded machine.
        """
        for u in self.started:
            cmd = f"{uav_namespace(u)}/uav/cmd"
            if cmd in self.subs or not (self.matched(f"{uav_namespace(u)}/step_sum_rate")
                                        and self.matched(FLEET_ANSWERS)):
                continue
            self.subs[cmd] = self.create_subscription(
                UInt8, cmd, lambda m, u=u: self.commands[u].append(int(m.data)), RELIABLE_QUEUE)

    @staticmethod
    def on_answer(tally: DataTally, msg) -> None:
        """Tally an answer (a malformed one is dropped, as the nodes drop it)."""
        try:
            tally.add_rate(answer_from_msg(msg))
        except ValueError:
            pass

    @property
    def done(self) -> bool:
        """Whether every UAV is done."""
        return self.steps.over

    @property
    def complete(self) -> bool:
        """Whether every tally covers every step flown."""
        return all(t.complete for t in self.tallies) and self.fleet_tally.complete

    def result(self) -> FleetMissionResult:
        """The observed fleet mission, each UAV's data from its tally."""
        uavs = []
        for u, member in enumerate(self.model.models):
            states = self.steps.states[u]
            last = self.steps.done_step[u] if self.steps.done_step[u] is not None else max(
                states, default=0)
            points = [states[t][0] for t in range(last + 1) if t in states]
            trajectory = [member.points_m[p].tolist() for p in points]
            landed = [self.landed[u].get(t, False) for t in range(1, last + 1)]
            uavs.append(MissionResult(self.tallies[u].collected, trajectory,
                                      self.commands[u][:last], landed,
                                      bool(points) and points[-1] == member.final))
        return FleetMissionResult(self.fleet_tally.collected, uavs)


class FleetObserving(Observing):
    """rclpy on a private domain with a :class:`FleetObserver` spinning in a thread.

    ``with FleetObserving(domain, model) as observer:``; the main thread stays free to
    watch the node processes and to receive Ctrl-C.
    """

    def __init__(self, domain_id: int, model: FleetModel):
        super().__init__(domain_id, model, name="fleet_observer")

    def make_observer(self) -> FleetObserver:
        """The fleet's observer."""
        return FleetObserver(self.context, self.model, self.name)

    def __enter__(self) -> FleetObserver:
        return super().__enter__()[0]
