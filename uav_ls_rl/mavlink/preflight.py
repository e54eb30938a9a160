# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The preflight contract: the autopilot's parameters the mission relies on, checked once.

Before its first arming the bridge reads these parameters (``PARAM_REQUEST_READ``) and
judges each :class:`Check` of :data:`CONTRACT`: the one table, from which the docs table
is generated (:func:`contract_table`). The checks make sure that when the companion, the
link or the battery fails, the autopilot's own failsafe returns the vehicle to a rally
point (a landing spot or the final point) and lands there, inside a fence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

PREFLIGHT_MODES = ("enforce", "warn", "off")
#: Parameters renamed between autopilot releases: tried when the first name is unknown.
ALIASES = {"MAV_GCS_SYSID": "SYSID_MYGCS"}   # ArduPilot 4.6 and older


@dataclass(frozen=True)
class Context:
    """What the checks compare against: the bridge and the mission."""

    system_id: int          # the bridge's MAVLink system id
    heartbeat_rate_hz: float
    speed_mps: float        # one cell per step: cell_m / step time
    altitude_m: float
    fence_reach_m: float    # farthest fence corner from the home point (m)


Values = dict[str, float]
#: An altitude fence must be this far above the flying altitude.
ALT_FENCE_MARGIN_M = 5.0
#: How the docs table names the mission's numbers.
DOC_FIELDS = dict(system_id="the bridge's system id (255)",
                  hb_timeout_s="3 / `heartbeat_rate_hz` (s)",
                  speed_cm_s="`cell_m` / step (in cm/s)", speed_mps="`cell_m` / step (m/s)",
                  fence_reach_m="the distance of the fence's farthest corner from home",
                  fence_reach_km="that distance in km", alt_max_m="`altitude_m` + 5 m")


@dataclass(frozen=True)
class Check:
    """One rule of the contract on one autopilot's parameters."""

    autopilot: str          # "ardupilot" or "px4"
    params: tuple[str, ...]
    purpose: str
    needed: str             # what is needed; ``{...}`` fields come from :class:`Context`
    ok: Callable[[Values, Context], bool]

    def needed_text(self, ctx: Context | None = None) -> str:
        """What is needed: with the mission's numbers, or (no ``ctx``) as the docs say it."""
        if ctx is None:
            return self.needed.format(**DOC_FIELDS)
        return self.needed.format(
            system_id=ctx.system_id, hb_timeout_s=f"{3.0 / ctx.heartbeat_rate_hz:g} s",
            speed_cm_s=f"{100 * ctx.speed_mps:g} cm/s", speed_mps=f"{ctx.speed_mps:g} m/s",
            fence_reach_m=f"{ctx.fence_reach_m:.0f} m",
            fence_reach_km=f"{ctx.fence_reach_m / 1000:.2f} km",
            alt_max_m=f"{ctx.altitude_m + ALT_FENCE_MARGIN_M:g} m")


def _bit(value: float, mask: int) -> bool:
    return bool(int(value) & mask)


def _is(*allowed: float) -> Callable[[float], bool]:
    return lambda value: value in allowed


def _one(name: str, test: Callable[[float], bool]) -> Callable[[Values, Context], bool]:
    return lambda v, ctx: test(v[name])


A, P = "ardupilot", "px4"
#: ArduCopter FENCE_TYPE bits.
FENCE_ALT_MAX, FENCE_CIRCLE, FENCE_POLYGON = 1, 2, 4

