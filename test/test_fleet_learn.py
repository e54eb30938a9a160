# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The fleet learner and the commands on fleet scenarios.

It reaches the joint optimum on a tiny fleet, its masks keep the fleet apart, its weights
load only for their fleet, and train, evaluate and plot take fleet scenarios.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import random

import numpy as np
import pytest
import torch
import yaml
from conftest import BASE
from test_fleet import random_fleet

from uav_ls_rl.cli import main
from uav_ls_rl.errors import UserError
from uav_ls_rl.fleet import FleetModel, fly_fleet, separated
from uav_ls_rl.fleet_env import BatchedFleetEnv, joint_actions, joint_mask
from uav_ls_rl.fleet_learn import (FLEET_DEFAULT, FleetPolicy, FleetStateCodec,
                                   new_fleet_state, reference_mission, save_fleet_policy,
                                   train_fleet, weights_kind)
from uav_ls_rl.fleet_planner import optimal_fleet_mission
from uav_ls_rl.policy import QNetwork
from uav_ls_rl.scenario import fleet_from_dict, load_fleet


def _uav(start, final, battery_wh=3):
    return {"start_m": start, "final_m": final, "altitude_m": 40, "speed_mps": 12.5,
            "battery_wh": battery_wh, "flight_power_w": 100, "comm_power_w": 100}


#: Two UAVs on 3 x 3 points whose shortest routes cross at the landing spot in the middle.
CROSSING = {"name": "crossing", "grid": {"size_m": 200, "cell_m": 100},
            "uavs": [_uav([0, 0], [200, 200]), _uav([200, 0], [0, 200])],
            "channel": {"cell_edge_snr_db": 10}, "users_m": [[200, 100], [0, 100]],
            "landing_spots_m": [[100, 100]]}


@pytest.fixture(scope="module")
def crossing_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("fleet") / "crossing.yaml"
    path.write_text(yaml.safe_dump(CROSSING))
    return path


@pytest.fixture(scope="module")
def trained(crossing_file, tmp_path_factory):
    """``uav-ls-rl train`` on the crossing fleet, stopped at the joint optimum."""
    out = tmp_path_factory.mktemp("fleet_run") / "out"
    code = main(["train", "--scenario", str(crossing_file), "--out", str(out),
                 "--episodes", "3000", "--stop-ratio", "1.0", "--no-progress"])
    assert code == 0
    return out


def test_fleet_training_reaches_the_joint_optimum_on_a_tiny_fleet():
    model = FleetModel(fleet_from_dict(CROSSING))
    kind, reference = reference_mission(model)
    assert kind == "optimal"
    cfg = dataclasses.replace(FLEET_DEFAULT, learning_starts=500)
    state = new_fleet_state(model, cfg, seed=0)
    reason = train_fleet(model, cfg, state, reference_data=reference.collected_data,
                         reference=reference, episodes=3000, stop_ratio=1.0 - 1e-9)
    assert reason == "ratio", f"greedy checks: {state.greedy[-5:]}"
    state.q_network.load_state_dict(state.best_state)
    result = FleetPolicy(state.q_network, model, {}).mission()
    assert result.returned
    assert result.collected_data == pytest.approx(reference.collected_data, rel=1e-9)


def _random_policy(model: FleetModel, seed: int) -> FleetPolicy:
    from uav_ls_rl.fleet_env import FleetObservation
    torch.manual_seed(seed)
    network = QNetwork(FleetObservation(model).obs_size, (16,))
    for tensor in network.parameters():   # large weights: sharp, arbitrary preferences
        torch.nn.init.normal_(tensor, std=3.0)
    return FleetPolicy(network, model, {})


@pytest.mark.parametrize("seed", range(6))
def test_masked_policies_never_break_separation(seed):
    """Untrained networks of arbitrary preferences, and random masked joint actions."""
    data = random_fleet(random.Random(seed))
    if seed % 2:   # a third UAV, on points the others do not start or end on
        points = [[x, y] for x in (0, 100, 200) for y in (0, 100, 200)]
        start = next(p for p in points if p not in [u["start_m"] for u in data["uavs"]])
        final = next(p for p in reversed(points)
                     if p not in [u["final_m"] for u in data["uavs"]])
        data["uavs"].append(_uav(start, final, battery_wh=3.5))
    model = FleetModel(fleet_from_dict(data))
    result = fly_fleet(model, _random_policy(model, seed).act)   # raises if apart is broken
    assert result.steps > 0
    rng = np.random.default_rng(seed)
    env = BatchedFleetEnv(model, 64, seed=seed)
    env.reset()
    table = joint_actions(model.size)
    while not env.done.all():
        allowed = joint_mask(model, env.point, env.spent)
        assert allowed.any(axis=1).all()
        choice = (rng.random(allowed.shape) * allowed).argmax(axis=1)
        before = env.point.copy()
        env.step(table[choice])
        assert separated(before, env.point).all()


