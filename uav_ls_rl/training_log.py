# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What a training run records: TensorBoard scalars as it goes, CSV tables at the end.

The scalars come from the rows :func:`uav_ls_rl.dqn.train` appends to ``TrainState``
(``metrics`` per finished mission, ``greedy`` per greedy check), so the event files and
``metrics.csv`` / ``greedy.csv`` hold the same numbers. The x axis is the number of
environment steps (CleanRL's ``global_step``).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Iterable, Sequence

from uav_ls_rl.files import atomic_path

#: TensorBoard tags, by the metrics or greedy column they come from.
EPISODE_TAGS = {"collected_data": "episode/collected_data", "steps": "episode/steps",
                "epsilon": "train/epsilon", "loss": "train/loss"}
GREEDY_TAGS = {"ratio": "greedy/ratio", "collected_data": "greedy/collected_data"}
SPEED_TAG = "train/env_steps_per_s"


def write_csv(path: str | os.PathLike, columns: Sequence[str], rows: Iterable[Sequence]) -> None:
    """Write a table atomically with the :mod:`csv` module (header row first)."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            writer.writerows(rows)


class TensorBoardLog:
    """Scalars of one run in ``folder`` (``events.out.tfevents.*``), written incrementally.

    :meth:`update` writes the rows added to the state since the last call; a resumed run
    starts after the rows it restored, so the event files of all its parts line up.
    """

    def __init__(self, folder: str | os.PathLike, metric_columns: Sequence[str],
                 greedy_columns: Sequence[str], state) -> None:
        """Open a writer; rows already in ``state`` (a resumed run) are not written again."""
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=str(Path(folder)))
        self.metric_col = {name: i for i, name in enumerate(metric_columns)}
        self.greedy_col = {name: i for i, name in enumerate(greedy_columns)}
        self.metrics_done = len(state.metrics)
        self.greedy_done = len(state.greedy)
        self.last_speed = (int(state.env_steps), float(state.wall_s))

    def update(self, state) -> None:
        """Write the rows ``state`` gained since the previous call, then flush."""
        m = self.metric_col
        for row in state.metrics[self.metrics_done:]:
            step = int(row[m["env_steps"]])
            for column, tag in EPISODE_TAGS.items():
                value = float(row[m[column]])
                if math.isfinite(value):          # no loss before the first update
                    self.writer.add_scalar(tag, value, step)
        self.metrics_done = len(state.metrics)
        g = self.greedy_col
        for row in state.greedy[self.greedy_done:]:
            step, wall = int(row[g["env_steps"]]), float(row[g["wall_s"]])
            for column, tag in GREEDY_TAGS.items():
                self.writer.add_scalar(tag, float(row[g[column]]), step)
            if wall > self.last_speed[1]:
                speed = (step - self.last_speed[0]) / (wall - self.last_speed[1])
                self.writer.add_scalar(SPEED_TAG, speed, step)
            self.last_speed = (step, wall)
        self.greedy_done = len(state.greedy)
        self.writer.flush()

    def close(self, state) -> None:
        """Write what is left and close the event file."""
        self.update(state)
        self.writer.close()
