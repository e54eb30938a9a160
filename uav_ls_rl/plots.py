# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Figures: the paper's mission view (Fig. 3/4) and learning curves (Fig. 5), as PNGs."""

from __future__ import annotations

import collections
import os
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from uav_ls_rl.files import atomic_write  # noqa: E402
from uav_ls_rl.mission import MissionModel, MissionResult  # noqa: E402


def _save(fig, path: str | os.PathLike) -> None:
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=130, format="png"))
    plt.close(fig)


def _draw_world(ax, fig, model: MissionModel, rate_label: str) -> float:
    """Background rate map, shadowed points, obstacles, users and landing spots; the half cell."""
    scenario = model.scenario
    n, cell = model.n, scenario.cell_m
    half = cell / 2
    rate = model.rates.expected_sum_rate.reshape(n, n)
    image = ax.imshow(rate, origin="lower", cmap="viridis", alpha=0.85,
                      extent=(-half, scenario.size_m + half, -half, scenario.size_m + half))
    fig.colorbar(image, ax=ax, label=rate_label)
    shadow = model.rates.blocked.any(axis=1)
    if shadow.any():
        for x, y in model.points_m[shadow]:
            ax.add_patch(Rectangle((x - half, y - half), cell, cell, fill=False, hatch="///",
                                   edgecolor="white", linewidth=0, alpha=0.6))
        ax.plot([], [], linestyle="none", marker="s", markerfacecolor="none",
                markeredgecolor="white", label="shadowed (NLOS to >= 1 user)")
    for box in scenario.obstacles:
        ax.add_patch(Rectangle((box.x_m[0], box.y_m[0]), box.x_m[1] - box.x_m[0],
                               box.y_m[1] - box.y_m[0], facecolor="0.25", edgecolor="black",
                               zorder=3))
        ax.text(np.mean(box.x_m), np.mean(box.y_m), f"{box.height_m:g} m", color="white",
                ha="center", va="center", fontsize=7, zorder=4)
    if scenario.obstacles:
        ax.plot([], [], marker="s", linestyle="none", color="0.25", label="obstacle")
    users = np.asarray(scenario.users_m).reshape(-1, 2)
    ax.scatter(users[:, 0], users[:, 1], marker="^", s=70, color="red", edgecolor="black",
               zorder=5, label="users")
    if scenario.landing_spots_m:
        spots = np.asarray(scenario.landing_spots_m)
        ax.scatter(spots[:, 0], spots[:, 1], marker="s", s=160, facecolor="none",
                   edgecolor="lime", linewidth=2.2, zorder=5, label="landing spots")
    return half


def _draw_path(ax, result: MissionResult, color: str, label: str, rest_color: str,
               label_row: int = 0) -> None:
    """Draw a mission's path with arrows, its landed rests (with their length) and hovers.

    ``label_row`` stacks the rest labels of several UAVs that rest on one spot.
    """
    path_xy = np.asarray(result.trajectory)
    ax.plot(path_xy[:, 0], path_xy[:, 1], color=color, linewidth=2.0, zorder=4, label=label)
    moves = np.flatnonzero(np.any(path_xy[1:] != path_xy[:-1], axis=1))
    for i in moves:
        ax.annotate("", xy=path_xy[i + 1], xytext=path_xy[i], zorder=4,
                    arrowprops=dict(arrowstyle="->", color=color, lw=1.6))
    rests = collections.Counter(tuple(result.trajectory[i + 1])
                                for i, landed in enumerate(result.landed) if landed)
    hovers = collections.Counter(tuple(result.trajectory[i + 1])
                                 for i, a in enumerate(result.actions)
                                 if a == 0 and not result.landed[i])
    for (x, y), count in rests.items():
        ax.scatter(x, y, s=420, facecolor="none", edgecolor=rest_color, linewidth=3, zorder=7)
        ax.annotate(f"landed {count} steps", (x, y), xytext=(12, 12 + 18 * label_row),
                    textcoords="offset points", color="black", fontsize=9, zorder=8,
                    bbox=dict(boxstyle="round", fc=rest_color, alpha=0.9))
    for (x, y), count in hovers.items():
        ax.annotate(f"hover {count}", (x, y), xytext=(10, -16), textcoords="offset points",
                    color="white", fontsize=8, zorder=8)


def _finish(ax, fig, scenario, half: float, title: str, path, columns: int = 4) -> None:
    ax.set_xlim(-half, scenario.size_m + half)
    ax.set_ylim(-half, scenario.size_m + half)
    ax.set_xlabel("x [m] (east)")
    ax.set_ylabel("y [m] (north)")
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=columns, fontsize=7,
              facecolor="0.7", framealpha=0.9)
    fig.tight_layout()
    _save(fig, path)