def test_the_joint_mask_refuses_a_shared_point_and_a_swap():
    model = FleetModel(fleet_from_dict(CROSSING))
    points = np.array([[0, 1]])          # (0, 0) and (100, 0), side by side, full batteries
    allowed = joint_mask(model, points, np.zeros((1, 2), dtype=np.int64))[0]
    index = {tuple(a): i for i, a in enumerate(joint_actions(2).tolist())}
    assert not allowed[index[(1, 5)]]    # +x and -x: a swap
    assert not allowed[index[(2, 3)]]    # both to (100, 100)
    assert not allowed[index[(1, 0)]]    # onto the other, which stays
    assert allowed[index[(1, 1)]]        # both +x: a column, apart
    assert allowed[index[(0, 0)]]
    # the environment refuses the swap the mask leaves out
    with pytest.raises(ValueError, match="break separation"):
        env = BatchedFleetEnv(model, 1)
        env.reset()
        env.point[:] = points
        env.step(np.array([[1, 5]]))


def test_the_state_codec_round_trips():
    model = FleetModel(fleet_from_dict(random_fleet(random.Random(3))))
    codec = FleetStateCodec(model)
    rng = np.random.default_rng(0)
    points = rng.integers(0, model.num_points, size=(50, 2))
    spent = rng.integers(0, codec.spent_radix, size=(50, 2))
    back = codec.unpack(*codec.pack(points, spent))
    assert (back[0] == points).all() and (back[1] == spent).all()


def test_fleet_weights_load_only_for_their_fleet(tmp_path):
    fleet = fleet_from_dict(CROSSING)
    model = FleetModel(fleet)
    policy = _random_policy(model, 0)
    path = tmp_path / "fleet.pt"
    save_fleet_policy(path, policy.network, fleet, FLEET_DEFAULT, {"episodes": 0})
    assert weights_kind(path) == "fleet"
    payload = torch.load(path, weights_only=True)
    assert payload["kind"] == "fleet" and payload["format"] == "uav_ls_rl.fleet_qnet"
    loaded = FleetPolicy.load(path, fleet)
    assert loaded.mission().collected_data == policy.mission().collected_data
    other = copy.deepcopy(CROSSING)
    other["users_m"] = [[100, 0]]
    with pytest.raises(UserError, match="trained for scenario 'crossing'"):
        FleetPolicy.load(path, fleet_from_dict(other))
    payload["state_dict"]["layers.0.weight"][0, 0] = float("nan")
    torch.save(payload, tmp_path / "nan.pt")
    with pytest.raises(UserError, match="corrupt fleet weights file"):
        FleetPolicy.load(tmp_path / "nan.pt", fleet)
    torch.save({"something": 1}, tmp_path / "foreign.pt")
    with pytest.raises(UserError, match="not a uav_ls_rl weights file"):
        FleetPolicy.load(tmp_path / "foreign.pt", fleet)


def test_train_evaluate_and_plot_on_a_fleet(trained, crossing_file, capsys, tmp_path):
    for name in ("checkpoint.pt", "policy.pt", "metrics.csv", "greedy.csv",
                 "learning_curve.png", "trajectory.png"):
        assert (trained / name).stat().st_size > 0, name
    assert not [p for p in trained.iterdir() if p.name.startswith(".")], "temporary files"
    assert weights_kind(trained / "policy.pt") == "fleet"
    capsys.readouterr()
    plot = tmp_path / "eval.png"
    assert main(["evaluate", "--scenario", str(crossing_file), "--weights", str(trained),
                 "--json", "--plot", str(plot), "--episodes", "8"]) == 0
    out = json.loads(capsys.readouterr().out)
    fleet = load_fleet(crossing_file)
    model = FleetModel(fleet)
    optimum = optimal_fleet_mission(model)[0]
    mission = FleetPolicy.load(trained / "policy.pt", fleet).mission()
    assert out["kind"] == "fleet" and out["reference"] == "optimal"
    assert out["returned"] and out["collected_data"] == mission.collected_data
    assert out["collected_data"] == pytest.approx(optimum.collected_data, rel=1e-9)
    assert [u["trajectory"] for u in out["uavs"]] == [u.trajectory for u in mission.uavs]
    assert out["sampled"]["episodes"] == 8 and out["sampled"]["returned_fraction"] == 1.0
    assert plot.stat().st_size > 0
    assert main(["evaluate", "--scenario", str(crossing_file), "--weights", str(trained)]) == 0
    text = capsys.readouterr().out
    assert "every UAV returned" in text and "100.00% of the optimum" in text
    assert text.count("uavs[") == 2
    figure = tmp_path / "plot.png"
    assert main(["plot", "--scenario", str(crossing_file), "--out", str(figure)]) == 0
    assert figure.stat().st_size > 0


