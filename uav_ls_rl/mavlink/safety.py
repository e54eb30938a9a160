# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's judgement of the vehicle: suspend when it is no longer where we left it.

:class:`Safety` owns the :class:`~uav_ls_rl.mavlink.authority.FlightAuthority` and the
failsafe the autopilot took the vehicle for. The flight hands it the vehicle's events between
pump steps (a HEARTBEAT, a STATUSTEXT); it suspends on a mode the bridge did not set, a
vehicle disarmed in flight, or a mode change after the bridge's own landing.
"""

from __future__ import annotations

import math
import threading

from uav_ls_rl.mavlink.authority import FlightAuthority
from uav_ls_rl.mavlink.link import now
from uav_ls_rl.mavlink.phases import Phase

#: How long after a mode change a STATUSTEXT may still name the failsafe (s).
FAILSAFE_WINDOW_S = 3.0


class Safety:
    """Suspensions and failsafes; the one place the authority is told to suspend."""

    def __init__(self, vehicle, setpoints, reporter):
        """Judge ``vehicle``; a suspension stops ``setpoints``; ``reporter`` tells it."""
        self._vehicle = vehicle
        self._setpoints = setpoints
        self._reporter = reporter
        self._lock = threading.Lock()
        self._authority = FlightAuthority()
        self._failsafe = ""
        self._failsafe_until = -math.inf   # a STATUSTEXT until then may name the failsafe
        self._failsafe_landing = ""

    @property
    def authority(self) -> FlightAuthority:
        """What the bridge may do to the vehicle."""
        return self._authority

    @property
    def failsafe(self) -> str:
        """The failsafe the autopilot (or the policy going quiet) took the vehicle for."""
        return self._failsafe

    @property
    def failsafe_landing(self) -> str:
        """Once down after a failsafe: where it landed, against the nearest rally point."""
        return self._failsafe_landing

    def suspend(self, reason: str) -> None:
        """Stop commanding and wait for the operator; never take the vehicle back."""
        with self._lock:
            if not self._authority.suspend(reason):
                return
            self._setpoints.stop()
        self._reporter.log("warn", f"suspended: {reason}; no targets, no arming and no "
                           "take-off until the operator calls ~/resume")
        self._reporter.status()

    def policy_quiet(self, reason: str) -> None:
        """The policy went quiet: the bridge's own failsafe; suspend for ``reason``."""
        self._failsafe = "policy quiet"
        self.suspend(reason)

    def heartbeat(self, was_armed: bool, phase: Phase) -> None:
        """At each HEARTBEAT: suspend when the vehicle is no longer where we left it."""
        authority, vehicle = self._authority, self._vehicle
        if not authority.may_command():
            return
        mode = vehicle.mode
        if authority.controlling and not vehicle.in_guided():
            cause = vehicle.failsafe_named(FAILSAFE_WINDOW_S)
            self._failsafe = cause
            self._failsafe_until = now() + FAILSAFE_WINDOW_S
            self.suspend(f"{cause} failsafe: the autopilot switched to {mode}" if cause
                         else f"mode changed to {mode} by the pilot or a failsafe")
        elif authority.controlling and was_armed and not vehicle.armed \
                and phase in (Phase.HOLDING, Phase.FLYING):
            self.suspend("found disarmed in flight")
        elif authority.landed_mode not in (None, vehicle.custom_mode):
            self.suspend(f"mode changed to {mode} while landed")

    def statustext(self, text: str) -> None:
        """A STATUSTEXT just after a mode change of the autopilot's may name the failsafe."""
        if self._failsafe or now() > self._failsafe_until:
            return
        cause = self._vehicle.failsafe_named(FAILSAFE_WINDOW_S)
        if not cause:
            return
        self._failsafe = cause
        self._authority.suspend(f"{cause} failsafe: the autopilot switched to "
                                f"{self._vehicle.mode}", rename=True)
        self._reporter.log("warn", f"the autopilot's {cause} failsafe took the vehicle "
                           f"({text}); the bridge stays suspended and does not re-arm")
        self._reporter.status()

    def tell_failsafe_landing(self, mapping, rally_points_m) -> None:
        """Once after a failsafe: where the vehicle came down, against the rally points."""
        position = self._vehicle.position
        if not self._failsafe or self._failsafe_landing or self._vehicle.armed \
                or position is None:
            return
        x, y, _ = mapping.from_ned(*position)
        nearest = min(rally_points_m, key=lambda p: math.dist(p, (x, y)))
        self._failsafe_landing = (
            f"after the {self._failsafe} failsafe the vehicle landed and disarmed at grid "
            f"({x:.1f}, {y:.1f}), {math.dist(nearest, (x, y)):.1f} m from the rally point "
            f"({nearest[0]:g}, {nearest[1]:g})")
        self._reporter.log("warn", self._failsafe_landing)
        self._reporter.status()
