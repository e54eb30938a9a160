# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What differs between ArduPilot and PX4: flight modes and the take-off sequence.

Mode numbers come from pymavlink's own tables (``mavutil.mode_mapping_acm`` for
ArduCopter, ``mavutil.px4_map`` for PX4), never from numbers written here.
"""

from __future__ import annotations

import struct

from uav_ls_rl.mavlink.wire import mavlink, mavutil

AUTOPILOTS = ("auto", "ardupilot", "px4")


class Autopilot:
    """One autopilot's modes; ``guided`` follows our position targets, ``land`` lands."""

    name = "unknown"
    mav_autopilot = mavlink.MAV_AUTOPILOT_GENERIC
    #: PX4 needs setpoints streaming before OFFBOARD and takes off from them.
    takeoff_by_setpoint = False
    guided_name = "GUIDED"
    land_name = "LAND"
    #: Return to the nearest rally point (or home) and land.
    rtl_name = "RTL"
    #: The shipped parameter file that satisfies the preflight contract.
    params_file = "config/ardupilot_mission.parm"
    #: Move home to the final point after arming: a Return may choose home (PX4 v1.14).
    home_at_final = False

    def param_value(self, wire: float, param_type: int) -> float:
        """A PARAM_VALUE's value: ArduPilot sends every type as the float of its value."""
        return float(wire)

    def custom_mode(self, name: str) -> int:
        """HEARTBEAT ``custom_mode`` of a named mode."""
        raise NotImplementedError

    def set_mode_params(self, name: str) -> tuple[float, float, float]:
        """MAV_CMD_DO_SET_MODE params 1..3 for a named mode."""
        raise NotImplementedError

    def is_guided(self, custom_mode: int) -> bool:
        """Whether the vehicle is in the mode that follows our position targets."""
        return custom_mode == self.custom_mode(self.guided_name)

    def is_landing(self, custom_mode: int) -> bool:
        """Whether the vehicle is in its land mode."""
        return custom_mode == self.custom_mode(self.land_name)

    def guided_params(self) -> tuple[float, float, float]:
        """MAV_CMD_DO_SET_MODE params 1..3 for the guided mode."""
        return self.set_mode_params(self.guided_name)

    def mode_name(self, custom_mode: int, base_mode: int) -> str:
        """Name a flight mode as a pilot reads it (pymavlink's tables)."""
        msg = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, self.mav_autopilot,
                                                base_mode, custom_mode, 0, 3)
        try:
            return mavutil.mode_string_v10(msg)
        except Exception:  # pragma: no cover - pymavlink table gaps
            return str(custom_mode)


class ArduPilot(Autopilot):
    """ArduCopter: ``custom_mode`` is the flight mode number of ``mode_mapping_acm``."""

    name = "ardupilot"
    mav_autopilot = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    _by_name = {name: number for number, name in mavutil.mode_mapping_acm.items()}

    def custom_mode(self, name: str) -> int:  # noqa: D102
        return self._by_name[name]

    def set_mode_params(self, name: str) -> tuple[float, float, float]:  # noqa: D102
        return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(self.custom_mode(name)),
                0.0)


class Px4(Autopilot):
    """PX4: ``custom_mode`` carries the main mode in bits 16..23, the sub mode in 24..31."""

    name = "px4"
    mav_autopilot = mavlink.MAV_AUTOPILOT_PX4
    takeoff_by_setpoint = True
    guided_name = "OFFBOARD"
    params_file = "config/px4_mission.params"
    home_at_final = True
    #: PARAM_VALUE types PX4 sends byte-wise: the integer's bytes in the float field.
    _int_types = {mavlink.MAV_PARAM_TYPE_INT32: "<i", mavlink.MAV_PARAM_TYPE_UINT32: "<I",
                  mavlink.MAV_PARAM_TYPE_INT16: "<i", mavlink.MAV_PARAM_TYPE_UINT16: "<I",
                  mavlink.MAV_PARAM_TYPE_INT8: "<i", mavlink.MAV_PARAM_TYPE_UINT8: "<I"}

    def param_value(self, wire: float, param_type: int) -> float:  # noqa: D102
        fmt = self._int_types.get(param_type)
        if fmt is None:
            return float(wire)
        return float(struct.unpack(fmt, struct.pack("<f", wire))[0])

    def custom_mode(self, name: str) -> int:  # noqa: D102
        _, main, sub = mavutil.px4_map[name]
        return (main << 16) | (sub << 24)

    def is_guided(self, custom_mode: int) -> bool:  # noqa: D102
        # OFFBOARD has no sub mode; ignore whatever PX4 leaves in those bits.
        return (custom_mode >> 16) & 0xFF == mavutil.px4_map[self.guided_name][1]

    def set_mode_params(self, name: str) -> tuple[float, float, float]:  # noqa: D102
        _, main, sub = mavutil.px4_map[name]
        return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub))


def autopilot_for(setting: str, heartbeat_autopilot: int) -> Autopilot | None:
    """The autopilot to speak to: ``setting`` (or, for ``auto``, the HEARTBEAT's field)."""
    if setting == "ardupilot" or (
            setting == "auto" and heartbeat_autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA):
        return ArduPilot()
    if setting == "px4" or (
            setting == "auto" and heartbeat_autopilot == mavlink.MAV_AUTOPILOT_PX4):
        return Px4()
    return None