@pytest.mark.parametrize("extra, message", [
    (["--preset", "default"], "--preset is a single-UAV option"),
    (["--set", "gama=0.9"], "--set: unknown field 'gama', did you mean 'gamma'? (the fleet "
                            "learner's fields"),
    (["--set", "plan_starts=1.5"], "--set: plan_starts: must be a number in [0, 1], got 1.5"),
    (["--set", "rates=fading"], "--set: rates: must be one of sampled, expected"),
    (["--set", "num_envs=0"], "--set: num_envs: must be in 1..4,096"),
    (["--set", "exploring_starts=0.8"], "exploring_starts + plan_starts: 0.8 + 0.3 is above 1"),
])
def test_train_refuses_single_uav_options_and_bad_settings_for_a_fleet(
        crossing_file, tmp_path, capsys, extra, message):
    code = main(["train", "--scenario", str(crossing_file), "--out", str(tmp_path / "o"),
                 "--episodes", "5", *extra])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_fleet_settings_reach_the_run_and_resume_continues_its_counters(
        crossing_file, tmp_path, capsys):
    """``--set`` as single ``train``; ``--resume`` goes on from the checkpoint, refusing --set."""
    from uav_ls_rl.fleet_config import FLEET_DEFAULT
    out = tmp_path / "run"
    sets = ["--set", "num_envs=8", "--set", "eval_every_episodes=10",
            "--set", "learning_starts=100", "--set", "hidden=[32, 32]"]
    assert main(["train", "--scenario", str(crossing_file), "--print-config", *sets]) == 0
    printed = yaml.safe_load(capsys.readouterr().out)
    assert printed == dict(FLEET_DEFAULT.to_dict(), num_envs=8, eval_every_episodes=10,
                           learning_starts=100, hidden=[32, 32])
    assert main(["train", "--scenario", str(crossing_file), "--out", str(out), "--episodes",
                 "40", "--no-progress", *sets]) == 0
    first = (out / "metrics.csv").read_text().splitlines()
    saved = torch.load(out / "checkpoint.pt", weights_only=True)
    assert saved["kind"] == "fleet" and saved["config"]["num_envs"] == 8
    assert saved["state"]["episodes"] == len(first) - 1 >= 40
    meta = torch.load(out / "policy.pt", weights_only=True)["metadata"]
    assert meta["hidden"] == [32, 32] and meta["config"]["learning_starts"] == 100
    capsys.readouterr()
    assert main(["train", "--scenario", str(crossing_file), "--resume", str(out),
                 "--set", "gamma=0.9"]) == 2
    assert "cannot change a resumed run" in capsys.readouterr().err
    assert main(["train", "--scenario", str(crossing_file), "--resume", str(out),
                 "--episodes", "80", "--no-progress"]) == 0
    again = (out / "metrics.csv").read_text().splitlines()
    assert again[:len(first)] == first and len(again) - 1 >= 80
    resumed = torch.load(out / "checkpoint.pt", weights_only=True)
    assert resumed["state"]["episodes"] == len(again) - 1
    assert resumed["state"]["gradient_steps"] > saved["state"]["gradient_steps"]
    meta = torch.load(out / "policy.pt", weights_only=True)["metadata"]
    assert meta["training"]["episodes"] == len(again) - 1 and meta["hidden"] == [32, 32]
    capsys.readouterr()
    single = tmp_path / "single"
    assert main(["train", "--scenario", "paper_fig3_snr10", "--resume", str(out),
                 "--out", str(single), "--episodes", "5"]) == 2
    assert "checkpoint is for another scenario" in capsys.readouterr().err
    assert not single.exists()


