# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What a learner believes about the sum rate map, and when a mission contradicts it.

The believed map is built in layers, each explaining what the ones before leave:

1. a map-wide cell-edge SNR offset (:meth:`RateBelief.fit_offset`): the nominal map as it
   would be at another SNR, the offset that best explains the measured point means;
2. a share per nominal user (:meth:`RateBelief.fit_user_weights`): the sum rate is a sum
   over users, so a user who is not there (removed, moved away) is learned from the points
   near them and vanishes from the *whole* map, also where the UAV has not been;
3. buildings that are not on the map (:meth:`RateBelief.fit_buildings`): less rate than
   the map where a box placed on the ground shadows the links that the measurements say
   are lost, so that the shadow is believed in behind the box only, also where the UAV
   has not been;
4. a local correction: a Gaussian process on ``log(measured / prior)`` over the grid
   (buildings not placed, users that were not on the map).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from uav_ls_rl.adapt.config import AdaptConfig
from uav_ls_rl.channel import expected_rate, shadowed_by_each
from uav_ls_rl.mission import MissionModel


#: Candidate boxes whose shadows are averaged for a building's uncertain place.
BOX_AVERAGE = 64
#: Grid points whose links are tested against every candidate box at once (bounds the
#: temporary arrays of the slab test).
BOX_TEST_POINTS = 16


class CorrectedRates:
    """A sum rate map standing in for :class:`uav_ls_rl.channel.RateMaps` in a model.

    Imagined missions collect the map's value exactly (the map is already a mean).
    """

    def __init__(self, sum_rate: np.ndarray):
        self.expected_sum_rate = np.asarray(sum_rate, dtype=float).copy()
        self.expected_sum_rate.setflags(write=False)

    def sample_rates(self, rng: np.random.Generator, point_idx) -> np.ndarray:
        """The map at ``point_idx`` as one column (the env sums over users)."""
        return self.expected_sum_rate[np.asarray(point_idx)][:, None]


def model_with_rates(model: MissionModel, sum_rate: np.ndarray) -> MissionModel:
    """The same grid, dynamics and shield as ``model``, collecting ``sum_rate`` instead."""
    out = copy.copy(model)
    out.rates = CorrectedRates(sum_rate)
    return out


def _box_least_squares(gram: np.ndarray, rhs: np.ndarray, sweeps: int = 100) -> np.ndarray:
    """``argmin 1/2 w'Gw - w'b`` over ``0 <= w <= 1`` (G positive definite), by coordinates."""
    w = np.clip(np.linalg.solve(gram, rhs), 0.0, 1.0)
    diag = np.diag(gram)
    for _ in range(sweeps):
        before = w.copy()
        for k in range(len(w)):
            w[k] = min(max(w[k] + (rhs[k] - gram[k] @ w) / diag[k], 0.0), 1.0)
        if np.abs(w - before).max() < 1e-9:
            break
    return w


