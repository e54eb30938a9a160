# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What the bridge tells its users: the :class:`Telemetry` snapshot; what it asks for.

The intake that fills it is :class:`~uav_ls_rl.mavlink.vehicle.Vehicle`.
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_ls_rl.mavlink.wire import mavlink

#: Telemetry the bridge asks for, message id -> rate in Hz (0 means the configured rate).
TELEMETRY_RATES_HZ = {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.0,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
}

#: Messages of the mission protocol the intake queues for the mission protocol's code.
MISSION_MESSAGES = ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK",
                    "MISSION_COUNT", "MISSION_ITEM_INT")


@dataclass(frozen=True)
class Telemetry:
    """A snapshot of what the bridge knows about the vehicle."""

    link_up: bool = False
    autopilot: str = ""
    mode: str = ""
    custom_mode: int = -1
    armed: bool = False
    on_ground: bool = True
    phase: str = "starting"
    suspended: str = ""
    last_error: str = ""
    error_active: bool = False
    position_ned: tuple[float, float, float] | None = None
    battery_fraction: float | None = None
    voltage_v: float | None = None
    current_a: float | None = None
    statustext: str = ""
    target_ned: tuple[float, float, float] | None = None
    #: For ``on_step``: ``initial`` (after the first take-off), ``flying`` or ``landed``.
    step: str = ""
    heartbeats: int = 0
    #: ``not run``, ``passed``, ``warned``, ``failed`` or ``off``; the violations, one a line.
    preflight: str = "not run"
    preflight_problems: tuple[str, ...] = ()
    #: The failsafe the autopilot took the vehicle for (``battery``, ``GCS``, ``fence``,
    #: ``policy quiet``), empty when none.
    failsafe: str = ""
    #: Once down after a failsafe: where it landed, against the nearest rally point.
    failsafe_landing: str = ""


def battery_reading(msg) -> tuple[float | None, float | None, float | None]:
    """``(fraction, volts, amps)`` of a BATTERY_STATUS or SYS_STATUS; ``None``: not sent."""
    if msg.get_type() == "BATTERY_STATUS":
        millivolts = msg.voltages[0] if msg.voltages and msg.voltages[0] != 0xFFFF else None
    else:
        millivolts = msg.voltage_battery if msg.voltage_battery not in (0, 0xFFFF) else None
    return (msg.battery_remaining / 100.0 if msg.battery_remaining >= 0 else None,
            millivolts / 1000.0 if millivolts is not None else None,
            msg.current_battery / 100.0 if msg.current_battery >= 0 else None)
