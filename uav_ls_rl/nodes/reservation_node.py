# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``reservation_node``: the one owner of a fleet's grid points, the ``/fleet/reserve`` service.

Each UAV's policy asks it before every move (:mod:`uav_ls_rl.nodes.fleet_wire` has the
request); it decides through :class:`uav_ls_rl.fleet_reservation.Reservations`. Its
callbacks run one at a time on a single-threaded executor, so of two policies asking for
one point at once, however their messages race, exactly one is granted it. A malformed
request is refused with the reason and logged (throttled); the node keeps running.
"""

from __future__ import annotations

import sys

from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node

from uav_ls_rl.fleet import FleetModel
from uav_ls_rl.fleet_reservation import Grant, Reservations
from uav_ls_rl.nodes.common import RepeatedWarning, run
from uav_ls_rl.nodes.fleet_wire import (declare_fleet, grant_to_srv, request_from_srv,
                                        RESERVE_SERVICE)


class ReservationNode(Node):
    """Grants each move only if it keeps the fleet apart."""

    def __init__(self):
        super().__init__("reservation_node")
        fleet = declare_fleet(self, size=True)
        self.reservations = Reservations(FleetModel(fleet))
        self.granted = self.refused = 0
        self.bad, self.refusal = RepeatedWarning(self), RepeatedWarning(self)
        self.create_service(SetParametersAtomically, RESERVE_SERVICE, self.on_reserve)
        self.get_logger().info(f"scenario {fleet.name}: reserving points for {fleet.size} "
                               f"UAVs on {RESERVE_SERVICE}")

    def on_reserve(self, request, response):
        """Decide one request."""
        try:
            wanted = request_from_srv(request)
        except ValueError as exc:
            self.bad(f"refused a malformed reservation: {exc}")
            return grant_to_srv(Grant(False, -1, str(exc)), response)
        grant = self.reservations.reserve(wanted)
        if grant.granted:
            self.granted += 1
        else:
            self.refused += 1
            self.refusal(f"refused uav {wanted.uav + 1} step {wanted.step}: {grant.reason}")
        if all(done is not None for done in self.reservations.done_at) and grant.granted:
            self.get_logger().info(f"every UAV is done: {self.granted} moves granted, "
                                   f"{self.refused} refused")
        return grant_to_srv(grant, response)


def main(args: list[str] | None = None) -> int:
    """Console script ``reservation_node``."""
    return run(ReservationNode, args)


if __name__ == "__main__":
    sys.exit(main())