class RateBelief:
    """What the learner believes about the sum rate at every grid point (module docstring).

    The measurements at one point enter as the log of their running mean, with the variance
    of that log under fading: the nominal squared coefficient of variation per point,
    shrunk toward the one measured, over the count, plus a misfit no count removes.
    """

    def __init__(self, nominal: MissionModel, cfg: AdaptConfig):
        self.nominal_rate = nominal.rates.expected_sum_rate.astype(float)
        self.prior = self.nominal_rate
        self.tiny = 1e-9 * max(float(self.prior.max()), 1e-300)
        # The nominal map per user as it would be at other cell-edge SNRs: (offsets, P, K).
        self.offsets_db = np.arange(cfg.offset_range_db[0], cfg.offset_range_db[1] + 0.5, 1.0)
        gain = 10.0 ** (self.offsets_db / 10.0)
        snr = self.offset_snr = nominal.rates.snr
        self.offset_user_maps = np.stack([
            expected_rate(snr * g, nominal.rates.fading, nominal.rates.rayleigh_sigma)
            for g in gain])
        self.offset_maps = self.offset_user_maps.sum(axis=2)
        self.best_offset = self.zero_offset = int(np.argmin(np.abs(self.offsets_db)))
        self.user_weights = np.ones(self.offset_user_maps.shape[2])
        self.offset_sd_db = cfg.offset_sd_db
        self.user_misfit_var = cfg.user_misfit_sd ** 2
        self.user_evidence_margin = cfg.user_evidence_margin
        self.cautious_floor_prior = cfg.cautious_floor_prior
        self.user_min_points = cfg.user_min_points
        users_m = self._users_m = np.asarray(nominal.scenario.users_m,
                                             dtype=float).reshape(-1, 2)
        self.buildings_most, self.building_cost = cfg.unmapped_buildings, cfg.building_cost
        self.buildings: list[tuple[tuple[float, ...], tuple[float, ...]]] = []
        if self.buildings_most:
            self._init_buildings(nominal, cfg.building_candidates)
        self.user_precision = None
        if cfg.user_weight_sd > 0 and len(users_m):
            dist_sq = ((users_m[:, None, :] - users_m[None, :, :]) ** 2).sum(-1)
            together = np.exp(-dist_sq / (2.0 * cfg.user_group_m ** 2))
            cov = cfg.user_weight_sd ** 2 * (0.8 * together + 0.2 * np.eye(len(users_m)))
            self.user_precision = np.linalg.inv(cov)
        rng = np.random.default_rng(12345)
        samples = np.stack([nominal.rates.sample_rates(rng, np.arange(nominal.num_points))
                            .sum(axis=1) for _ in range(256)])
        self.cv2_prior = np.maximum(samples.var(axis=0) / (self.prior + self.tiny) ** 2, 1e-4)
        #: The variance of the log of one measurement (fading is skewed: one deep fade is
        #: no contradiction).
        self.log_var_prior = np.maximum(np.log(samples + self.tiny).var(axis=0), 1e-4)
        self.prior_samples = cfg.noise_prior_samples
        self.nugget = cfg.misfit_sd ** 2
        self.signal_var = cfg.prior_sd ** 2 + cfg.level_sd ** 2 + cfg.point_sd ** 2
        self.point_var = cfg.point_sd ** 2
        dist_sq = ((nominal.points_m[:, None, :] - nominal.points_m[None, :, :]) ** 2).sum(-1)
        length_m = cfg.length_cells * nominal.scenario.cell_m
        # A map-wide level and changes over about a cell (a moved user); one point's own
        # part is added where a point is measured below the nominal map (:meth:`_own_var`).
        self.kernel = (cfg.level_sd ** 2
                       + cfg.prior_sd ** 2 * np.exp(-dist_sq / (2.0 * length_m ** 2)))
        self.count = np.zeros(nominal.num_points)
        self.total = np.zeros(nominal.num_points)
        self.total_sq = np.zeros(nominal.num_points)

    def add(self, point: np.ndarray, sum_rate: np.ndarray) -> None:
        """Record measured sum rates at grid points."""
        np.add.at(self.count, point, 1.0)
        np.add.at(self.total, point, sum_rate)
        np.add.at(self.total_sq, point, np.square(sum_rate))

    def fit_offset(self) -> float:
        """The SNR offset (dB) that best explains the point means (least absolute log error).

        Robust to a few points that differ for local reasons (a building, a moved user):
        every visited point counts once, whatever its number of measurements.
        """
        seen = np.flatnonzero(self.count)
        if len(seen) == 0:
            self.prior = self.nominal_rate
            return 0.0
        mean = self.total[seen] / self.count[seen]
        error = np.abs(np.log(mean + self.tiny) - np.log(self.offset_maps[:, seen] + self.tiny))
        cost = error.sum(axis=1) + 1e-9 * np.abs(self.offsets_db)   # ties: the smallest shift
        self.best_offset = int(np.argmin(cost))
        self.prior = self.offset_maps[self.best_offset]
        return float(self.offsets_db[self.best_offset])

    def _point_stats(self, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Point means and the variance of their log under fading, at the visited points."""
        n = self.count[seen]
        mean = self.total[seen] / n + self.tiny
        sample_cv2 = (np.maximum(self.total_sq[seen] / n - mean ** 2, 0.0)
                      * n / np.maximum(n - 1, 1) / mean ** 2)
        cv2 = ((self.prior_samples * self.cv2_prior[seen] + (n - 1) * sample_cv2)
               / (self.prior_samples + n - 1))
        return mean, cv2 / n + self.nugget

    def fit_prior(self) -> np.ndarray:
        """Offset and user shares (0 to 1) that explain the point means; sets the prior map.

        A user may be gone (0), shadowed or partly gone, never more than there: more rate
        than the prior is the offset's or the local correction's to explain. Users near
        each other share their fate (a group moves or leaves together): their shares' prior
        deviations (``user_weight_sd``) are correlated over ``user_group_m``. The shares are
        the weighted least squares fit of the means' relative errors (each weighted by what
        fading leaves uncertain) under that prior, for two offsets: none, and the one of
        :meth:`fit_offset`; the one with the smaller posterior cost is kept (a few
        measurements below the prior are often users gone, not another SNR). A point's
        relative error counts with at least ``user_misfit_sd`` however often it was measured:
        a building shadows a few points, users gone lower every point near them.
        """
        self.fit_offset()
        seen = np.flatnonzero(self.count)
        if len(seen) == 0 or self.offset_user_maps.shape[2] == 0:
            return self.user_weights
        mean, var = self._point_stats(seen)
        self.best_offset, weights = self._fit_shares(seen, mean, var)
        users = self.offset_user_maps[self.best_offset]
        if self.user_precision is not None and not np.all(weights == 1.0):
            keep = np.ones(len(seen), dtype=bool)
            scale = self._share_scale(mean, var)
            design, target = users[seen] * scale[:, None], mean * scale
            for _ in range(self.user_min_points - 1):
                # Users gone must show at several points: leave out the one that argues
                # for the shares most (a building over one point is not users gone).
                gain = (design.sum(axis=1) - target) ** 2 - (design @ weights - target) ** 2
                keep[np.argmax(np.where(keep, gain, -np.inf))] = False
                _, weights = self._fit_shares(seen[keep], mean[keep], var[keep],
                                              offsets=(self.best_offset,))
                if np.all(weights == 1.0):
                    break
            if not self._shares_explain(seen[keep], mean[keep], var[keep], users, weights):
                weights = np.ones(users.shape[1])
        self.user_weights = weights
        self.prior = users @ self.user_weights
        if self.buildings_most:
            self.fit_buildings(seen, mean, var)
        return self.user_weights

    def _init_buildings(self, nominal: MissionModel, candidates: int) -> None:
        """Boxes an unmapped building may be: footprints on a half-cell raster, two sizes.

        And two heights: below the UAV it shadows far links only, above it every link that
        crosses its footprint.
        """
        scenario = nominal.scenario
        cell, size = scenario.cell_m, scenario.size_m
        steps = int(round(2 * size / cell)) + 1
        stride = max(1, math.ceil(steps / math.sqrt(max(candidates, 1))))
        ticks = np.linspace(0.0, size, steps)[::stride]
        cx, cy = (a.ravel() for a in np.meshgrid(ticks, ticks))
        lo, hi = [], []
        for half in (0.3 * cell, 0.5 * cell):
            for height in (0.75 * scenario.altitude_m, 2.0 * scenario.altitude_m):
                lo.append(np.stack([cx - half, cy - half, np.zeros_like(cx)], axis=1))
                hi.append(np.stack([cx + half, cy + half, np.full_like(cx, height)], axis=1))
        self._box_lo, self._box_hi = np.concatenate(lo), np.concatenate(hi)
        self._points_m, self._altitude_m = nominal.points_m, scenario.altitude_m
        self._known_blocked = nominal.rates.blocked
        self._nlos_gain = scenario.nlos_factor
        self._fading = (scenario.fading, scenario.rayleigh_sigma)
        self._nlos_maps: dict[int, np.ndarray] = {}
        self._blocked: dict[int, np.ndarray] = {}      # point -> (K, B) links shadowed
        self._box_masks: dict[int, np.ndarray] = {}    # box -> (P, K) links shadowed

    def _blocked_at(self, points: np.ndarray) -> np.ndarray:
        """Which links each candidate box shadows at ``points``: (n, K, B), once a point."""
        new = [p for p in map(int, points) if p not in self._blocked]
        for start in range(0, len(new), BOX_TEST_POINTS):
            chunk = new[start:start + BOX_TEST_POINTS]
            masks = shadowed_by_each(self._points_m[chunk], self._altitude_m, self._users_m,
                                     self._box_lo, self._box_hi)
            self._blocked.update(zip(chunk, masks))
        return np.stack([self._blocked[int(p)] for p in points])

    def _box_shadow(self, box: int) -> np.ndarray:
        """The links box ``box`` shadows at every grid point: (P, K), computed once a box."""
        if box not in self._box_masks:
            step = BOX_TEST_POINTS * len(self._box_lo)   # as many pairs as one chunk above
            self._box_masks[box] = np.concatenate([
                shadowed_by_each(self._points_m[start:start + step], self._altitude_m,
                                 self._users_m, self._box_lo[[box]], self._box_hi[[box]])[..., 0]
                for start in range(0, len(self._points_m), step)])
        return self._box_masks[box]

    def _shadow_loss(self, index: int) -> np.ndarray:
        """Per point and user, the rate a link loses when a building shadows it: (P, K)."""
        if index not in self._nlos_maps:
            gain = 10.0 ** (self.offsets_db[index] / 10.0)
            nlos = expected_rate(self.offset_snr * gain * self._nlos_gain, *self._fading)
            self._nlos_maps[index] = np.where(
                self._known_blocked, 0.0, self.offset_user_maps[index] - nlos)
        return self._nlos_maps[index]

    def fit_buildings(self, seen: np.ndarray, mean: np.ndarray, var: np.ndarray) -> list:
        """Buildings not on the map: the boxes whose shadows best explain the rate lost.

        One box at a time, up to ``unmapped_buildings``, each the candidate whose shadow
        best fits the means' relative errors (weighted as in the shares' fit), kept while
        the fit gains more than ``building_cost``. Tried over the shares' map and over the
        nominal map with every user there: lost links, or users partly gone, whichever
        costs less with its prior. The map gains the shadows, behind the boxes only.
        """
        scale = self._share_scale(mean, var)
        options = [(self.best_offset, self.user_weights)]
        if self.best_offset != self.zero_offset or not np.all(self.user_weights == 1.0):
            options.append((self.zero_offset, np.ones_like(self.user_weights)))
        blocked_seen = self._blocked_at(seen)   # (n, K, B)
        best = None
        for index, weights in options:
            loss = self._shadow_loss(index)[seen] * weights    # (n, K)
            prior = self.offset_user_maps[index][seen] @ weights
            lost = np.zeros(blocked_seen.shape[:2], dtype=bool)
            cost = 0.5 * float(np.sum(((prior - mean) * scale) ** 2))
            chosen, last_costs = [], None
            for _ in range(self.buildings_most):
                union = blocked_seen | lost[:, :, None]
                drop = np.einsum("nk,nkb->nb", loss, union)
                costs = 0.5 * (((prior[:, None] - drop - mean[:, None])
                                * scale[:, None]) ** 2).sum(axis=0)
                pick = int(np.argmin(costs))
                if costs[pick] + self.building_cost >= cost:
                    break
                cost, lost, last_costs = float(costs[pick]), union[:, :, pick], costs
                chosen.append(pick)
            total = (cost + self.building_cost * len(chosen) + self._shares_prior_cost(weights)
                     + self._offset_prior_cost(index))
            if best is None or total < best[0]:
                best = (total, index, weights, chosen, last_costs)
        _, index, weights, chosen, last_costs = best
        self.buildings = [(tuple(self._box_lo[b]), tuple(self._box_hi[b])) for b in chosen]
        if chosen or index != self.best_offset or weights is not self.user_weights:
            self.best_offset, self.user_weights = index, weights
            lost = np.zeros(self._known_blocked.shape)
            if chosen:
                lost = self._lost_links(chosen, last_costs)
            self.prior = (self.offset_user_maps[index] - self._shadow_loss(index) * lost) @ weights
        return self.buildings

    def _lost_links(self, chosen: list[int], last_costs: np.ndarray) -> np.ndarray:
        """Per point and user, the chance that a link is shadowed by the boxes found: (P, K).

        The boxes before the last are taken as found; the last one's place is uncertain
        (many boxes shadow a few measured links alike), so its shadow is averaged over the
        candidates, each weighted by the likelihood of its fit (the best
        :data:`BOX_AVERAGE` of them).
        """
        found = np.zeros(self._known_blocked.shape, dtype=bool)
        for box in chosen[:-1]:
            found |= self._box_shadow(box)
        last = np.argsort(last_costs)[:BOX_AVERAGE]
        odds = np.exp(-(last_costs[last] - last_costs[last[0]]))
        lost = np.zeros(found.shape)
        for box, weight in zip(last, odds / odds.sum()):
            lost += weight * (found | self._box_shadow(int(box)))
        return lost

    def _shares_prior_cost(self, weights: np.ndarray) -> float:
        """Minus the log prior of the user shares (correlated over ``user_group_m``)."""
        if self.user_precision is None:
            return 0.0
        return 0.5 * float((weights - 1) @ self.user_precision @ (weights - 1))

    def _fit_shares(self, seen: np.ndarray, mean: np.ndarray, var: np.ndarray,
                    offsets: tuple[int, ...] | None = None) -> tuple[int, np.ndarray]:
        """The offset index (none or :meth:`fit_offset`'s) and the user shares fitted to it."""
        scale = self._share_scale(mean, var)
        target = mean * scale
        best = None
        for index in offsets or dict.fromkeys((self.zero_offset, self.best_offset)):
            users = self.offset_user_maps[index]
            design = users[seen] * scale[:, None]
            if self.user_precision is None:
                weights = np.ones(users.shape[1])
                cost = 0.0
            else:
                gram = design.T @ design + self.user_precision
                rhs = design.T @ target + self.user_precision.sum(axis=1)
                weights = _box_least_squares(gram, rhs)
                cost = self._shares_prior_cost(weights)
            cost += (0.5 * np.sum((design @ weights - target) ** 2)
                     + self._offset_prior_cost(index))
            if best is None or cost < best[0]:
                best = (cost, index, weights)
        return best[1], best[2]

    def _offset_prior_cost(self, index: int) -> float:
        """Minus the log prior of the cell-edge SNR offset ``offsets_db[index]``."""
        return 0.5 * float(self.offsets_db[index] / self.offset_sd_db) ** 2

    def _share_scale(self, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
        """Weights that make the shares' residuals relative errors, with at least the misfit."""
        return 1.0 / (mean * np.sqrt(var + self.user_misfit_var))

    def _shares_explain(self, seen: np.ndarray, mean: np.ndarray, var: np.ndarray,
                        users: np.ndarray, weights: np.ndarray) -> bool:
        """Users gone, or links shadowed? Whether the shares are the better explanation.

        The local correction explains what either prior leaves; the shares are dropped
        where they leave it clearly more to explain (its log evidence lower by more than
        ``user_evidence_margin``): a building shadows a few points, which the correction
        alone explains more cheaply than shares that lower every point near the user.
        """
        factor = self._correction_factor(seen, mean, var)
        return (self._correction_cost(factor, mean, seen, users @ weights)
                <= self._correction_cost(factor, mean, seen, users.sum(axis=1))
                + self.user_evidence_margin)

    def _own_var(self, seen: np.ndarray, mean: np.ndarray) -> np.ndarray:
        """Variance of each visited point's own part: ``point_sd``, where it measured less.

        A building under the UAV blocks every link there, not its neighbours'; nothing
        raises one point's rates alone, so a rise spreads as a local change.
        """
        return np.where(mean < self.nominal_rate[seen], self.point_var, 0.0)

    def _correction_factor(self, seen: np.ndarray, mean: np.ndarray,
                           var: np.ndarray) -> np.ndarray:
        """Cholesky factor of the local correction's covariance at the visited points."""
        return np.linalg.cholesky(self.kernel[np.ix_(seen, seen)]
                                  + np.diag(var + self._own_var(seen, mean)))

    def _whitened(self, factor: np.ndarray, mean: np.ndarray, seen: np.ndarray,
                  prior: np.ndarray) -> np.ndarray:
        """The log ratios of the means to ``prior``, whitened by the correction's factor."""
        return np.linalg.solve(factor, np.log(mean / (prior[seen] + self.tiny)))

    def _correction_cost(self, factor: np.ndarray, mean: np.ndarray, seen: np.ndarray,
                         prior: np.ndarray) -> float:
        """Minus the log evidence of the local correction that takes ``prior`` to the means.

        (Less the log determinant, which does not depend on the prior.)
        """
        white = self._whitened(factor, mean, seen, prior)
        return 0.5 * float(white @ white)

    def log_posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and deviation of ``log(rate / prior rate)`` at every grid point."""
        self.fit_prior()
        seen = np.flatnonzero(self.count)
        if len(seen) == 0:
            return np.zeros_like(self.prior), np.full_like(self.prior,
                                                           math.sqrt(self.signal_var))
        mean, var = self._point_stats(seen)
        own = self._own_var(seen, mean)
        cross = self.kernel[:, seen].copy()
        cross[seen, np.arange(len(seen))] += own
        signal_var = np.full(len(self.prior), self.signal_var)
        signal_var[seen] -= self.point_var - own   # a rise measured has no part of its own
        factor = self._correction_factor(seen, mean, var)
        alpha = np.linalg.solve(factor.T, self._whitened(factor, mean, seen, self.prior))
        half = np.linalg.solve(factor, cross.T)
        var_post = np.maximum(signal_var - (half ** 2).sum(axis=0), 0.0)
        return cross @ alpha, np.sqrt(var_post)

    def rate_map(self, optimism: float = 0.0) -> np.ndarray:
        """The believed sum rate map; ``optimism`` posterior deviations above the mean."""
        return self.map_and_deviation(optimism)[0]

    def cautious_map(self, caution: float) -> tuple[np.ndarray, np.ndarray]:
        """The map a re-plan within a mission trusts, and the deviation of its log.

        What the belief takes for better than the nominal map counts ``caution`` posterior
        deviations lower, but not below the nominal map: a detour to a place believed
        better, not yet measured, must be worth it even if the place disappoints. What it
        takes for worse counts as believed (so that the places not measured are not
        worth less than the one where the UAV is, only for not being measured).
        """
        rates, log_sd = self.map_and_deviation()
        floor = self.nominal_rate if not self.cautious_floor_prior else np.maximum(
            self.nominal_rate, self.prior)
        low = np.maximum(rates * np.exp(-caution * log_sd), floor)
        return np.minimum(rates, low), log_sd

    def map_and_deviation(self, optimism: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`rate_map` and the posterior deviation of its log at every point."""
        log_mean, log_sd = self.log_posterior()
        return (self.prior + self.tiny) * np.exp(log_mean + optimism * log_sd), log_sd


class InMissionSurprise:
    """Whether this mission's measurements contradict the map its plan assumed.

    Per point, the log of the mean of the rates measured since the last plan is compared
    with the log of the map the flown policy assumed (the nominal map before any plan);
    the deviation counts in units of what fading explains for that many samples (the
    variance of the log of one nominal sample for one, the nominal squared coefficient of
    variation over the count for more, plus the misfit). Beyond
    ``replan_z`` of them, at most once per ``replan_gap_steps`` steps, the learner
    re-plans.
    """

    def __init__(self, belief: RateBelief, assumed: np.ndarray, cfg: AdaptConfig):
        self.cv2 = belief.cv2_prior
        self.log_var = belief.log_var_prior
        self.nugget = belief.nugget
        self.tiny = belief.tiny
        self.z = cfg.replan_z
        self.gap = cfg.replan_gap_steps
        self.planned(assumed, 0)

    def planned(self, assumed: np.ndarray | None, step: int, hold: bool = True) -> None:
        """A new plan from ``assumed`` (None: keep the last map) at mission step ``step``.

        ``hold``: the next re-plan waits ``replan_gap_steps`` (a plan that kept the route
        flown so far does not make the next contradiction wait).
        """
        if assumed is not None:
            self.assumed = np.asarray(assumed, dtype=float)
        self.count = np.zeros_like(self.assumed)
        self.total = np.zeros_like(self.assumed)
        self.last = step if step and hold else step - self.gap

    def add(self, point: int, rate: float, step: int) -> bool:
        """Add a measurement; True if it is time to re-plan."""
        self.count[point] += 1.0
        self.total[point] += rate
        if step - self.last < self.gap:
            return False
        n = self.count[point]
        deviation = abs(math.log((self.total[point] / n + self.tiny)
                                 / (self.assumed[point] + self.tiny)))
        spread = self.log_var[point] if n == 1 else self.cv2[point] / n
        return deviation > self.z * math.sqrt(spread + self.nugget)
