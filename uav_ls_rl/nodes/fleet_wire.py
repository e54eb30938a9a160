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
"""

from __future__ import annotations

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParametersAtomically

from uav_ls_rl.errors import UserError
from uav_ls_rl.fleet_reservation import Grant, Request
from uav_ls_rl.scenario import load_fleet, load_scenario, Scenario

RESERVE_SERVICE = "/fleet/reserve"
FLEET_ANSWERS = "/fleet/step_sum_rate"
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
