# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The mission's energy and state on a real vehicle, counted as the simulator counts them.

Each completed step spends a flying or a landed step of the scenario's model
(:class:`uav_ls_rl.mission.Energy`). The autopilot's battery percentage, times the
scenario's battery, is a second reading; ``battery_source`` picks the model's, the
autopilot's, or the lower remaining energy of the two (``min``). The reported battery
never rises during a mission, whatever the autopilot says after a reconnect.
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_ls_rl.grid import snap_m
from uav_ls_rl.mavlink.mapping import GridMapping
from uav_ls_rl.mavlink.telemetry import Telemetry
from uav_ls_rl.mission import UavState
from uav_ls_rl.units import j_to_wh


@dataclass(frozen=True)
class DrainCheck:
    """Measured against modelled drain, as fractions of the battery."""

    measured: float
    modelled: float
    tolerance: float
    source: str = "min"     # the mission's ``battery_source``

    @property
    def differs(self) -> bool:
        """Whether the two differ by more than the tolerance."""
        return abs(self.measured - self.modelled) > self.tolerance

    @property
    def counted(self) -> str:
        """Which reading the mission's battery follows now: ``autopilot`` or ``model``."""
        if self.source == "min":
            return "autopilot" if self.measured > self.modelled else "model"
        return self.source

    def describe(self) -> str:
        """One line for the log and diagnostics: the two drains and what the mission counts.

        A simulated battery that drains with time (PX4 SITL's) reads far above the model
        early, one that a landed vehicle does not draw reads below it: the line says
        whether that reading now shapes the mission or only informs.
        """
        if self.counted == "autopilot":
            effect = (f"the mission counts the autopilot's reading (battery_source "
                      f"{self.source}); battery_source:=model if that battery is simulated")
        else:
            effect = f"the mission counts the model (battery_source {self.source})"
        return (f"measured drain {100 * self.measured:.0f}% of the battery, modelled "
                f"{100 * self.modelled:.1f}% (tolerance {100 * self.tolerance:.0f}%); "
                f"{effect}")


class MissionEnergy:
    """Spent energy of one mission in the model's integer units; monotone by construction."""

    def __init__(self, model, battery_source: str = "min", drain_tolerance: float = 0.1):
        """``model`` is a :class:`uav_ls_rl.mission.MissionModel`."""
        self.model = model
        self.energy = model.energy
        self.source = battery_source
        self.tolerance = drain_tolerance
        self.model_spent = 0      # what the scenario's model spent over the completed steps
        self.spent = 0            # what the mission reports: never decreases
        self.steps = 0
        self.start_fraction: float | None = None

    def _autopilot_spent(self, fraction: float | None) -> int | None:
        if fraction is None:
            return None
        remaining_j = max(min(fraction, 1.0), 0.0) * self.energy.battery_j
        return int(self.energy.spent_from_remaining_j(remaining_j))

    def complete_step(self, landed: bool, fraction: float | None) -> int:
        """Count a completed step (a landed or a flying one); return the reported spent."""
        self.steps += 1
        self.model_spent += self.energy.landed_units if landed else self.energy.flight_units
        measured = self._autopilot_spent(fraction)
        if self.source == "model" or measured is None:
            spent = self.model_spent
        elif self.source == "autopilot":
            spent = measured
        else:
            spent = max(self.model_spent, measured)
        self.spent = max(self.spent, spent)
        return self.spent

    def start(self, fraction: float | None) -> None:
        """The mission starts (the initial state): remember the autopilot's reading."""
        self.start_fraction = fraction

    def drain(self, fraction: float | None) -> DrainCheck | None:
        """Measured (autopilot) against modelled drain since the start; ``None``: unknown."""
        if fraction is None or self.start_fraction is None:
            return None
        modelled = self.model_spent * float(self.energy.unit_j) / self.energy.battery_j
        return DrainCheck(self.start_fraction - fraction, modelled, self.tolerance,
                          self.source)

    @property
    def done(self) -> bool:
        """MODEL.md's end of mission, on the reported energy."""
        return bool(self.energy.exhausted(self.spent))

    @property
    def remaining_wh(self) -> float:
        """Battery left in watt-hours, as ``uav/state`` carries it."""
        return j_to_wh(float(self.energy.remaining_j(self.spent)))

    def grid_point(self, telemetry: Telemetry,
                   mapping: GridMapping) -> tuple[float, float, bool] | None:
        """``(x, y, at a landing spot)`` of the vehicle snapped to the grid; ``None``: unknown."""
        if telemetry.position_ned is None:
            return None
        scenario = self.model.scenario
        x, y, _ = mapping.from_ned(*telemetry.position_ned)
        gx, gy = snap_m((x, y), scenario.cell_m, scenario.grid_points)
        return float(gx), float(gy), bool(self.model.is_landing_spot[
            self.model.index_of((gx, gy))])

    def complete(self, telemetry: Telemetry, mapping: GridMapping) -> int:
        """Count the step ``telemetry`` reports: landed only if down on a landing spot.

        A stay anywhere else is a hover in the model, whatever the vehicle did.
        """
        point = self.grid_point(telemetry, mapping)
        landed = telemetry.step == "landed" and point is not None and point[2]
        return self.complete_step(bool(landed), telemetry.battery_fraction)

    def state(self, telemetry: Telemetry, mapping: GridMapping) -> UavState | None:
        """The vehicle snapped to the grid with the mission's battery; ``None``: no position."""
        point = self.grid_point(telemetry, mapping)
        if point is None:
            return None
        x, y, at_spot = point
        return UavState(x, y, self.remaining_wh, bool(telemetry.on_ground and at_spot),
                        at_spot, self.done)