def test_evaluate_refuses_bad_fleet_input_in_one_line(trained, crossing_file, capsys):
    cases = [
        (["--scenario", str(crossing_file)], "no shipped weights for fleet scenario"),
        (["--scenario", str(crossing_file), "--weights", str(trained), "--no-shield"],
         "always flies with the battery shield"),
        (["--scenario", "paper_fig3_snr10", "--weights", str(trained)],
         "fleet weights; scenario 'paper_fig3_snr10' has one UAV"),
        (["--scenario", str(crossing_file), "--weights", "paper_fig3_snr10.pt"],
         "no such weights file"),
    ]
    for args, message in cases:
        code = main(["evaluate", *args])
        err = capsys.readouterr().err
        assert code == 2, args
        assert message in err and len(err.strip().splitlines()) == 1, err


def test_single_uav_weights_are_refused_for_a_fleet(crossing_file, capsys):
    from uav_ls_rl.policy import SHIPPED_WEIGHTS_DIR
    assert weights_kind(SHIPPED_WEIGHTS_DIR / "paper_fig3_snr10.pt") == "single"
    code = main(["evaluate", "--scenario", str(crossing_file), "--weights",
                 str(SHIPPED_WEIGHTS_DIR / "paper_fig3_snr10.pt")])
    err = capsys.readouterr().err
    assert code == 2 and "single-UAV weights; scenario 'crossing' is a fleet of 2" in err


def test_a_fleet_of_one_evaluates_as_the_single_uav_scenario(tmp_path, capsys):
    data = copy.deepcopy(BASE)
    data["name"] = "paper_fig3_snr10"
    data["uavs"] = [data.pop("uav")]
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["evaluate", "--scenario", str(path), "--json"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert main(["evaluate", "--scenario", "paper_fig3_snr10", "--json"]) == 0
    single = json.loads(capsys.readouterr().out)
    assert one == single


def test_a_fleet_of_one_trains_as_the_single_uav_scenario(tmp_path, capsys):
    data = copy.deepcopy(BASE)
    single = tmp_path / "single.yaml"
    single.write_text(yaml.safe_dump(data))
    data["uavs"] = [data.pop("uav")]
    one = tmp_path / "one.yaml"
    one.write_text(yaml.safe_dump(data))
    assert main(["train", "--scenario", str(single), "--print-config"]) == 0
    expected = capsys.readouterr().out
    assert main(["train", "--scenario", str(one), "--print-config"]) == 0
    assert capsys.readouterr().out == expected
    assert "preset: default" in expected


def test_printing_a_fleet_configuration_loads_no_torch(crossing_file):
    import subprocess
    import sys
    code = ("import sys; from uav_ls_rl.cli import main; "
            f"code = main(['train', '--scenario', {str(crossing_file)!r}, '--print-config', "
            "'--set', 'rates=expected']); print('torch' in sys.modules, code)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert "rates: expected" in run.stdout and run.stdout.splitlines()[-1] == "False 0"


def test_a_fleet_checkpoint_is_only_written_of_finite_weights(tmp_path):
    from uav_ls_rl.fleet_config import FLEET_DEFAULT as cfg
    from uav_ls_rl.fleet_learn import (fleet_state_from_checkpoint, save_fleet_checkpoint,
                                       TrainingDiverged)
    fleet = fleet_from_dict(CROSSING)
    model = FleetModel(fleet)
    state = new_fleet_state(model, cfg, seed=0)
    path = tmp_path / "checkpoint.pt"
    save_fleet_checkpoint(path, state, cfg, fleet, seed=4)
    saved = torch.load(path, weights_only=True)
    assert saved["kind"] == "fleet" and saved["seed"] == 4
    restored_cfg, restored = fleet_state_from_checkpoint(model, saved)
    assert restored_cfg == cfg
    pairs = zip(restored.q_network.state_dict().values(), state.q_network.state_dict().values())
    assert all(torch.equal(a, b) for a, b in pairs)
    with torch.no_grad():
        next(state.q_network.parameters())[0, 0] = float("nan")
    with pytest.raises(TrainingDiverged, match="not finite"):
        save_fleet_checkpoint(path, state, cfg, fleet, seed=4)
    kept = torch.load(path, weights_only=True)["state"]["q_network"]   # the good one stays
    assert all(torch.isfinite(t).all() for t in kept.values())
