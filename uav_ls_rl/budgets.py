# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""When a training loop stops: the budgets and stop requests both trainers check each step."""

from __future__ import annotations

import time
from typing import Any, Callable


def stop_reason(state: Any, elapsed_s: float, episodes: int | None,
                time_limit_s: float | None,
                between_steps: Callable[[Any], str | None] | None) -> str | None:
    """Why training stops before this step, or None to go on.

    ``"episodes"`` once ``state.episodes`` (counted over resumes) reaches ``episodes``,
    ``"time"`` once this call's ``elapsed_s`` reaches ``time_limit_s``, else what
    ``between_steps(state)`` returns (periodic checkpoints, stop requests: a reason stops).
    """
    if episodes is not None and state.episodes >= episodes:
        return "episodes"
    if time_limit_s is not None and elapsed_s >= time_limit_s:
        return "time"
    if between_steps is not None:
        return between_steps(state)
    return None


def checkpointing(stops: Any, period_s: float, save: Callable[[Any], None]
                  ) -> Callable[[Any], str | None]:
    """The ``between_steps`` of a ``train`` command: a stop request, else periodic checkpoints.

    Returns the reason of a stop request (``stops.reason``: Ctrl-C, SIGTERM) to stop
    training with it; otherwise calls ``save(state)`` once ``period_s`` have passed since
    the last checkpoint (or the start).
    """
    last = time.monotonic()

    def between_steps(state: Any) -> str | None:
        nonlocal last
        if stops.reason is not None:
            return stops.reason
        if time.monotonic() - last >= period_s:
            save(state)
            last = time.monotonic()
        return None
    return between_steps
