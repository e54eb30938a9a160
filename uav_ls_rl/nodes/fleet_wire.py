# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The wire of a fleet: namespaces, the fleet's topics, the reservation request.

UAV ``k`` (1-based) flies in namespace ``/uav<k>``, where its ``uav_sim_node`` and
``fleet_policy_node`` use the single mission's relative topics (docs/ros.md). The fleet's
``fleet_channel_node`` and ``reservation_node`` live in the root namespace: the channel
answers each UAV on ``/uav<k>/step_sum_rate`` and the fleet on ``/fleet/step_sum_rate``;
the reservation service is ``/fleet/reserve``, of the standard type
``rcl_interfaces/srv/SetParametersAtomically``: the request is the integer parameters
``uav`` (1-based), ``step``, ``point``, ``spent`` and ``action``; the answer's
``successful`` says whether the move is granted, its ``reason`` why.

The fleet's nodes declare their scenario (and the fleet's size) with :func:`declare_fleet`
and follow every UAV's state with :func:`follow_states`.
"""

from __future__ import annotations

from typing import Callable

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from uav_ls_rl.errors import UserError
from uav_ls_rl.fleet_reservation import Grant, Request
from uav_ls_rl.fleet_steps import FleetSteps
from uav_ls_rl.limits import MAX_FLEET_UAVS
from uav_ls_rl.mission import UavState
from uav_ls_rl.nodes.common import DEFAULT_SCENARIO, declare, LATCHED_QUEUE
from uav_ls_rl.nodes.messages import grid_point, spent_of, state_from_msg
from uav_ls_rl.scenario import FleetScenario, load_fleet, load_scenario, Scenario

RESERVE_SERVICE = "/fleet/reserve"
FLEET_ANSWERS = "/fleet/step_sum_rate"
#: Each policy's latched mission report, relative to its UAV's namespace.
POLICY_REPORT = "fleet_policy_node/mission_report"
FLEET_SUM_RATE = "/fleet/sum_rate"
REQUEST_FIELDS = Request._fields


def uav_namespace(uav: int) -> str:
    """Namespace of the fleet's UAV ``uav`` (0-based): ``/uav1``, ``/uav2``, ..."""
    return f"/uav{uav + 1}"


def fleet_member(spec: str, uav: int) -> Scenario:
    """The scenario a node of one UAV flies: ``uav`` 0: the file is one UAV's; k: its k-th."""
    if uav == 0:
        return load_scenario(spec)
    fleet = load_fleet(spec)
    if uav > fleet.size:
        raise UserError(f"uav {uav}: scenario '{fleet.name}' has {fleet.size} UAV(s)")
    return fleet.members[uav - 1]


def check_size(fleet, uavs: int) -> None:
    """Refuse a fleet size (``uavs:=N`` of the launch file) that is not the scenario's."""
    if uavs not in (0, fleet.size):
        raise UserError(f"uavs {uavs}: scenario '{fleet.name}' flies {fleet.size} UAV(s)")


def declare_fleet(node: Node, *, size: bool = False) -> FleetScenario:
    """The node's ``scenario`` parameter, a fleet file; with ``size`` its ``uavs`` checked."""
    fleet = load_fleet(declare(node, "scenario", DEFAULT_SCENARIO,
                               "fleet scenario YAML path or shipped name"))
    if size:
        check_size(fleet, declare(node, "uavs", 0, "the fleet's size, checked against the "
                                  "scenario's (0: the scenario's)", 0, MAX_FLEET_UAVS))
    return fleet


def follow_states(node: Node, model, steps: FleetSteps,
                  then: Callable[[int, UavState], None] | None = None,
                  dropped: Callable[[str], None] | None = None) -> list:
    """Subscribe ``node`` to every UAV's ``uav/state``; returns the subscriptions.

    Each state goes into ``steps`` (its grid point and spent units in the UAV's own
    model), then to ``then(u, state)``; a malformed or off-grid one is dropped, and told
    to ``dropped``.
    """
    def on_state(u: int, msg: Float64MultiArray) -> None:
        member = model.models[u]
        try:
            state = state_from_msg(msg)
            point = grid_point(member, state.x_m, state.y_m)
            spent = spent_of(member, state)
        except ValueError as exc:
            if dropped is not None:
                dropped(f"dropped {uav_namespace(u)}/uav/state: {exc}")
            return
        steps.add(u, state.step, point, spent, state.done)
        if then is not None:
            then(u, state)
    return [node.create_subscription(Float64MultiArray, f"{uav_namespace(u)}/uav/state",
                                     lambda msg, u=u: on_state(u, msg), LATCHED_QUEUE)
            for u in range(model.size)]


def request_to_srv(request: Request) -> SetParametersAtomically.Request:
    """Encode a reservation request (``uav`` goes 1-based on the wire)."""
    values = request._replace(uav=request.uav + 1)
    srv = SetParametersAtomically.Request()
    srv.parameters = [Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_INTEGER, integer_value=int(value)))
        for name, value in zip(REQUEST_FIELDS, values)]
    return srv


def request_from_srv(srv: SetParametersAtomically.Request) -> Request:
    """Decode a reservation request; ``ValueError`` names what is wrong."""
    values = {}
    for parameter in srv.parameters:
        if parameter.value.type != ParameterType.PARAMETER_INTEGER:
            raise ValueError(f"parameter {parameter.name[:40]!r} is not an integer")
        values[parameter.name] = parameter.value.integer_value
    if sorted(values) != sorted(REQUEST_FIELDS) or len(srv.parameters) != len(REQUEST_FIELDS):
        raise ValueError(f"a reservation has the integer parameters {list(REQUEST_FIELDS)}, "
                         f"got {[p.name[:40] for p in srv.parameters][:8]}")
    return Request(**{**values, "uav": values["uav"] - 1})


def grant_to_srv(grant: Grant, response: SetParametersAtomically.Response):
    """Fill the service's response with a decision."""
    response.result.successful = grant.granted
    response.result.reason = grant.reason
    return response
