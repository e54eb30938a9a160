# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The learner's settings, and which worlds a nominal scenario can be adapted to."""

from __future__ import annotations

from dataclasses import dataclass

from uav_ls_rl.adapt.fit import STAGES
from uav_ls_rl.errors import UserError
from uav_ls_rl.scenario import Scenario

METHODS = ("model", "dqn", "live")

#: Scenario keys that may differ between the nominal scenario and the true world.
WORLD_KEYS = ("users_m", "obstacles", "channel")


def check_compatible(nominal: Scenario, world: Scenario) -> None:
    """One-line :class:`UserError` unless only users, obstacles and channel differ."""
    a, b = nominal.to_dict(), world.to_dict()
    differ = []
    for section in ("grid", "uav"):
        differ += [f"{section}.{k}" for k in a[section] if a[section][k] != b[section][k]]
    if a["landing_spots_m"] != b["landing_spots_m"]:
        differ.append("landing_spots_m")
    if differ:
        raise UserError(f"world '{world.name}' does not match scenario '{nominal.name}' in "
                        f"{', '.join(differ)}: only {', '.join(WORLD_KEYS)} may differ")


@dataclass(frozen=True)
class AdaptConfig:
    """Hyperparameters of the learners (the defaults are the ones benchmarked)."""

    method: str = "model"
    length_cells: float = 1.0        # correlation length of the rate correction, grid cells
    prior_sd: float = 1.0            # prior deviation of the local log rate correction
    point_sd: float = 1.0            # ... of a log correction of one point alone (not spread)
    level_sd: float = 0.5            # prior deviation of the map-wide log rate correction
    offset_range_db: tuple[float, float] = (-40.0, 20.0)   # cell-edge SNR offsets tried
    offset_sd_db: float = 15.0       # prior deviation of the cell-edge SNR offset
    user_weight_sd: float = 0.5      # prior deviation of a user's share of its rates (0: off)
    user_group_m: float = 200.0      # users this close share their fate (correlated shares)
    user_misfit_sd: float = 0.3      # relative misfit of a point mean in the users' fit
    user_evidence_margin: float = 0.2  # log odds for users gone over links shadowed
    user_min_points: int = 2         # users gone must show at this many points
    unmapped_buildings: int = 1      # at most this many buildings not on the map, placed
    building_candidates: int = 441   # ... from this many footprint centres at most
    building_cost: float = 0.1       # ... the fit's cost of one building (log odds)
    beta: float = 0.5                # optimism: posterior deviations added when exploring
    explore_margin: float = 0.02     # explore only if optimism promises this much more
    noise_prior_samples: float = 4.0  # weight of the nominal fading variance per point
    misfit_sd: float = 0.03          # log rate misfit a point mean keeps however often measured
    fit_steps: int = 3000            # gradient steps of a fit stage (paper grid, grows)
    fit_batch: int = 1024
    fit_lr: float = 1e-3
    fit_target: float = 0.998        # a fit stage stops once the net flies this share
    keep_tolerance: float = 0.01     # the kept net must fly within this of the plan
    advantage_weight: float = 10.0   # weight of the plan's advantages in the last fit stage
    margin_weight: float = 10.0      # weight of the hinge on the plan's action's lead
    fit_stages: tuple[str, ...] = STAGES   # fit stages tried until the kept net flies the plan
    replan_in_mission: bool = True   # re-plan mid-mission on measurements the belief denies
    replan_z: float = 3.0            # ... beyond this many fading deviations (log rate)
    replan_gap_steps: int = 1        # ... at most once per this many steps
    replan_gap_on_change: bool = False  # ... counted only from a re-plan that changed the route
    replan_caution: float = 0.5      # ... on the map this many posterior deviations below
    cautious_floor_prior: bool = True   # ... but not below the offset and shares' map
    probe_in_mission: bool = True    # a re-plan may first fly to measure a place (value of info)
    probe_caution: float = 0.5       # ... judged on the map this many deviations below the mean
    probe_margin: float = 0.01       # ... if it is expected to add this share of the plan's data
    probe_risk: float = 0.05         # ... and losing at most this share if the place disappoints
    probe_candidates: int = 8        # ... the landing spots and this many most promising points
    plan_first_mission: bool = True  # fly the prior's plan in mission 1, not the weights
    dqn_episodes: int = 2000         # "dqn": most imagined episodes per fit
    live_epsilon: float = 0.1        # "live": exploration on real missions
    live_updates: int = 400          # "live": gradient steps after each mission
    seed: int = 0
