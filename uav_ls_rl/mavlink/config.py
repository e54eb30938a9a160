# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's settings: the one home of each parameter's default, description and range.

``mavlink_bridge_node`` declares its ROS parameters from :func:`parameters`; the
``mavlink_bridge_node`` section of ``config/params.yaml`` and the parameter table of
``docs/mavlink.md`` are checked against it by the tests. A field without a description is
internal (timeouts the tests shorten), not a ROS parameter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from uav_ls_rl.errors import UserError
from uav_ls_rl.mavlink.autopilots import AUTOPILOTS
from uav_ls_rl.mavlink.mapping import GridMapping
from uav_ls_rl.mavlink.preflight import PREFLIGHT_MODES
from uav_ls_rl.mavlink.url import FcuUrl, parse_fcu_url
from uav_ls_rl.mavlink.wire import mavlink

BATTERY_SOURCES = ("min", "model", "autopilot")
#: Default of a parameter that the scenario provides when it is not set.
FROM_SCENARIO = "the scenario's"


def _param(default, description: str, low: float | None = None, high: float | None = None,
           scenario_key: str = ""):
    """A dataclass field that is also a ROS parameter of the node."""
    return field(default=default, metadata=dict(description=description, low=low, high=high,
                                                scenario_key=scenario_key))


@dataclass
class BridgeConfig:
    """Everything the bridge needs; the node fills it from ROS parameters."""

    scenario: str = _param("paper_fig3_snr10", "scenario file path or shipped scenario name")
    fcu_url: str = _param(
        "udpin:0.0.0.0:14550", "autopilot link: tcp:HOST:PORT (ArduPilot SITL "
        "tcp:127.0.0.1:5760), udpin:/udpout:HOST:PORT, or serial /dev/ttyACM0,57600")
    autopilot: str = _param("auto", "ardupilot, px4, or auto (read from the HEARTBEAT)")
    altitude_m: float = _param(40.0, "flying altitude above the take-off point (m)", 1.0,
                               500.0, scenario_key="altitude_m")
    origin_north_m: float = _param(0.0, "local NED north of grid (0, 0) (m); grid y is north",
                                   -100000.0, 100000.0)
    origin_east_m: float = _param(0.0, "local NED east of grid (0, 0) (m); grid x is east",
                                  -100000.0, 100000.0)
    acceptance_radius_m: float = _param(2.0, "a waypoint is reached within this 3-D "
                                        "distance (m)", 0.1, 50.0)
    heartbeat_rate_hz: float = _param(1.0, "the bridge's own HEARTBEAT rate (Hz); the "
                                      "autopilot's companion-loss failsafe watches it", 0.5,
                                      50.0)
    heartbeat_timeout_s: float = _param(3.0, "the link is lost after this long without the "
                                        "vehicle's HEARTBEAT (s)", 0.2, 60.0)
    setpoint_rate_hz: float = _param(10.0, "position targets are re-sent at this rate (Hz)",
                                     2.0, 50.0)
    land_on_exit: bool = _param(True, "land the vehicle on shutdown when it is flying")
    land_when_done: bool = _param(True, "land where the vehicle is when the mission is done")
    publish_state: bool = _param(False, "publish uav/state from the vehicle (replaces "
                                 "uav_sim_node)")
    #: A step (a waypoint, or a stay) is complete once reached and this long after it came.
    min_step_s: float = _param(10.0, "a step completes when its waypoint is reached and at "
                               "least this long after it came (s)", 0.0, 3600.0,
                               scenario_key="step_s")
    battery_source: str = _param("min", "mission energy: model (the scenario's step "
                                 "energies), autopilot (its battery percentage times the "
                                 "scenario's battery), or min (the lower remaining energy)")
    drain_tolerance: float = _param(0.1, "warn when measured and modelled drain differ by "
                                    "more than this fraction of the battery", 0.0, 1.0)
    frame_id: str = _param("map", "frame of the published poses, paths and markers")
    arm_retry_s: float = _param(3.0, "wait between arming tries while not ready (s)", 0.05,
                                60.0)
    arm_timeout_s: float = _param(120.0, "give up arming (and report) after this long (s)",
                                  1.0, 3600.0)
    preflight: str = _param("enforce", "before the first arming, check the autopilot's "
                            "failsafe parameters and upload fence and rally points: "
                            "enforce (stay disarmed on a violation), warn, or off")
    fence_margin_m: float = _param(50.0, "the inclusion fence lies this far outside the "
                                   "scenario's area (m)", 0.0, 10000.0)
    policy_timeout_s: float = _param(30.0, "flying and no waypoint for this long: return "
                                     "to the nearest rally point (RTL) and land (s)", 0.5,
                                     3600.0)
    ack_timeout_s: float = 1.0
    command_retries: int = 4
    connect_timeout_s: float = 10.0
    reconnect_max_s: float = 5.0
    takeoff_timeout_s: float = 90.0
    land_timeout_s: float = 180.0
    telemetry_rate_hz: float = 10.0
    source_system: int = 255
    source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER

    @property
    def mapping(self) -> GridMapping:
        """The grid <-> local NED mapping of the origin parameters."""
        return GridMapping(self.origin_north_m, self.origin_east_m)

    def validate(self) -> FcuUrl:
        """Check the values a user sets; return the parsed URL (``UserError`` if bad)."""
        url = parse_fcu_url(self.fcu_url)
        for name, choices in (("autopilot", AUTOPILOTS), ("battery_source", BATTERY_SOURCES),
                              ("preflight", PREFLIGHT_MODES)):
            if getattr(self, name) not in choices:
                raise UserError(f"{name} {getattr(self, name)!r}: expected one of {choices}")
        for spec in parameters():
            value = getattr(self, spec.name)
            if spec.low is None or isinstance(value, bool):
                continue
            if not (math.isfinite(value) and spec.low <= value <= spec.high):
                raise UserError(f"{spec.name} {value}: must be within "
                                f"[{spec.low:g}, {spec.high:g}]")
        return url


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter of the bridge, as :class:`BridgeConfig` declares it."""

    name: str
    default: object
    description: str
    low: float | None
    high: float | None
    scenario_key: str

    @property
    def default_text(self) -> str:
        """The default as the docs and params.yaml write it."""
        if self.scenario_key:
            return f"{FROM_SCENARIO} {self.scenario_key}"
        if isinstance(self.default, bool):
            return str(self.default).lower()
        return f"`{self.default}`" if isinstance(self.default, str) else f"{self.default:g}"


def parameters() -> list[ParameterSpec]:
    """The ROS parameters of the bridge, in declaration order."""
    return [ParameterSpec(f.name, f.default, f.metadata["description"], f.metadata["low"],
                          f.metadata["high"], f.metadata["scenario_key"])
            for f in dataclasses.fields(BridgeConfig) if f.metadata]


def parameter_table() -> str:
    """The Markdown table of the parameters (what ``docs/mavlink.md`` shows)."""
    rows = ["| parameter | default | range | meaning |", "|---|---|---|---|"]
    for spec in parameters():
        span = "" if spec.low is None else f"{spec.low:g} .. {spec.high:g}"
        rows.append(f"| `{spec.name}` | {spec.default_text} | {span} | {spec.description} |")
    return "\n".join(rows)
