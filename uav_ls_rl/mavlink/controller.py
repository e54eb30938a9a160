# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's facade: one object that starts the flight and answers its users.

:class:`FlightController` wires components that each own their state: the
:class:`~uav_ls_rl.mavlink.link.Link` (the connection), the
:class:`~uav_ls_rl.mavlink.vehicle.Vehicle` (what the autopilot said), the
:class:`~uav_ls_rl.mavlink.reporting.Reporter` (the log and the callbacks) and the
:class:`~uav_ls_rl.mavlink.flight.Flight` (the flight, with its commander, setpoint stream,
safety and preflight), which runs in one worker thread.

Safety: the bridge arms and takes off by itself only for the first take-off and after a
landing of its own. Once the vehicle is found disarmed in flight, rebooted (on the ground
after a link loss), or in a mode the bridge did not set, it suspends and waits for
:meth:`FlightController.resume` (the operator's ``~/resume``).
"""

from __future__ import annotations

import threading
from typing import Callable

from uav_ls_rl.errors import UserError
from uav_ls_rl.mavlink.config import BridgeConfig
from uav_ls_rl.mavlink.flight import Flight
from uav_ls_rl.mavlink.geometry import MissionGeometry
from uav_ls_rl.mavlink.link import Link
from uav_ls_rl.mavlink.reporting import Reporter
from uav_ls_rl.mavlink.telemetry import Telemetry
from uav_ls_rl.mavlink.vehicle import Vehicle


class FlightController:
    """The flight, as a plain object with a worker thread; thread-safe public methods.

    Callbacks (called from the worker thread; keep them short): ``on_position(x, y, z)`` in
    grid metres at each LOCAL_POSITION_NED, ``on_battery(Telemetry)`` at each battery
    report, ``on_status(Telemetry)`` when link, mode, armed, phase or error change, and
    ``on_step(Telemetry)`` when a step is complete (a waypoint reached, a landed stay held
    for ``min_step_s``, or once after the first take-off); ``Telemetry.step`` says which.
    """

    def __init__(self, config: BridgeConfig, log: Callable[[str, str], None] | None = None,
                 geometry: MissionGeometry | None = None):
        """Validate the config (``UserError`` if bad); ``log(level, text)`` gets the log.

        ``geometry`` (default: the scenario of ``config.scenario``) is what the preflight
        uploads and checks against.
        """
        self.config = config
        self.url = config.validate()
        if geometry is None:
            from uav_ls_rl.scenario import load_scenario
            geometry = MissionGeometry.from_scenario(load_scenario(config.scenario))
        self.geometry = geometry
        self.on_position: Callable[[float, float, float], None] | None = None
        self.on_battery: Callable[[Telemetry], None] | None = None
        self.on_status: Callable[[Telemetry], None] | None = None
        self.on_step: Callable[[Telemetry], None] | None = None
        self._reporter = Reporter(log, self._snapshot, lambda kind: getattr(self, f"on_{kind}"))
        self._link = Link(self.url, config)
        self._vehicle = Vehicle(config, self._reporter.log)
        self._flight = Flight(config, geometry, self._link, self._vehicle, self._reporter)
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ public API

    def start(self) -> None:
        """Open the link (listening or serial URLs fail here, as ``UserError``) and fly."""
        if not self.url.is_tcp_client:
            try:
                self._link.open()
            except ImportError as exc:   # pyserial is only needed for serial links
                raise UserError(f"fcu_url {self.url.text!r}: serial links need pyserial "
                                f"(pip install pyserial): {exc}") from None
            except (OSError, ValueError, OverflowError) as exc:
                reason = getattr(exc, "strerror", None) or exc
                raise UserError(f"fcu_url {self.url.text!r}: cannot open ({reason})") from None
        self._thread = threading.Thread(target=self._flight.run, name="mavlink_bridge",
                                        daemon=True)
        self._thread.start()

    def set_goal(self, x: float, y: float, z: float) -> bool:
        """Fly to grid point ``(x, y)`` (``z > 0``) or land there (``z == 0``).

        Returns ``False`` (the waypoint is dropped) while there is no live heartbeat (the
        bridge takes no new targets on a dead link) and after the mission is over.
        """
        north, east, _ = self.config.mapping.to_ned(x, y, 0.0)
        if not self._flight.set_goal(north, east, z <= 0.0):
            return False
        self._link.wake()
        return True

    def end_mission(self, land: bool) -> None:
        """The mission is done: take no more waypoints; land where it is if ``land``."""
        if self._flight.end_mission(land):
            self._link.wake()

    def resume(self) -> tuple[bool, str]:
        """The operator's go-ahead after a suspension; ``(accepted, why)``."""
        ok, reason = self._flight.resume()
        if not ok:
            return False, reason
        self._reporter.log("warn", f"resumed by the operator (was suspended: {reason})")
        self._link.wake()
        return True, f"resumed (was suspended: {reason})"

    def telemetry(self) -> Telemetry:
        """Return a snapshot of the vehicle and the bridge."""
        return self._snapshot("")

    def shutdown(self, land: bool | None = None, timeout_s: float = 30.0) -> None:
        """Stop the bridge; land first if flying (``land`` defaults to ``land_on_exit``)."""
        self._flight.request_stop(land)
        self._link.wake()
        if self._thread is not None:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                self._reporter.log("error", "bridge thread did not stop in time")
        else:
            self._flight.close()
        self._link.close_wake()

    @property
    def read_back(self) -> dict[str, list[tuple[float, float]]]:
        """Fence and rally points as read back from the autopilot (grid metres)."""
        return self._flight.read_back

    @property
    def setpoints_sent(self) -> int:
        """How many SET_POSITION_TARGET_LOCAL_NED the bridge has sent."""
        return self._flight.setpoints.sent_count

    @property
    def setpoint_latency_s(self) -> list[float]:
        """Seconds from each new target to its first SET_POSITION_TARGET_LOCAL_NED."""
        return self._flight.setpoints.latency_s

    @property
    def running(self) -> bool:
        """Whether the worker thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def _snapshot(self, step: str) -> Telemetry:
        return Telemetry(**self._vehicle.telemetry_fields(), **self._flight.telemetry_fields(),
                         last_error=self._reporter.last_error,
                         error_active=self._reporter.error_active, step=step)
