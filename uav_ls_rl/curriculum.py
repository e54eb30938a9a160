# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Coarse-to-fine training: the same scenario on coarser grids seeds the fine one.

A fine grid of an area is a coarse grid with every cell split; the optimal missions of the
two collect nearly the same data (within 0.5% on our scale scenarios), and with the
grid-independent ``fourier`` encoding (:mod:`uav_ls_rl.features`) and rewards scaled with
the grid (``grid_reward_scale``), a Q-network of the coarse grid is a Q-network of the fine
one, in the same units. So the ``fine`` preset trains the scenario on the paper's 11 x 11
grid first (seconds), then on each finer grid up to the asked one, each stage starting
from the weights of the one before; a seeded stage explores less and learns slower
(:data:`SEEDED`). A coarse grid snaps the landing spots to its points; with ``coarse_shift`` its
origin moves so that the spots are its points, with ``coarse_true_spots`` the coarse point
nearest each spot stands for it, with the spot's rates and network input
(:class:`uav_ls_rl.coarse.CoarseMissionModel`). Each seeded stage first flies its seed: a
coarse stage whose seed already reaches :data:`STAGE_RATIO` is not trained (a row of 0
missions), and the fine stage keeps the seed as its best weights until training beats it.

A coarse stage ends once its greedy mission reaches :data:`STAGE_RATIO` of that grid's
dynamic-programming optimum (the signal ``--stop-ratio`` uses for the last stage), or when
its share of the run's time limit (:data:`STAGE_TIME_SHARE`) is spent. It runs as attempts
of :data:`ATTEMPT_EPISODES` missions (:data:`SEEDED_ATTEMPT_EPISODES` on a seeded grid), up
to :data:`ATTEMPTS`, each from the same starting weights (fresh ones on the coarsest grid)
with a new seed, and the best attempt seeds the next stage. A run that has not found the
optimum's route by then has usually settled on one with a wasted step or a short rest and
rarely leaves it, while a new attempt usually gets there first (``docs/experiments.md``).
With ``coarse_plan_share`` that share of a coarse stage's missions is flown by its grid's
optimal plan (the one its stop is measured against), with ``last_plan_share`` that of the
last stage by the asked grid's: their returns put the optimal route's and rest's values in
the replay, which an attempt that has settled at another spot or a short rest never sees
(the ``fine`` preset flies a quarter of each coarse stage's missions so; its last stage
learns on its own).