#: The contract, ArduPilot (ArduCopter 4.x) then PX4 (v1.14: names and values as the
#: real autopilot reports them; both flown in the SITL tests).
CONTRACT: tuple[Check, ...] = (
    Check(A, ("FS_GCS_ENABLE",), "companion-loss (GCS) failsafe on, returning",
          "1 (RTL)", _one("FS_GCS_ENABLE", _is(1))),
    Check(A, ("MAV_GCS_SYSID",), "the autopilot watches the bridge's heartbeat",
          "{system_id}",
          lambda v, ctx: int(v["MAV_GCS_SYSID"]) == ctx.system_id),
    Check(A, ("FS_GCS_TIMEOUT",), "the bridge's heartbeat does not trip it",
          ">= {hb_timeout_s} (3 heartbeat periods)",
          lambda v, ctx: v["FS_GCS_TIMEOUT"] >= 3.0 / ctx.heartbeat_rate_hz - 1e-6),
    Check(A, ("BATT_MONITOR",), "a battery monitor", "not 0", _one("BATT_MONITOR", bool)),
    Check(A, ("BATT_FS_LOW_ACT",), "battery failsafe lands or returns",
          "1 (Land) or 2 (RTL)", _one("BATT_FS_LOW_ACT", _is(1, 2))),
    Check(A, ("BATT_LOW_VOLT", "BATT_LOW_MAH"), "a low-battery threshold",
          "either > 0", lambda v, ctx: v["BATT_LOW_VOLT"] > 0 or v["BATT_LOW_MAH"] > 0),
    Check(A, ("WPNAV_SPEED",), "one cell per step", ">= {speed_cm_s}",
          lambda v, ctx: v["WPNAV_SPEED"] >= 100 * ctx.speed_mps - 1e-6),
    Check(A, ("FENCE_ENABLE",), "a fence is enabled", "1", _one("FENCE_ENABLE", _is(1))),
    Check(A, ("FENCE_TYPE",), "the uploaded polygon is used", "polygon bit (4) set",
          _one("FENCE_TYPE", lambda t: _bit(t, FENCE_POLYGON))),
    Check(A, ("FENCE_TYPE", "FENCE_RADIUS"), "a circle fence does not cut the area",
          "circle bit (2) clear, or FENCE_RADIUS >= {fence_reach_m}",
          lambda v, ctx: not _bit(v["FENCE_TYPE"], FENCE_CIRCLE)
          or v["FENCE_RADIUS"] >= ctx.fence_reach_m),
    Check(A, ("FENCE_TYPE", "FENCE_ALT_MAX"), "an altitude fence above the mission",
          "altitude bit (1) clear, or FENCE_ALT_MAX >= {alt_max_m}",
          lambda v, ctx: not _bit(v["FENCE_TYPE"], FENCE_ALT_MAX)
          or v["FENCE_ALT_MAX"] >= ctx.altitude_m + ALT_FENCE_MARGIN_M),
    Check(A, ("FENCE_ACTION",), "a breach returns", "1 (RTL or Land)",
          _one("FENCE_ACTION", _is(1))),
    Check(A, ("RALLY_INCL_HOME",), "RTL goes to rally points, not home", "0",
          _one("RALLY_INCL_HOME", _is(0))),
    Check(A, ("RALLY_LIMIT_KM",), "every rally point is eligible",
          "0, or >= {fence_reach_km}",
          lambda v, ctx: v["RALLY_LIMIT_KM"] == 0
          or v["RALLY_LIMIT_KM"] * 1000 >= ctx.fence_reach_m),
    Check(P, ("COM_OBL_RC_ACT",), "companion (offboard) loss returns", "3 (Return)",
          _one("COM_OBL_RC_ACT", _is(3))),
    Check(P, ("COM_OF_LOSS_T",), "offboard loss is detected", "> 0 s",
          _one("COM_OF_LOSS_T", lambda t: t > 0)),
    Check(P, ("NAV_DLL_ACT",), "a ground-station link loss neither hovers nor drops it",
          "0 (off), 2 (Return) or 3 (Land)", _one("NAV_DLL_ACT", _is(0, 2, 3))),
    Check(P, ("COM_LOW_BAT_ACT",), "battery failsafe lands or returns",
          "2 (Land) or 3 (Return, then Land)", _one("COM_LOW_BAT_ACT", _is(2, 3))),
    Check(P, ("MPC_XY_VEL_MAX",), "one cell per step", ">= {speed_mps}",
          lambda v, ctx: v["MPC_XY_VEL_MAX"] >= ctx.speed_mps - 1e-6),
    Check(P, ("GF_ACTION",), "a fence is enabled and a breach returns", "3 (Return)",
          _one("GF_ACTION", _is(3))),
    Check(P, ("RTL_TYPE",), "Return goes to the closest rally point or home (the bridge "
          "moves home to the final point)", "1 (a mission landing, else the closest safe point)",
          _one("RTL_TYPE", _is(1))),
)


def checks_for(autopilot: str) -> tuple[Check, ...]:
    """The contract's checks of one autopilot."""
    return tuple(c for c in CONTRACT if c.autopilot == autopilot)


def contract_params(autopilot: str) -> list[str]:
    """The parameters to read from one autopilot, each once, in table order."""
    return list(dict.fromkeys(p for c in checks_for(autopilot) for p in c.params))


def violations(autopilot: str, values: Values, ctx: Context) -> list[str]:
    """One line per failed check: the parameters, their values and what is needed.

    A parameter the autopilot does not have is a violation of every check that reads it.
    """
    lines = []
    for check in checks_for(autopilot):
        missing = [p for p in check.params if p not in values]
        have = ", ".join(f"{p} = {values[p]:g}" for p in check.params if p in values)
        if missing:
            lines.append(f"{', '.join(missing)} not found on the autopilot "
                         f"({check.purpose}: needed {check.needed_text(ctx)})")
        elif not check.ok(values, ctx):
            lines.append(f"{have}: needed {check.needed_text(ctx)} ({check.purpose})")
    return lines


def fence_reach_m(corners_ned: list[tuple[float, float]]) -> float:
    """The farthest corner of the fence from the home point (local NED origin)."""
    return max(math.hypot(n, e) for n, e in corners_ned)


def contract_table() -> str:
    """The Markdown table of the contract (what ``docs/mavlink.md`` shows)."""
    rows = ["| autopilot | parameter | needed | why |", "|---|---|---|---|"]
    for c in CONTRACT:
        names = ", ".join(f"`{p}`" for p in c.params)
        alias = "".join(f" (or `{ALIASES[p]}`)" for p in c.params if p in ALIASES)
        rows.append(f"| {'ArduPilot' if c.autopilot == A else 'PX4'} | {names}{alias} | "
                    f"{c.needed_text()} | {c.purpose} |")
    return "\n".join(rows)
