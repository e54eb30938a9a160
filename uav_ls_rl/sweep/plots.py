# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Figures of a sweep: ratio to the optimum per method, CDF of time to 99%, ratio vs grid."""

from __future__ import annotations

import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uav_ls_rl.plots import _save  # noqa: E402

PLOTS = ("ratio_by_method.png", "time_to_99_cdf.png", "ratio_vs_grid.png")


def _finish(fig, ax, path, xlabel: str, ylabel: str, title: str, legend: bool) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def _ok(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if r["status"] == "ok" and r["ratio"] is not None]


def plot_ratio_by_method(rows: list[dict[str, Any]], path: str | os.PathLike) -> None:
    """One box per method of the ratio collected / optimum (a failed mission scores 0)."""
    by_method: dict[str, list[float]] = defaultdict(list)
    for row in _ok(rows):
        by_method[row["method"]].append(100 * row["ratio"])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    labels = sorted(by_method)
    if labels:
        ax.boxplot([by_method[m] for m in labels], showmeans=True)
        ax.set_xticks(range(1, len(labels) + 1), [
            f"{m}\nn={len(by_method[m])}, median {np.median(by_method[m]):.1f}%"
            for m in labels])
        for i, label in enumerate(labels, start=1):   # every run as a dot beside its box
            values = by_method[label]
            jitter = np.linspace(-0.15, 0.15, len(values)) if len(values) > 1 else [0.0]
            ax.scatter(i + 0.3 + np.asarray(jitter), values, s=8, alpha=0.5)
    ax.set_ylabel("collected data, % of the optimum")
    ax.set_title("Ratio to the exact optimum per method")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def plot_time_to_99_cdf(rows: list[dict[str, Any]], path: str | os.PathLike) -> None:
    """Share of runs whose greedy mission reached 99% of the optimum within t seconds."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        if row["method_name"] == "train":
            groups[row["method"]].append(row)
    for label in sorted(groups):
        group = groups[label]
        times = np.sort([r["time_to_99_s"] for r in group if r["time_to_99_s"] is not None])
        if len(times):
            share = np.arange(1, len(times) + 1) / len(group)
            ax.step(np.concatenate([[0.0], times]), np.concatenate([[0.0], share]),
                    where="post", label=f"{label}: {len(times)}/{len(group)} reached 99%")
        else:
            ax.plot([], [], label=f"{label}: 0/{len(group)} reached 99%")
    ax.set_ylim(0, 1.02)
    _finish(fig, ax, path, "wall-clock seconds of training",
            "share of runs at >= 99% of the optimum",
            "Time to 99% of the optimum (CDF over runs; never reached stays below 1)",
            legend=bool(groups))


def plot_ratio_vs_grid(rows: list[dict[str, Any]], path: str | os.PathLike) -> None:
    """Ratio to the optimum against grid points per axis, one marker series per method."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    by_method: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in _ok(rows):
        if row["method_name"] != "optimal":
            by_method[row["method"]].append(row)
    methods = sorted(by_method)
    for k, label in enumerate(methods):
        group = by_method[label]
        offset = (k - (len(methods) - 1) / 2) * 0.3
        grids = np.array([r["grid_points"] for r in group], dtype=float)
        ratios = np.array([100 * r["ratio"] for r in group])
        ax.scatter(grids + offset, ratios, s=12, alpha=0.6, label=label)
        for grid in np.unique(grids):
            ax.plot(grid + offset, np.median(ratios[grids == grid]), "k_", markersize=14)
    _finish(fig, ax, path, "grid points per axis", "collected data, % of the optimum",
            "Ratio to the optimum against grid size (bars: medians)", legend=bool(methods))


def plot_sweep(rows: list[dict[str, Any]], out: str | os.PathLike) -> list[Path]:
    """All three figures into ``out``; returns their paths."""
    out = Path(out)
    paths = [out / name for name in PLOTS]
    for draw, path in zip((plot_ratio_by_method, plot_time_to_99_cdf, plot_ratio_vs_grid),
                          paths):
        draw(rows, path)
    return paths