The last stage (:func:`last_stage`) fine-tunes its seed, with a quarter of its missions
started on a landing spot with a random battery and a quarter flown first by a shortest
route to a landing spot drawn at random, at two gradient steps per env step, from a replay
that holds whole missions (:data:`LAST_STAGE`): a seed that flies the right spot usually
gets there a few steps late, and a mission started on the spot shows what arriving with
more battery is worth; one that rests at another spot never flies the routes to the right
one. When it stalls (``stall_episodes`` missions without a better greedy mission) it
escapes the seed's plan with more exploration and a faster rate (:data:`ESCAPE`): a coarse
grid cannot see where a landing spot between its points is, and the plateau its seed
reaches on the fine grid is one that fine-tuning does not leave (``docs/training.md``). A
resumed run starts the stall count afresh.
"""

from __future__ import annotations

import copy
import dataclasses

from uav_ls_rl import dqn
from uav_ls_rl.coarse import CoarseMissionModel, coarse_scenario, spot_offset
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.planner import optimal_mission, solve

__all__ = ["coarse_grids", "coarse_model", "coarse_scenario", "coarse_stages", "escape_config",
           "last_stage", "last_stage_config", "seeded_config", "train"]

#: The coarsest grid of a curriculum (points per axis): the paper's grid.
COARSEST_GRID = 11
#: A coarse stage ends when its greedy mission collects this fraction of its optimum ...
STAGE_RATIO = 0.99
#: ... or after this share of the run's time limit.
STAGE_TIME_SHARE = 0.3
#: A stage starts again from its starting weights after this many missions below
#: STAGE_RATIO: on the coarsest grid, from fresh weights ...
ATTEMPT_EPISODES = 2500
#: ... and on a grid seeded by a coarser one (those that get there need a few hundred) ...
SEEDED_ATTEMPT_EPISODES = 1200
#: ... at most this many attempts in all.
ATTEMPTS = 6
#: What a stage seeded by a coarser one changes: its Q-values are nearly right, so it
#: starts at low epsilon, starts most missions where the real one starts, checks its
#: greedy mission often (each check can keep better weights) and learns ten times slower:
#: an Adam update moves each weight by a good fraction of the learning rate whatever the
#: size of its gradient, and at 1e-3 that undoes the seed's route within a few dozen
#: missions.
SEEDED = {"eps_start": 0.1, "exploring_starts": 0.25, "eval_every_episodes": 25,
          "learning_rate": 1e-4}
#: What the last stage changes beyond SEEDED. A quarter of its missions start on a landing
#: spot with a random battery: its seed usually rests at the right spot but gets there a
#: few steps late, and the value of arriving earlier is the spot's value with more battery,
#: which missions from the start, all arriving with the current route's battery, barely
#: show. A third of the missions from the start (a quarter of all) first fly a shortest
#: route to a landing spot drawn at random: a stage whose greedy mission rests at one spot
#: never flies the routes to the others, and can settle at a spot that collects less (a
#: hold-out layout sat at 93.5 % for 2,000 missions). Two gradient steps per batched env
#: step (not four): a mission costs about two thirds of the CPU, for about a fifth more
#: missions. The first update waits for 25,000 transitions, a batch of whole 41 x 41
#: missions (the stage's buffer starts empty): from the 2,000 of each mission's first few
#: dozen steps, Adam's first steps undid a seed that rested at the right spot (87 % of the
#: optimum down to 7 % in 25 missions). docs/experiments.md has the ablation.
LAST_STAGE = {"exploring_starts": 0.25, "spot_starts": 1.0, "route_share": 1 / 3,
              "gradient_steps": 2, "learning_starts": 25_000}
#: The finest grid whose seeded stages learn at SEEDED's learning rate (see seeded_config).
FINE_TUNE_GRID = 41
#: A stalled last stage (``DqnConfig.stall_episodes`` missions without a better greedy
#: mission by STALL_GAIN) escapes its seed's plan with this configuration: epsilon back up
#: and decaying within the next stall window, three quarters of the missions from random
#: feasible states, and three times the fine-tuning rate, so that the seed's Q-values can
#: be unlearned where they are wrong; the best weights so far stay kept.
ESCAPE = {"eps_start": 0.3, "eps_decay_episodes": 150.0, "exploring_starts": 0.75,
          "eval_every_episodes": 25, "learning_rate": 3e-4}
#: A greedy mission must beat the best so far by this fraction of the optimum to count.
STALL_GAIN = 0.002
#: At most this many escapes in one last stage.
ESCAPES = 4


def train(model: MissionModel, cfg, state, *, optimal_data: float, episodes=None,
          time_limit_s=None, stop_ratio=None, progress=None, between_steps=None) -> str:
    """Train ``cfg`` on ``model``: the curriculum's coarse stages first, then the grid itself.

    The driver of a training run; :func:`uav_ls_rl.dqn.train` is one grid's loop, with
    the budgets and callbacks it documents. With ``cfg.curriculum`` the coarse stages
    (:func:`coarse_stages`) run first, then the asked grid's first greedy check flies their
    seed before any training, and the loop fine-tunes it. During a coarse stage
    ``progress`` is called as ``progress(stage_state, epsilon, ratio, stage=grid)``, with
    the stage's own counters and its ratio to that grid's optimum.
    """
    if cfg.curriculum:
        cfg, time_limit_s, stopped = coarse_stages(
            model, cfg, state, time_limit_s=time_limit_s, episodes=episodes,
            progress=progress, between_steps=between_steps)
        if stopped is not None:
            return stopped
        if not dqn.checked_now(state):
            ratio = dqn.greedy_check(model, cfg, state, optimal_data, state.wall_s)  # the seed
            if stop_ratio is not None and ratio >= stop_ratio:
                return "ratio"
        return last_stage(model, cfg, state, optimal_data=optimal_data, episodes=episodes,
                          time_limit_s=time_limit_s, stop_ratio=stop_ratio,
                          progress=progress, between_steps=between_steps)
    return dqn.train(model, cfg, state, optimal_data=optimal_data, episodes=episodes,
                     time_limit_s=time_limit_s, stop_ratio=stop_ratio, progress=progress,
                     between_steps=between_steps)


def last_stage(model: MissionModel, cfg, state, *, optimal_data: float, episodes=None,
               time_limit_s=None, stop_ratio=None, progress=None, between_steps=None) -> str:
    """Fine-tune the seeded grid; escape the seed's plan each time the stage stalls.

    The seeded configuration ``cfg`` learns slowly so as not to undo a good seed, and
    therefore cannot leave a seed whose plan is in the wrong basin (another spot, a short
    rest, a detour that the coarse grid could not see). When ``cfg.stall_episodes``
    missions pass without a greedy mission better by :data:`STALL_GAIN` of the optimum,
    the stage goes on with :func:`escape_config` (at most :data:`ESCAPES` times; each
    escape starts epsilon again and has its own ``stall_episodes`` window): each
    escape is a row ``(grid, missions, env steps, seconds, best ratio)`` of the stalled
    part in ``state.stages``. With ``cfg.last_plan_share`` that share of its missions is
    flown by ``model``'s optimal plan (:func:`uav_ls_rl.planner.solve`).
    """
    stage_cfg = cfg
    plan = solve(model) if cfg.last_plan_share > 0 else None
    for escape in range(ESCAPES + 1):
        start = (state.episodes, state.env_steps, state.wall_s)
        watch = _stall_watch(state, cfg.stall_episodes if escape < ESCAPES else 0,
                             between_steps)
        reason = dqn.train(model, stage_cfg, state, optimal_data=optimal_data,
                           episodes=episodes, time_limit_s=time_limit_s,
                           stop_ratio=stop_ratio, progress=progress, between_steps=watch,
                           plan=plan, plan_share=cfg.last_plan_share)
        if time_limit_s is not None:
            time_limit_s = max(time_limit_s - (state.wall_s - start[2]), 0.0)
        if reason != "stalled":
            return reason
        state.stages.append((model.n, state.episodes - start[0], state.env_steps - start[1],
                             round(state.wall_s - start[2], 3), state.best_ratio))
        stage_cfg = escape_config(cfg, model.n)
        state.stage_start_episode = state.episodes
        for group in state.optimizer.param_groups:
            group["lr"] = stage_cfg.learning_rate
    return reason


def last_stage_config(cfg, grid: int):
    """The configuration of the asked ``grid``: :func:`seeded_config` and :data:`LAST_STAGE`.

    The run's own ``learning_starts`` stands where it is the later, and the buffer's size
    bounds it (a buffer that never holds that many would never learn).
    """
    starts = min(max(cfg.learning_starts, LAST_STAGE["learning_starts"]), cfg.buffer_size)
    changes = dict(LAST_STAGE, learning_starts=starts)
    return dataclasses.replace(seeded_config(cfg, grid), **changes)


def escape_config(cfg, grid: int):
    """The configuration of a stalled last stage: :data:`ESCAPE` on the seeded one.

    Its learning rate shrinks with the cell beyond :data:`FINE_TUNE_GRID` points as
    :func:`seeded_config` shrinks the seeded one.
    """
    changes = dict(ESCAPE)
    changes["learning_rate"] *= min(1.0, (FINE_TUNE_GRID - 1) / (grid - 1))
    return dataclasses.replace(seeded_config(cfg, grid), **changes)


def _stall_watch(state, stall_episodes: int, between_steps):
    """``between_steps`` that also stops the loop with ``"stalled"`` (0: never stalls)."""
    seen = {"rows": len(state.greedy), "best": state.best_score, "since": state.episodes}

    def watch(st):
        if between_steps is not None:
            stop = between_steps(st)
            if stop is not None:
                return stop
        for row in st.greedy[seen["rows"]:]:
            score = row[4] if row[5] else -1.0
            if score >= seen["best"] + STALL_GAIN:
                seen["best"], seen["since"] = score, row[0]
        seen["rows"] = len(st.greedy)
        if stall_episodes and st.episodes - seen["since"] >= stall_episodes:
            return "stalled"
        return None
    return watch


def coarse_grids(grid: int, coarsest: int = COARSEST_GRID) -> list[int]:
    """The coarser grids of a ``grid``-point grid's curriculum, coarsest first.

    Each divides the cells of the next by their smallest prime factor while the grid keeps
    at least ``coarsest`` points per axis (41: [11, 21]; 81: [11, 21, 41]; 11: none).
    """
    grids: list[int] = []
    cells = grid - 1
    while True:
        factor = next((p for p in range(2, cells + 1) if cells % p == 0), None)
        if factor is None or cells // factor + 1 < coarsest:
            return grids
        cells //= factor
        grids.insert(0, cells + 1)


def coarse_model(scenario, grid: int, true_spots: bool = False,
                 shift: bool = False) -> MissionModel:
    """The ``grid``-point stage of ``scenario``: its spots on a shifted grid, true or snapped.

    ``shift`` (the ``coarse_shift`` of the configuration): the grid's origin moves so that
    the landing spots are its points (:func:`uav_ls_rl.coarse.spot_offset`). ``true_spots``
    (``coarse_true_spots``): the coarse point nearest each spot that is not a point stands
    for the spot, with its rates and input. Either builds a
    :class:`uav_ls_rl.coarse.CoarseMissionModel`; with neither, every position is snapped
    to the plain coarse grid (:func:`uav_ls_rl.coarse.coarse_scenario`).
    """
    if not (true_spots or shift):
        return MissionModel(coarse_scenario(scenario, grid))
    offset = spot_offset(scenario, grid) if shift else (0.0, 0.0)
    return CoarseMissionModel(scenario, grid, offset, true_spots=true_spots)


def seeded_config(cfg, grid: int):
    """The configuration of a ``grid``-point stage that starts from a coarser one's weights.

    Beyond :data:`FINE_TUNE_GRID` points per axis the learning rate shrinks with the cell:
    the Q-values of neighbouring moves differ by a step's data, which is 1/k of a coarse
    step's on a grid k times finer, and the steps must stay below those differences.
    """
    changes = dict(SEEDED)
    changes["learning_rate"] *= min(1.0, (FINE_TUNE_GRID - 1) / (grid - 1))
    return dataclasses.replace(cfg, curriculum=False, **changes)


def coarse_stages(model: MissionModel, cfg, state, *, time_limit_s=None, episodes=None,
                  progress=None, between_steps=None):
    """Train the coarse stages of ``model``'s curriculum and seed ``state`` with the result.

    Returns ``(cfg, time_limit_s, stopped)``: the configuration (:func:`last_stage_config`)
    and time left for the fine stage, and a reason to stop (``stopped``, from
    ``between_steps``) or None. A state that has its stages already (a resumed run) only
    gets that configuration back. With ``cfg.coarse_fine_attempts`` = k > 0 the last coarse
    grid trains (even from a seed that already flies it well) until k candidates reach
    :data:`STAGE_RATIO`, its seed counting as one, and the candidate that flies ``model``
    best seeds it (:class:`_FinePick`).
    """
    if state.stages:
        return last_stage_config(cfg, model.n), time_limit_s, None
    weights = None
    wall_start = state.wall_s
    grids = coarse_grids(model.n)
    for grid in grids:
        stage_cfg = (dataclasses.replace(cfg, curriculum=False) if weights is None
                     else seeded_config(cfg, grid))
        try:
            coarse = coarse_model(model.scenario, grid, cfg.coarse_true_spots,
                                  cfg.coarse_shift)
            optimal, plan = optimal_mission(coarse)
        except UserError:   # snapping made the coarse mission infeasible: skip the grid
            continue
        picks = cfg.coarse_fine_attempts if grid == grids[-1] else 0
        pick = _FinePick(model, cfg, state.q_network) if picks else None
        if weights is not None:   # the seed may fly this grid well already
            seed = dqn.greedy_mission(coarse, state.q_network, cfg.encoding, cfg.shield)
            ratio = seed.ratio_to(optimal.collected_data)
            if pick is not None:
                pick.offer(weights, ratio >= STAGE_RATIO)
            if ratio >= STAGE_RATIO and pick is None:
                state.stages.append((grid, 0, 0, 0.0, ratio))
                continue
        stage_wall = state.wall_s
        best = reason = None
        attempt_episodes = ATTEMPT_EPISODES if weights is None else SEEDED_ATTEMPT_EPISODES
        for _ in range(ATTEMPTS):
            if pick is not None and pick.reached >= picks:
                break
            budget = attempt_episodes if episodes is None else min(attempt_episodes,
                                                                   episodes - state.episodes)
            limit = None
            if time_limit_s is not None:
                limit = min(time_limit_s - (state.wall_s - wall_start),
                            STAGE_TIME_SHARE * time_limit_s - (state.wall_s - stage_wall))
            if budget < 1 or (limit is not None and limit <= 0):
                break
            sub = dqn.new_state(coarse, stage_cfg, int(state.rng.integers(2 ** 31)))
            if weights is not None:
                sub.q_network.load_state_dict(weights)
                sub.target_network.load_state_dict(weights)
            reason = dqn.train(coarse, stage_cfg, sub, optimal_data=optimal.collected_data,
                               episodes=budget, time_limit_s=limit,
                               stop_ratio=STAGE_RATIO, between_steps=(
                                   None if between_steps is None
                                   else lambda _sub: between_steps(state)),
                               progress=_stage_progress(progress, grid),
                               plan=plan if cfg.coarse_plan_share > 0 else None,
                               plan_share=cfg.coarse_plan_share)
            _count_stage(state, grid, sub)
            if best is None or sub.best_score > best.best_score:
                best = sub
            if pick is not None:
                pick.offer(sub.best_state, reason == "ratio")
                if reason == "ratio":
                    continue
            if reason != "episodes":
                break
        if pick is not None and best is None and weights is not None:   # the seed was enough
            state.stages.append((grid, 0, 0, 0.0, ratio))
        if pick is not None and pick.weights is not None:
            weights = pick.weights
        elif best is None:
            break
        else:
            weights = best.best_state
        state.q_network.load_state_dict(weights)
        state.target_network.load_state_dict(weights)
        if reason is not None and reason not in ("ratio", "time", "episodes"):
            return cfg, time_limit_s, reason
    if weights is None:
        return dataclasses.replace(cfg, curriculum=False), time_limit_s, None
    if time_limit_s is not None:
        time_limit_s = max(time_limit_s - (state.wall_s - wall_start), 0.0)
    seeded = last_stage_config(cfg, model.n)
    for group in state.optimizer.param_groups:
        group["lr"] = seeded.learning_rate
    return seeded, time_limit_s, None


class _FinePick:
    """The candidate seeds of the last coarse grid, each flown once on the asked grid.

    Every candidate (the seed the stage started from, the best weights of each attempt) is
    flown greedily on the fine ``model`` (expected rates, under the configuration's
    shield); the one that collects the most there seeds the last stage. ``reached``
    counts the candidates that reached the coarse grid's optimum.
    """

    def __init__(self, model: MissionModel, cfg, network):
        self.model, self.cfg = model, cfg
        self.network = copy.deepcopy(network)   # a scratch network of the same shape
        self.weights, self.score, self.reached = None, float("-inf"), 0

    def offer(self, weights, reached: bool) -> None:
        """Fly ``weights`` on the fine grid; keep them if they fly it best so far."""
        if weights is None:   # an attempt stopped before its first greedy check
            return
        self.network.load_state_dict(weights)
        flown = dqn.greedy_mission(self.model, self.network, self.cfg.encoding,
                                   self.cfg.shield)
        score = flown.collected_data if flown.returned else -1.0
        self.reached += int(reached)
        if score > self.score:
            self.weights, self.score = copy.deepcopy(weights), score


def _stage_progress(progress, grid: int):
    """The run's progress callback, told which coarse stage it reports on."""
    if progress is None:
        return None
    return lambda sub, epsilon, ratio: progress(sub, epsilon, ratio, stage=grid)


def _count_stage(state, grid: int, sub) -> None:
    """Add a finished stage (or attempt) ``sub`` to the run's counters and stage rows."""
    state.episodes += sub.episodes
    state.stage_start_episode = state.episodes
    state.env_steps += sub.env_steps
    state.wall_s += sub.wall_s
    state.stages.append((grid, sub.episodes, sub.env_steps, round(sub.wall_s, 3),
                         sub.best_ratio))
