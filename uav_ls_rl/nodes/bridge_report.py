# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``mavlink_bridge_node``'s report of how a mission ended, on the latched ``~/mission_report``.

One ``diagnostic_msgs/DiagnosticStatus`` when the mission ends: topic
``~/mission_report`` (``/mavlink_bridge_node/mission_report`` in the root namespace),
reliable and transient local (depth 10), so a subscriber that joins later still gets it.
``name`` is ``mavlink_bridge_node: mission``; ``level`` OK when the mission was done at the
final point, ERROR when it was done elsewhere or a failsafe put the vehicle down;
``message`` the text of the matching log line; ``values`` (strings) the figures under
:data:`KEYS`. The drain keys are empty while the autopilot reported no battery.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

#: The report's topic relative to the bridge's namespace (the node's ``~/mission_report``).
REPORT_TOPIC = "mavlink_bridge_node/mission_report"
#: ``outcome``: done at the final point, done elsewhere, or stopped by a failsafe.
OUTCOMES = ("done", "done away from final", "stopped by failsafe")
#: The report's values: how it ended, the steps, where (grid metres), the battery as the
#: mission counts it, and the autopilot's drain against the model's (percent).
KEYS = ("outcome", "steps", "x_m", "y_m", "at_final", "battery_wh", "battery_source",
        "measured_drain_pct", "modelled_drain_pct", "drain_counted")


def bridge_report(node_name: str, outcome: str, text: str, steps: int,
                  point: tuple[float, float] | None, final: tuple[float, float],
                  battery_wh: float, battery_source: str, drain=None) -> DiagnosticStatus:
    """The report of a mission that ended with ``outcome`` (one of :data:`OUTCOMES`).

    ``drain`` is the :class:`~uav_ls_rl.mavlink.energy.DrainCheck` at the end (``None``:
    the autopilot reported no battery).
    """
    if outcome not in OUTCOMES:
        raise ValueError(f"outcome {outcome!r} is not one of {OUTCOMES}")
    values = {"outcome": outcome, "steps": str(steps),
              "x_m": "" if point is None else f"{point[0]:g}",
              "y_m": "" if point is None else f"{point[1]:g}",
              "at_final": str(point is not None and tuple(point) == tuple(final)).lower(),
              "battery_wh": f"{battery_wh:.4f}", "battery_source": battery_source,
              "measured_drain_pct": "" if drain is None else f"{100 * drain.measured:.1f}",
              "modelled_drain_pct": "" if drain is None else f"{100 * drain.modelled:.1f}",
              "drain_counted": "" if drain is None else drain.counted}
    status = DiagnosticStatus(name=f"{node_name}: mission", hardware_id=node_name,
                              message=text)
    status.level = DiagnosticStatus.OK if outcome == "done" else DiagnosticStatus.ERROR
    status.values = [KeyValue(key=k, value=values[k]) for k in KEYS]
    return status
