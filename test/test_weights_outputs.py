# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Weights that load but are wrong, unwritable outputs and bad options: refused up front."""

from __future__ import annotations

import json

import pytest
import torch

from uav_ls_rl.cli import main
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.policy import QNetwork, QPolicy, save_policy


def _weights(folder, scenario, change=None, num_actions=9, hidden=(100, 100), meta=None,
             name="w.pt"):
    model = MissionModel(scenario)
    torch.manual_seed(0)
    network = QNetwork(model.num_points + 2, hidden, num_actions)
    if change is not None:
        with torch.no_grad():
            change(network)
    path = folder / name
    save_policy(path, network, {"scenario_hash": scenario.content_hash,
                                "scenario_name": scenario.name, "encoding": "onehot",
                                "shield": True, **(meta or {})})
    return path


def _fails(capsys, argv, match):
    capsys.readouterr()
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "\n" not in err and err.startswith(f"uav-ls-rl {argv[0]}: error:"), err
    assert match in err, err
    assert captured.out == ""


def _fill(value, which=None):
    def change(network):
        for name, tensor in network.state_dict().items():
            if which is None or which in name:
                tensor.fill_(value)
    return change


def _big_q(network):
    network.layers[-1].weight.fill_(3e38)
    network.layers[0].weight.fill_(3e38)


@pytest.mark.parametrize("change,fragment", [
    (_fill(float("nan")), "NaN or infinite"),
    (_fill(float("inf")), "NaN or infinite"),
    (_fill(float("-inf"), "layers.4.bias"), "NaN or infinite"),
    (_fill(float("nan"), "layers.0.weight"), "NaN or infinite"),
    (_big_q, "NaN or infinite Q-values"),
])
def test_non_finite_weights_are_refused_at_load(tiny, tmp_path, capsys, change, fragment):
    path, scenario = tiny
    weights = _weights(tmp_path, scenario, change)
    with pytest.raises(UserError, match=fragment):
        QPolicy.load(weights, scenario)
    _fails(capsys, ["evaluate", "--scenario", str(path), "--weights", str(weights)], fragment)


@pytest.mark.parametrize("num_actions", [1, 5, 8, 10, 27])
def test_a_network_with_another_action_count_is_refused(tiny, tmp_path, num_actions):
    path, scenario = tiny
    weights = _weights(tmp_path, scenario, num_actions=num_actions)
    with pytest.raises(UserError, match="num_actions"):
        QPolicy.load(weights, scenario)


@pytest.mark.parametrize("meta,fragment", [
    ({"num_actions": 9, "hidden": [10 ** 9]}, "hidden layers"),
    ({"hidden": [100] * 50}, "hidden layers"),
    ({"encoding": "rot13"}, "encoding"),
    ({"obs_size": 4}, "observation size"),
])
def test_metadata_that_would_build_another_network_is_refused(tiny, tmp_path, meta, fragment):
    path, scenario = tiny
    weights = _weights(tmp_path, scenario)
    payload = torch.load(weights, weights_only=True)
    payload["metadata"].update(meta)
    torch.save(payload, weights)
    with pytest.raises(UserError, match=fragment):
        QPolicy.load(weights, scenario)


def test_a_wrong_tensor_shape_or_type_is_refused(tiny, tmp_path):
    path, scenario = tiny
    weights = _weights(tmp_path, scenario)
    payload = torch.load(weights, weights_only=True)
    payload["state_dict"]["layers.2.weight"] = torch.zeros(3, 3)
    torch.save(payload, weights)
    with pytest.raises(UserError, match="corrupt weights"):
        QPolicy.load(weights, scenario)
    payload["state_dict"]["layers.2.weight"] = torch.zeros(100, 100, dtype=torch.int64)
    torch.save(payload, weights)
    with pytest.raises(UserError, match="not a float tensor"):
        QPolicy.load(weights, scenario)


def _always_stay(network):
    for tensor in network.parameters():
        tensor.zero_()
    network.layers[-1].bias[0] = 1.0


def test_a_failed_mission_is_never_a_share_above_zero(tiny, tmp_path, capsys):
    """Unshielded, a policy that never leaves the start fails; it is reported as 0 %."""
    path, scenario = tiny
    weights = _weights(tmp_path, scenario, _always_stay)
    capsys.readouterr()
    assert main(["evaluate", "--scenario", str(path), "--weights", str(weights),
                 "--no-shield", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["returned"] is False and out["collected_data"] > 0 and out["ratio"] == 0.0
    assert main(["evaluate", "--scenario", str(path), "--weights", str(weights),
                 "--no-shield"]) == 0
    text = capsys.readouterr().out
    assert "a failed mission" in text and "0.00% of the optimum" in text


def test_options_out_of_range_are_refused(tiny, capsys):
    path, _ = tiny
    for argv, fragment in [(["--seed", "-1"], "--seed"), (["--seed", str(2 ** 70)], "--seed"),
                           (["--episodes", "100000000"], "--episodes"),
                           (["--episodes", "0"], "--episodes"),
                           (["--episodes", "-5"], "--episodes")]:
        _fails(capsys, ["evaluate", "--scenario", "paper_fig3_snr10", *argv], fragment)
    _fails(capsys, ["train", "--scenario", str(path), "--out", "x", "--checkpoint-every", "0"],
           "--checkpoint-every")


@pytest.mark.parametrize("command", ["plot", "optimal", "evaluate", "train"])
def test_unwritable_outputs_are_refused_before_the_work(tiny, tmp_path, capsys, command):
    path, _ = tiny
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    targets = [a_file / "out.png", a_file / "deeper" / "out.png", tmp_path / ("n" * 300),
               "/proc/no_such/out.png"]
    if command != "train":
        targets.append(tmp_path)   # a folder where a file must go
    for target in targets:
        argv = {"plot": ["plot", "--scenario", str(path), "--out", str(target)],
                "optimal": ["optimal", "--scenario", str(path), "--plot", str(target)],
                "evaluate": ["evaluate", "--scenario", "paper_fig3_snr10", "--plot",
                             str(target)],
                "train": ["train", "--scenario", str(path), "--out", str(target),
                          "--episodes", "100000"]}[command]
        _fails(capsys, argv, "cannot write" if target != tmp_path else "is a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_a_checkpoint_missing_a_key_is_a_user_error(tiny, tmp_path, capsys):
    path, _ = tiny
    out = tmp_path / "run"
    assert main(["train", "--scenario", str(path), "--out", str(out), "--episodes", "40",
                 "--no-progress"]) == 0
    saved = torch.load(out / "checkpoint.pt", weights_only=True)
    for key in ("state", "torch_rng", "q_network", "buffer", "rng", "optimizer", "episodes"):
        broken = dict(saved, state=dict(saved["state"]))
        del (broken if key in saved else broken["state"])[key]
        torch.save(broken, out / "checkpoint.pt")
        _fails(capsys, ["train", "--scenario", str(path), "--resume", str(out),
                        "--episodes", "80", "--no-progress"], "corrupt checkpoint")
    broken = dict(saved, state={"episodes": 1})
    torch.save(broken, out / "checkpoint.pt")
    _fails(capsys, ["train", "--scenario", str(path), "--resume", str(out), "--episodes", "80",
                    "--no-progress"], "missing key")
