# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of one policy decision in process (not a test): ``QPolicy.act`` latency.

This is what ``policy_node`` spends per ``/uav/state`` before publishing the command
(encoding, the Q-network forward pass, the shield). Shipped weights of the scenario, one
decision per battery level along a fixed grid point.

Run: ``python bench/bench_policy.py [--scenario paper_fig3_snr10] [--decisions 2000]``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import torch


def main(argv: list[str] | None = None) -> int:
    """Time single decisions and print p50 / p99 / max as a Markdown table."""
    from uav_ls_rl.policy import QPolicy
    from uav_ls_rl.scenario import load_scenario

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig3_snr10")
    parser.add_argument("--decisions", type=int, default=2000)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    policy = QPolicy.load(None, load_scenario(args.scenario))
    point = policy.model.start
    levels = policy.model.energy.last_spent + 1
    policy.act(point, 0)                       # first call pays for lazy initialisation
    times = np.empty(args.decisions)
    for i in range(args.decisions):
        start = time.perf_counter()
        policy.act(point, i % levels)
        times[i] = time.perf_counter() - start
    ms = 1e3 * times
    print(f"| QPolicy.act, {args.scenario} | p50 (ms) | p99 (ms) | max (ms) |")
    print("|---|---|---|---|")
    print(f"| {args.decisions} decisions | {np.median(ms):.3f} | {np.percentile(ms, 99):.3f} "
          f"| {ms.max():.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
