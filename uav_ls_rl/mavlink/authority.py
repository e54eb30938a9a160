# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What the bridge may do to the vehicle: the one authority behind every safety decision.

The bridge arms and takes off by itself only for the first take-off and after a landing of
its own. Once it suspends (the pilot, a failsafe or a reboot took the vehicle), it neither
commands, arms nor takes off until the operator resumes. Every rule of that kind is a method
here; the flight asks, it does not keep flags of its own.
"""

from __future__ import annotations

import threading


class FlightAuthority:
    """The bridge's permissions over the vehicle; thread-safe."""

    def __init__(self):
        """Start allowed to take off, in control of nothing, the mission not started."""
        self._lock = threading.Lock()
        self._suspended = ""
        self._controlling = False
        self._flown = False                  # taken off at least once: the mission started
        self._may_take_off = True            # may arm and take off without the operator
        self._landed_mode: int | None = None  # the mode our landing left the vehicle in
        self._mission_over = False

    @property
    def suspended(self) -> str:
        """Why the bridge is suspended; empty when it is not."""
        return self._suspended

    @property
    def controlling(self) -> bool:
        """Whether the bridge is commanding the vehicle (streaming its targets)."""
        return self._controlling

    @property
    def flown(self) -> bool:
        """Whether the bridge has taken off at least once."""
        return self._flown

    @property
    def mission_over(self) -> bool:
        """Whether the mission is over (no more waypoints, no more take-offs)."""
        return self._mission_over

    @property
    def landed_mode(self) -> int | None:
        """The mode the bridge's own landing left the vehicle in (``None``: not landed)."""
        return self._landed_mode

    def may_take_off(self) -> bool:
        """Whether the bridge may arm and take off without the operator."""
        return self._may_take_off and not self._suspended

    def may_command(self) -> bool:
        """Whether the bridge may judge and command the vehicle at all."""
        return not self._suspended and not self._mission_over

    def suspend(self, reason: str, rename: bool = False) -> bool:
        """Stop commanding and take no initiative; ``True`` if this suspended the bridge.

        ``rename`` replaces the reason of a suspension already in force (a failsafe named
        after the mode change it caused).
        """
        with self._lock:
            if self._suspended and not rename:
                return False
            newly = not self._suspended
            self._suspended = reason
            if newly:
                self._controlling = False
                self._may_take_off = False
            return newly

    def resume(self, link_up: bool) -> tuple[bool, str]:
        """The operator's go-ahead: ``(True, former reason)`` or ``(False, why not)``."""
        with self._lock:
            if not self._suspended:
                return False, "not suspended"
            if not link_up:
                return False, "no live link to the autopilot"
            if self._mission_over:
                return False, "the mission is over"
            reason, self._suspended = self._suspended, ""
            self._may_take_off = True
            return True, reason

    def end_mission(self) -> bool:
        """The mission is done: no take-off any more; ``False`` if it was already over."""
        with self._lock:
            if self._mission_over:
                return False
            self._mission_over = True
            self._may_take_off = False
            return True

    def take_control(self) -> None:
        """The vehicle flies in the bridge's mode: the bridge commands it."""
        with self._lock:
            self._controlling = True

    def release_control(self) -> None:
        """Stop commanding (a landing, a link loss)."""
        with self._lock:
            self._controlling = False

    def taking_off(self) -> None:
        """A take-off starts: not in control until airborne, no longer landed."""
        with self._lock:
            self._controlling = False
            self._landed_mode = None

    def airborne(self) -> None:
        """The take-off reached altitude: the bridge commands, and the mission has started."""
        with self._lock:
            self._controlling = True
            self._flown = True

    def landed(self, mode: int) -> None:
        """The bridge's own landing finished in ``mode``; may take off again unless over."""
        with self._lock:
            self._landed_mode = mode
            self._may_take_off = not self._mission_over
