# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Tests of the deployed policy: weights files, the checks on them, the shield, shipped weights."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import TINY

from uav_ls_rl import dqn
from uav_ls_rl.errors import UserError
from uav_ls_rl.mission import NUM_ACTIONS, MissionModel, fly
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.policy import QNetwork, QPolicy, read_metadata, save_policy, shipped_weights
from uav_ls_rl.scenario import load_scenario, scenario_from_dict

PAPER_SCENARIOS = ("paper_fig3_snr10", "paper_fig3_snr-15", "paper_fig4_beta0.01",
                   "paper_fig4_beta0.1")


def random_weights(tmp_path, scenario, seed=0, encoding="onehot", name="policy.pt"):
    """An untrained network saved for ``scenario``: the policy machinery without training."""
    model = MissionModel(scenario)
    torch.manual_seed(seed)
    size = model.num_points + 2 if encoding == "onehot" else 4
    network = QNetwork(size)
    path = tmp_path / name
    save_policy(path, network, {"scenario_hash": scenario.content_hash,
                                "scenario_name": scenario.name, "encoding": encoding,
                                "shield": True})
    return path, network


def test_saved_weights_load_back_with_their_q_values(tmp_path):
    scenario = scenario_from_dict(TINY)
    path, network = random_weights(tmp_path, scenario)
    policy = QPolicy.load(path, scenario)
    rng = np.random.default_rng(0)
    point = rng.integers(0, policy.model.num_points, 50)
    spent = rng.integers(0, 60, 50)
    q = policy.q_values(point, spent)
    assert q.shape == (50, NUM_ACTIONS)
    from uav_ls_rl.env import encode_observation
    with torch.no_grad():
        expected = network(torch.from_numpy(
            encode_observation(policy.model, point, spent, "onehot"))).numpy()
    np.testing.assert_allclose(q, expected, rtol=1e-6)
    meta = read_metadata(path)
    assert meta["obs_size"] == 27 and meta["hidden"] == [100, 100]


def test_act_is_greedy_within_the_shield(tmp_path):
    scenario = scenario_from_dict(TINY)
    policy = QPolicy.load(random_weights(tmp_path, scenario)[0], scenario)
    model = policy.model
    point = np.flatnonzero(model.can_return(np.arange(model.num_points), 60))
    spent = np.full(len(point), 60)
    actions = policy.act(point, spent)
    assert isinstance(actions, np.ndarray) and actions.shape == point.shape
    q = policy.q_values(point, spent)
    safe = model.safe_actions(point, spent)
    assert safe[np.arange(len(point)), actions].all()
    np.testing.assert_array_equal(actions, np.where(safe, q, -np.inf).argmax(axis=1))
    np.testing.assert_array_equal(policy.act(point, spent, shield=False), q.argmax(axis=1))
    single = policy.act(int(point[0]), 60)
    assert isinstance(single, int) and single == actions[0]


def test_act_falls_back_to_plain_greedy_when_nothing_is_safe(tmp_path):
    scenario = scenario_from_dict(TINY)
    policy = QPolicy.load(random_weights(tmp_path, scenario)[0], scenario)
    model = policy.model
    stranded = model.index_of((0, 0))
    spent = model.energy.last_spent      # one flying step left, four to go
    assert not model.safe_actions(stranded, spent).any()
    assert policy.act(stranded, spent) == int(policy.q_values(stranded, spent).argmax())


def test_the_shield_mask_is_safe_actions_or_all_and_every_chooser_uses_it(tmp_path):
    scenario = scenario_from_dict(TINY)
    policy = QPolicy.load(random_weights(tmp_path, scenario)[0], scenario)
    model = policy.model
    point, spent = np.meshgrid(np.arange(model.num_points),
                               np.arange(model.energy.last_spent + 2), indexing="ij")
    safe = model.safe_actions(point, spent)
    mask = model.shield_mask(point, spent)
    stranded = ~safe.any(axis=-1)
    assert stranded.any() and not stranded.all()
    assert mask[stranded].all()
    np.testing.assert_array_equal(mask[~stranded], safe[~stranded])
    # The trainer's greedy check flies exactly what QPolicy.act (evaluate, policy_node) flies.
    for shield in (True, False):
        ours = fly(model, lambda p, s: policy.act(p, s, shield=shield))
        check = dqn.greedy_mission(model, policy.network, "onehot", shield)
        assert check.actions == ours.actions and check.collected_data == ours.collected_data


def test_weights_for_another_scenario_are_refused(tmp_path):
    scenario = scenario_from_dict(TINY)
    path, _ = random_weights(tmp_path, scenario)
    other = scenario_from_dict({**TINY, "channel": {"cell_edge_snr_db": 5}})
    with pytest.raises(UserError, match="trained for scenario 'tiny'") as info:
        QPolicy.load(path, other)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("content", [b"", b"not a torch file at all" * 10,
                                     "truncated"])
def test_corrupt_files_are_refused(tmp_path, content):
    scenario = scenario_from_dict(TINY)
    path = tmp_path / "bad.pt"
    if content == "truncated":
        good, _ = random_weights(tmp_path, scenario, name="good.pt")
        path.write_bytes(good.read_bytes()[:500])
    else:
        path.write_bytes(content)
    with pytest.raises(UserError, match="not a readable weights file"):
        QPolicy.load(path, scenario)


