# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The preflight before the first arming: parameters read and judged, geometry uploaded.

:meth:`Preflight.run` reads the contract's parameters (:mod:`.preflight`),
uploads the fence and the rally points (:mod:`.geometry`, :mod:`.missions`), reads them
back and compares. On PX4, whose Return may choose home, home moves to the final point
after arming (:meth:`Preflight.home_at_final`). ``preflight:=enforce`` keeps the
vehicle disarmed on any violation, ``warn`` reports and flies, ``off`` skips it all.
"""

from __future__ import annotations

import math

from uav_ls_rl.mavlink.commands import CommandFailed
from uav_ls_rl.mavlink.geometry import grid_to_latlon, latlon_to_grid
from uav_ls_rl.mavlink.missions import Item, MissionProtocol, type_name
from uav_ls_rl.mavlink.phases import Phase
from uav_ls_rl.mavlink.preflight import ALIASES, Context, contract_params, fence_reach_m, \
    violations
from uav_ls_rl.mavlink.wire import mavlink

#: Read-back positions must match the upload this closely (m).
READ_BACK_TOLERANCE_M = 1.0
#: How often a fence or rally transfer is tried before it counts as a problem.
TRANSFER_TRIES = 2


class Preflight:
    """The preflight run and its result; owns what it found and what it read back.

    ``flight`` gives it the flight's ``wait(predicate, timeout)``, ``set_phase(phase)`` and
    ``suspend(reason)``; ``status()`` tells the bridge's users that the result changed.
    """

    def __init__(self, config, geometry, link, vehicle, commander, reporter, flight):
        """Run against ``vehicle`` over ``link``, commands through ``commander``."""
        self.config = config
        self.geometry = geometry
        self._link = link
        self._vehicle = vehicle
        self._commander = commander
        self._reporter = reporter
        self._flight = flight
        self._missions = MissionProtocol(config, link, vehicle, flight.wait)
        self._passed = False
        self._state = "not run"
        self._problems: tuple[str, ...] = ()
        #: Fence and rally points as read back from the autopilot (grid metres).
        self.read_back: dict[str, list[tuple[float, float]]] = {}

    @property
    def state(self) -> str:
        """``not run``, ``passed``, ``warned``, ``failed`` or ``off``."""
        return self._state

    @property
    def problems(self) -> tuple[str, ...]:
        """The violations found, one a line."""
        return self._problems

    def _wait(self, predicate, timeout: float) -> bool:
        return self._flight.wait(predicate, timeout)

    def _command(self, command: int, *params: float, retries: int | None = None) -> None:
        self._commander.command(command, *params, retries=retries)

    def _log(self, level: str, text: str) -> None:
        self._reporter.log(level, text)

    def _read_params(self, names: list[str]) -> dict[str, float]:
        """Read parameters by name; the ones the autopilot does not answer are absent."""
        timeout = max(self.config.ack_timeout_s, 0.5)

        vehicle = self._vehicle

        def fetch(wanted: list[str]) -> None:
            pending = [n for n in wanted if vehicle.param(n) is None]
            for _ in range(max(self.config.command_retries, 1)):
                if not pending:
                    return
                for name in pending:
                    self._link.send("param_request_read_send", *vehicle.target, name.encode(),
                                    -1)
                self._wait(lambda: vehicle.has_params(pending), timeout)
                pending = [n for n in pending if vehicle.param(n) is None]

        vehicle.forget_params()
        fetch(names)
        fetch([ALIASES[n] for n in names if vehicle.param(n) is None and n in ALIASES])
        values = {}
        for name in names:
            value = vehicle.param(name)
            if value is None and name in ALIASES:
                value = vehicle.param(ALIASES[name])
            if value is not None:
                values[name] = value
        return values

    def _global_origin(self) -> tuple[int, int]:
        """Latitude, longitude (1e-7 deg) of the local NED origin (``GPS_GLOBAL_ORIGIN``)."""
        if self._vehicle.origin is None:
            try:
                self._command(mavlink.MAV_CMD_REQUEST_MESSAGE,
                              float(mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN), retries=1)
            except CommandFailed:
                pass   # no origin yet: the EKF has no position; the wait below says so
            if not self._wait(lambda: self._vehicle.origin is not None, 1.0):
                raise CommandFailed("no GPS_GLOBAL_ORIGIN yet (no position estimate)")
        return self._vehicle.origin

    def _fence_corners_m(self) -> list[tuple[float, float]]:
        return self.geometry.fence_m(self.config.fence_margin_m)

    def _preflight_context(self) -> Context:
        mapping = self.config.mapping
        corners = [mapping.to_ned(x, y, 0.0)[:2] for x, y in self._fence_corners_m()]
        return Context(self.config.source_system, self.config.heartbeat_rate_hz,
                       self.geometry.speed_mps, self.config.altitude_m,
                       fence_reach_m(corners))

    def _geometry_items(self, origin) -> dict[int, list[Item]]:
        mapping = self.config.mapping
        corners = self._fence_corners_m()
        fence = [Item(mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                      mavlink.MAV_FRAME_GLOBAL, float(len(corners)),
                      *grid_to_latlon(mapping, origin, p), 0.0) for p in corners]
        rally = [Item(mavlink.MAV_CMD_NAV_RALLY_POINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                      0.0, *grid_to_latlon(mapping, origin, p), self.config.altitude_m)
                 for p in self.geometry.rally_points_m]
        return {mavlink.MAV_MISSION_TYPE_FENCE: fence, mavlink.MAV_MISSION_TYPE_RALLY: rally}

    def _transfer(self, mission_type: int, items: list[Item]) -> list[Item]:
        """Upload ``items`` and read them back; a broken transfer is tried again.

        PX4 gives a transfer up after its own timeout, which at a lockstep speed factor is
        a fraction of a second of wall clock: a bridge stalled by a loaded machine misses it.
        """
        for _ in range(TRANSFER_TRIES - 1):
            try:
                self._missions.upload(mission_type, items)
                return self._missions.download(mission_type)
            except CommandFailed as exc:
                self._log("warn", f"preflight: {exc}; transferring again")
        self._missions.upload(mission_type, items)   # the last try: its failure counts
        return self._missions.download(mission_type)

    def _put_geometry(self) -> list[str]:
        """Upload fence and rally points, read them back; the problems, one line each."""
        origin = self._global_origin()
        mapping = self.config.mapping
        problems = []
        self.read_back: dict[str, list[tuple[float, float]]] = {}
        for mission_type, items in self._geometry_items(origin).items():
            name = type_name(mission_type)
            try:
                got = self._transfer(mission_type, items)
            except CommandFailed as exc:
                problems.append(str(exc))
                continue
            points = [latlon_to_grid(mapping, origin, i.lat, i.lon) for i in got]
            self.read_back[name] = points
            wanted = [latlon_to_grid(mapping, origin, i.lat, i.lon) for i in items]
            if len(got) != len(items) or any(
                    a.command != b.command or math.dist(p, q) > READ_BACK_TOLERANCE_M
                    for a, b, p, q in zip(got, items, points, wanted)):
                shown = [(round(x, 1), round(y, 1)) for x, y in points]
                problems.append(f"{name} read back does not match the upload: {len(got)} "
                                f"items {shown} for {len(items)} uploaded")
        if not problems:
            self._log("info", f"preflight: fence ({len(self._fence_corners_m())} corners, "
                      f"margin {self.config.fence_margin_m:g} m) and "
                      f"{len(self.geometry.rally_points_m)} rally points uploaded and read "
                      "back")
        return problems

    def _request_home(self, timeout_s: float) -> tuple[int, int, int] | None:
        """A fresh HOME_POSITION: lat, lon (1e-7 deg), altitude (mm AMSL); ``None`` if none."""
        self._vehicle.forget_home()
        try:
            self._command(mavlink.MAV_CMD_REQUEST_MESSAGE,
                          float(mavlink.MAVLINK_MSG_ID_HOME_POSITION), retries=2)
        except CommandFailed:
            return None
        self._wait(lambda: self._vehicle.home is not None, timeout_s)
        return self._vehicle.home

    def home_at_final(self) -> None:
        """Where a Return may choose home (PX4), move home to the final point; say so if not.

        PX4 v1.14 counts home (where it armed: the start point) among the Return's
        destinations beside the rally points. The start is neither a landing spot nor the
        final point, so after arming home becomes the final point, and is read back.
        """
        if not self._vehicle.autopilot.home_at_final or self.config.preflight == "off":
            return
        wait_s = max(self.config.ack_timeout_s, 1.0)
        try:
            armed_home = self._request_home(wait_s)
            if armed_home is None:
                raise CommandFailed("no HOME_POSITION from the autopilot")
            origin = self._global_origin()
            lat, lon = grid_to_latlon(self.config.mapping, origin, self.geometry.final_m)
            self._command(mavlink.MAV_CMD_DO_SET_HOME, 0.0, 0, 0, 0, lat * 1e-7, lon * 1e-7,
                          armed_home[2] / 1000.0)
            home = self._request_home(wait_s)
            if home is None:
                raise CommandFailed("no HOME_POSITION read back")
            got = latlon_to_grid(self.config.mapping, origin, home[0], home[1])
            if math.dist(got, self.geometry.final_m) > READ_BACK_TOLERANCE_M:
                raise CommandFailed(f"HOME_POSITION reads ({got[0]:.1f}, {got[1]:.1f}), not "
                                    "the final point")
        except CommandFailed as exc:
            self._reporter.error(f"home not moved to the final point ({exc}): a Return may "
                                 "land at the start point")
            return
        self._log("info", f"home set to the final point ({got[0]:.1f}, {got[1]:.1f}) and read "
                  "back: a Return lands at a landing spot or the final point")

    def run(self) -> bool:
        """Run the preflight once; ``False`` when it keeps the vehicle disarmed.

        Raises :class:`CommandFailed` while the autopilot is not ready (no origin yet):
        the take-off retries it as it retries arming.
        """
        mode = self.config.preflight
        if mode == "off" or self._passed:
            if mode == "off" and self._state != "off":
                self._set_preflight("off", [])
                self._log("warn", "preflight off: the autopilot's failsafes, fence and rally "
                          "points are not checked")
            return True
        ap = self._vehicle.autopilot
        self._flight.set_phase(Phase.PREFLIGHT)
        values = self._read_params(contract_params(ap.name))
        problems = violations(ap.name, values, self._preflight_context())
        if not problems or mode == "warn":
            problems += self._put_geometry()
        level = "error" if mode == "enforce" else "warn"
        for line in problems:
            self._log(level, f"preflight: {line}")
        if problems and mode == "enforce":
            self._set_preflight("failed", problems)
            self._flight.suspend(f"preflight failed ({len(problems)} violations: "
                                 f"{problems[0].split(':')[0]}...); fix the autopilot's "
                                 f"parameters ({ap.params_file}), then ~/resume")
            return False
        self._set_preflight("warned" if problems else "passed", problems)
        if not problems:
            self._log("info", f"preflight passed: {len(values)} parameters as the mission "
                      "needs them")
        self._passed = True
        return True

    def _set_preflight(self, state: str, problems: list[str]) -> None:
        self._state = state
        self._problems = tuple(problems)
        self._reporter.status()
