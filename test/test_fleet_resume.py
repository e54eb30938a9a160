# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A fleet run stopped at a checkpoint and resumed is the run that was never stopped.

Under an episode budget, ``train --episodes 60`` then ``train --resume --episodes 120``
ends in the state of ``train --episodes 120``: the same networks, optimizer, replay,
generators, counters and mission rows, because the checkpoint holds the missions in
flight too (the fleets' points and batteries, their fading generator, the pending n-step
returns). Only the wall-clock columns differ, and where the first part did not end on a
greedy check of the uninterrupted run's schedule, the resumed run has that one more
(and may keep other best weights).
"""

from __future__ import annotations

import torch
import yaml
from test_fleet_learn import CROSSING

from uav_ls_rl.cli import main

#: A run small enough for a loaded machine that still learns before it is stopped.
SETTINGS = ["--seed", "3", "--no-progress", "--set", "num_envs=8", "--set",
            "learning_starts=100", "--set", "eval_every_episodes=20", "--set",
            "hidden=[32, 32]"]
#: The metric and greedy rows' wall-clock column.
WALL = 2


def _checkpoint(folder) -> dict:
    return torch.load(folder / "checkpoint.pt", weights_only=True)


def _without_wall(rows) -> list:
    return [tuple(row[:WALL]) + tuple(row[WALL + 1:]) for row in rows]


def _same(a, b) -> bool:
    """Equal checkpoint values: tensors by content, nested containers field by field."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape \
            and bool(torch.equal(torch.nan_to_num(a), torch.nan_to_num(b)))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(
            _same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(
            _same(x, y) for x, y in zip(a, b))
    return str(a) == str(b)    # str: nan losses in the rows


def test_a_resumed_fleet_run_ends_as_the_uninterrupted_run(tmp_path, capsys):
    """60 missions, then resumed to 120: the state of 120 missions in one go."""
    scenario = tmp_path / "crossing.yaml"
    scenario.write_text(yaml.safe_dump(CROSSING))
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    common = ["--scenario", str(scenario), *SETTINGS]
    assert main(["train", *common, "--out", str(straight), "--episodes", "120"]) == 0
    assert main(["train", *common, "--out", str(stopped), "--episodes", "60"]) == 0
    first = _checkpoint(stopped)["state"]
    assert 60 <= first["episodes"] < 120 and first["gradient_steps"] > 0   # it learned
    assert len(first["in_flight"]["kind"]) == 8
    _refuses_missions_that_do_not_fit(scenario, stopped, tmp_path / "corrupt", capsys)
    assert main(["train", "--scenario", str(scenario), "--resume", str(stopped),
                 "--episodes", "120", "--no-progress"]) == 0
    a, b = _checkpoint(straight), _checkpoint(stopped)
    sa, sb = a["state"], b["state"]
    assert sb["episodes"] == sa["episodes"] >= 120
    assert _same(_without_wall(sb["metrics"]), _without_wall(sa["metrics"]))
    # The greedy rows: the uninterrupted run's, and the check that ended the first part
    # where that was not one of them (it may then have kept other best weights).
    checked = {row[0] for row in sa["greedy"]}
    stop_check = [row for row in sb["greedy"] if row[0] not in checked]
    assert [row[0] for row in stop_check] in ([], [first["episodes"]])
    assert _same(_without_wall([row for row in sb["greedy"] if row not in stop_check]),
                 _without_wall(sa["greedy"]))
    fields = set(sa) - {"wall_s", "metrics", "greedy"}
    if stop_check:
        fields -= {"best_ratio", "best_score", "best_state", "best_result"}
    differ = sorted(name for name in fields if not _same(sa[name], sb[name]))
    assert differ == []
    assert _same(a["torch_rng"], b["torch_rng"])


def _refuses_missions_that_do_not_fit(scenario, run, copy, capsys):
    """A checkpoint whose missions in flight are not the run's: one line, exit 2."""
    copy.mkdir()
    saved = _checkpoint(run)
    saved["state"]["in_flight"]["env"]["point"] = torch.zeros(3, 2, dtype=torch.int64)
    torch.save(saved, copy / "checkpoint.pt")
    capsys.readouterr()
    assert main(["train", "--scenario", str(scenario), "--resume", str(copy), "--episodes",
                 "120", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "corrupt checkpoint (missions in flight: env.point is int64[3, 2], not int64[8, 2])" \
        in err and len(err.strip().splitlines()) == 1, err