def test_foreign_torch_files_are_refused(tmp_path):
    scenario = scenario_from_dict(TINY)
    tensor_file = tmp_path / "tensor.pt"
    torch.save(torch.zeros(3), tensor_file)
    with pytest.raises(UserError, match="foreign torch file"):
        QPolicy.load(tensor_file, scenario)
    state_dict_file = tmp_path / "state.pt"
    torch.save(QNetwork(27).state_dict(), state_dict_file)
    with pytest.raises(UserError, match="foreign torch file"):
        QPolicy.load(state_dict_file, scenario)


class _Payload:
    """Stands for arbitrary pickled code: loading must refuse it (weights_only=True)."""

    def __reduce__(self):
        return (print, ("this must never run",))


def test_pickled_objects_are_not_unpickled(tmp_path, capsys):
    scenario = scenario_from_dict(TINY)
    path = tmp_path / "evil.pt"
    torch.save({"format": "uav_ls_rl.qnet", "payload": _Payload()}, path)
    with pytest.raises(UserError, match="not a readable weights file"):
        QPolicy.load(path, scenario)
    assert "must never run" not in capsys.readouterr().out


def test_missing_shipped_weights_are_reported(tmp_path):
    with pytest.raises(UserError, match="no shipped weights for scenario 'tiny'"):
        QPolicy.load(None, scenario_from_dict(TINY))
    with pytest.raises(UserError, match="no such weights file"):
        QPolicy.load(tmp_path / "absent.pt", scenario_from_dict(TINY))


@st.composite
def scenarios(draw):
    """Small random scenarios: grid, start, final, battery, powers and landing spots."""
    cells = draw(st.integers(2, 6))
    size = 100 * cells
    point = st.tuples(st.integers(0, cells), st.integers(0, cells)).map(
        lambda p: [100 * p[0], 100 * p[1]])
    battery = draw(st.sampled_from([2, 3.5, 5, 7.25, 9, 12]))
    return scenario_from_dict({
        "name": "random", "grid": {"size_m": size, "cell_m": 100},
        "uav": {"start_m": draw(point), "final_m": draw(point), "altitude_m": 40,
                "speed_mps": draw(st.sampled_from([10, 12.5, 25])), "battery_wh": battery,
                "flight_power_w": draw(st.sampled_from([200, 400])),
                "comm_power_w": draw(st.sampled_from([20, 40, 75]))},
        "channel": {"cell_edge_snr_db": 0},
        "users_m": [[0, 0]],
        "landing_spots_m": draw(st.lists(point, max_size=3)),
    })


@settings(max_examples=40, deadline=None)
@given(scenario=scenarios(), seed=st.integers(0, 2 ** 16), temperature=st.floats(0, 1))
def test_no_shielded_action_ever_strands_the_uav(scenario, seed, temperature):
    """Any choice among shielded actions, from a feasible state, still ends at final_m."""
    model = MissionModel(scenario)
    rng = np.random.default_rng(seed)
    if not model.can_return(model.start, 0):
        return   # infeasible scenario: nothing to protect
    # Random feasible states: every shielded action keeps the final point reachable.
    points = rng.integers(0, model.num_points, 200)
    spent = rng.integers(0, model.energy.last_spent + 1, 200)
    feasible = model.can_return(points, spent)
    points, spent = points[feasible], spent[feasible]
    safe = model.safe_actions(points, spent)
    assert safe.any(axis=1).all()
    nxt_point, nxt_spent, _, _ = model.step(points[:, None], spent[:, None],
                                            np.arange(NUM_ACTIONS)[None, :])
    assert model.can_return(nxt_point, nxt_spent)[safe].all()
    # Whole missions: random (or greedy-on-random-Q) shielded choices always return.
    q = rng.normal(size=(model.num_points, NUM_ACTIONS))

    def choose(point, spent_units):
        mask = model.safe_actions(point, spent_units)
        if rng.random() < temperature:
            return int(rng.choice(np.flatnonzero(mask)))
        return int(np.where(mask, q[point], -np.inf).argmax())

    assert fly(model, choose).returned


def test_policy_with_shield_always_returns_even_untrained(tmp_path):
    scenario = load_scenario("paper_fig3_snr10")
    for seed in range(3):
        path, _ = random_weights(tmp_path, scenario, seed=seed, name=f"w{seed}.pt")
        policy = QPolicy.load(path, scenario)
        assert fly(policy.model, policy.act).returned


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_shipped_weights_reach_99_percent_of_the_optimum(name):
    scenario = load_scenario(name)
    assert scenario.content_hash in shipped_weights(), f"no shipped weights for {name}"
    policy = QPolicy.load(None, scenario)
    result = fly(policy.model, policy.act)
    optimal, _ = optimal_mission(policy.model)
    assert result.returned
    assert result.collected_data >= 0.99 * optimal.collected_data


def _landed_at(name):
    policy = QPolicy.load(None, load_scenario(name))
    result = fly(policy.model, policy.act)
    return {tuple(result.trajectory[i + 1]) for i, landed in enumerate(result.landed) if landed}


def test_shipped_weights_show_the_papers_behaviour():
    assert _landed_at("paper_fig3_snr10") == {(100, 600)}      # lands at 10 dB
    assert _landed_at("paper_fig3_snr-15") == set()            # not at -15 dB
    assert _landed_at("paper_fig4_beta0.01") == {(100, 700)}   # far spot, line of sight
    assert _landed_at("paper_fig4_beta0.1") == {(600, 600)}    # diagonal spot, shadowed
