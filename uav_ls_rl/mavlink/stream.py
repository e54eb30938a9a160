# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The setpoint stream: the position target the bridge sends, and where it holds.

It owns the target that SET_POSITION_TARGET_LOCAL_NED repeats (``None``: nothing is sent),
the hold point the flight comes back to, and the latency from a new target to its first
send (counted from when flying could start).
"""

from __future__ import annotations

import math
import threading
from typing import Callable

from uav_ls_rl.mavlink.link import now

Ned = tuple[float, float, float]


class SetpointStream:
    """The streamed target and the hold point; thread-safe to read."""

    def __init__(self, send: Callable[[Ned], None]):
        """``send(ned)`` puts one SET_POSITION_TARGET_LOCAL_NED on the link."""
        self._send = send
        self._lock = threading.Lock()
        self._target: Ned | None = None
        self._hold: Ned | None = None
        self._sent = self._set = self._airborne_since = -math.inf
        self.sent_count = 0
        #: Seconds from a new target to its first SET_POSITION_TARGET_LOCAL_NED.
        self.latency_s: list[float] = []

    @property
    def target(self) -> Ned | None:
        """What is streamed now; ``None``: nothing."""
        return self._target

    @property
    def hold(self) -> Ned | None:
        """Where the flight holds until the next goal; ``None``: on the ground."""
        return self._hold

    def sent_age_s(self) -> float:
        """Seconds since the last target went out (``inf``: never, or the stream is off)."""
        return math.inf if self._target is None else now() - self._sent

    def stop(self) -> None:
        """Send nothing (suspended, landing, link lost); the hold point stays."""
        with self._lock:
            self._target = None

    def hold_at(self, hold: Ned | None, stream: bool = True) -> None:
        """Hold at ``hold`` (``None``: forget it); stream it if ``stream``, else nothing."""
        with self._lock:
            self._hold = hold
            self._target = hold if stream else None

    def stream_hold(self) -> None:
        """Stream the hold point again (airborne, or taken back after a link loss)."""
        with self._lock:
            self._target = self._hold

    def airborne(self) -> None:
        """The take-off is done: latencies count from now at the earliest."""
        self._airborne_since = now()

    def aim(self, target: Ned, received: float | None) -> None:
        """Stream a new target, waypoint ``received`` then (``None``: now), and send it."""
        with self._lock:
            self._target = target
            self._hold = target
            # A take-off in between is not latency: count from when flying could start.
            self._set = max(received, self._airborne_since) if received is not None else now()
        self.send(target)

    def due(self, t: float, rate_hz: float) -> bool:
        """Whether the target is to be sent again at ``t``."""
        return t - self._sent >= 1.0 / rate_hz

    def send(self, ned: Ned) -> None:
        """Send one target, and count its latency if it is the first of a new one."""
        self._send(ned)
        if self._sent < self._set:
            self.latency_s.append(now() - self._set)
        self._sent = now()
        self.sent_count += 1