def plot_mission(model: MissionModel, result: MissionResult | None,
                 path: str | os.PathLike, title: str = "") -> None:
    """Users, landing spots, obstacles and shadow, start/final, and the mission flown.

    The background is the expected sum rate at each grid point; points from which at least
    one user is shadowed by an obstacle are hatched; landed rests are marked with their
    length in steps.
    """
    scenario = model.scenario
    fig, ax = plt.subplots(figsize=(7.4, 7.4))
    half = _draw_world(ax, fig, model, "expected sum rate at the UAV [bit/s/Hz]")
    ax.scatter(*scenario.start_m, marker="o", s=120, color="deepskyblue", edgecolor="black",
               zorder=6, label="start")
    ax.scatter(*scenario.final_m, marker="*", s=260, color="gold", edgecolor="black",
               zorder=6, label="final")
    if result is not None and result.trajectory:
        _draw_path(ax, result, "white", "trajectory", "orange")
        ax.scatter([], [], s=120, facecolor="none", edgecolor="orange", linewidth=2.5,
                   label="landed")
        status = "returned" if result.returned else "did NOT return"
        title = (f"{title}\n{result.collected_data:.1f} bit/Hz, {result.steps} steps, "
                 f"{result.landed_steps} landed, {status}")
    _finish(ax, fig, scenario, half, title, path)


#: One colour per UAV of a fleet, in order.
FLEET_COLOURS = ("white", "orange", "magenta", "cyan", "yellow", "lightcoral", "lime", "pink")


def plot_fleet_mission(models: Sequence[MissionModel], result, path: str | os.PathLike,
                       title: str = "") -> None:
    """Draw a fleet mission: every UAV's path, start, final point and rests in its colour.

    ``models`` are the UAVs' own models (:attr:`uav_ls_rl.fleet.FleetModel.models`) and
    ``result`` a :class:`uav_ls_rl.fleet.FleetMissionResult`; the background is the first
    UAV's expected sum rate.
    """
    fig, ax = plt.subplots(figsize=(7.4, 7.4))
    half = _draw_world(ax, fig, models[0], "expected sum rate at uavs[0] [bit/s/Hz]")
    for u, (model, uav) in enumerate(zip(models, result.uavs)):
        colour = FLEET_COLOURS[u % len(FLEET_COLOURS)]
        ax.scatter(*model.scenario.start_m, marker="o", s=120, color=colour, edgecolor="black",
                   zorder=6)
        ax.scatter(*model.scenario.final_m, marker="*", s=260, color=colour, edgecolor="black",
                   zorder=6)
        _draw_path(ax, uav, colour, f"uavs[{u}]: {uav.collected_data:.0f} bit/Hz, "
                                    f"{uav.landed_steps} landed", colour, label_row=u)
    ax.scatter([], [], marker="o", color="0.5", edgecolor="black", label="start")
    ax.scatter([], [], marker="*", s=160, color="0.5", edgecolor="black", label="final")
    status = "every UAV returned" if result.returned else "NOT every UAV returned"
    title = (f"{title}\n{result.collected_data:.1f} bit/Hz, {result.steps} steps, {status}")
    _finish(ax, fig, models[0].scenario, half, title, path, columns=3)


def plot_learning_curve(episodes: Sequence[float], collected: Sequence[float],
                        optimal: float, path: str | os.PathLike, title: str = "",
                        greedy_episodes: Sequence[float] = (),
                        greedy_collected: Sequence[float] = ()) -> None:
    """Draw collected data per training episode against the optimum (the paper's Fig. 5)."""
    fig, ax = plt.subplots(figsize=(7.4, 4.2))
    episodes = np.asarray(episodes, dtype=float)
    collected = np.asarray(collected, dtype=float)
    if len(collected):
        ax.plot(episodes, collected, color="tab:blue", alpha=0.25, linewidth=0.6,
                label="training episodes (exploring)")
        window = max(1, len(collected) // 50)
        smooth = np.convolve(collected, np.ones(window) / window, mode="valid")
        ax.plot(episodes[window - 1:], smooth, color="tab:blue", linewidth=1.8,
                label=f"moving average ({window})")
    if len(greedy_collected):
        ax.plot(greedy_episodes, greedy_collected, color="tab:green", marker="o", markersize=3,
                linewidth=1.5, label="greedy policy, expected rates")
    ax.axhline(optimal, color="black", linestyle="--", label="optimal (DP)")
    ax.set_xlabel("episode")
    ax.set_ylabel("collected data [bit/Hz]")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def plot_adaptation(curves: dict[str, Sequence[float]], nominal_ratio: float,
                    path: str | os.PathLike, title: str = "") -> None:
    """Share of the true optimum per mission while adapting, against the nominal plan's."""
    fig, ax = plt.subplots(figsize=(7.4, 4.2))
    for label, ratios in curves.items():
        ratios = np.asarray(ratios, dtype=float)
        ax.plot(np.arange(1, len(ratios) + 1), ratios, marker="o", markersize=3,
                linewidth=1.5, label=label)
    ax.axhline(1.0, color="black", linestyle="--", label="optimum of the true world (DP)")
    ax.axhline(nominal_ratio, color="tab:red", linestyle=":",
               label=f"nominal plan in the true world ({100 * nominal_ratio:.0f}%)")
    ax.set_xlabel("mission")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("share of the true optimum")
    ax.set_ylim(0.0, 1.05)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
