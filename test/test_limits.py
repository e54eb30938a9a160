# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Resource limits, numeric ranges and user files: every bad input is one UserError, fast."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import time

import pytest
import yaml
from conftest import base_dict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uav_ls_rl import limits
from uav_ls_rl.errors import UserError
from uav_ls_rl.files import load_user_yaml, read_user_file
from uav_ls_rl.mission import Energy, MissionModel
from uav_ls_rl.planner import optimal_mission
from uav_ls_rl.scenario import load_scenario, scenario_from_dict

#: A case either validates or is refused within this much CPU time: no table is built
#: before the limits are checked (the slowest valid cases here build none either).
CPU_BOUND_S = 2.0


def _refused(data) -> str:
    with pytest.raises(UserError) as err:
        scenario_from_dict(data)
    message = str(err.value)
    assert "\n" not in message and len(message) < 300
    return message


def test_the_paper_scenario_at_a_fine_grid_is_admitted_and_solved():
    """81 x 81 points and 2,790 battery levels: within every limit, and the optimum runs."""
    scenario = scenario_from_dict(base_dict(grid={"size_m": 1000, "cell_m": 12.5}))
    model = MissionModel(scenario)
    assert model.n == 81 and model.energy.last_spent > 2_000
    result, plan = optimal_mission(model)
    assert result.returned and len(plan.levels) > 2_000 and result.steps > 1_000


@pytest.mark.parametrize("section,key,values,fragment", [
    ("uav", "battery_wh", [100_000, 10_000, 1e6], "uav.battery_wh: implies"),
    ("uav", "comm_power_w", [0.001, 0.01, 0.002], "uav.battery_wh: implies"),
    ("channel", "rayleigh_sigma", [60, 80, 100], "channel.rayleigh_sigma: implies"),
])
def test_work_beyond_a_limit_is_refused_by_key_before_any_table(section, key, values,
                                                                fragment):
    for value in values:
        data = base_dict(**{section: {key: value}})
        if section == "channel":
            data["grid"] = {"size_m": 1000, "cell_m": 2.5}
        start = time.process_time()
        message = _refused(data)
        assert message.startswith(fragment) and "limit" in message
        assert time.process_time() - start < CPU_BOUND_S


@pytest.mark.parametrize("count", [limits.MAX_USERS + 1, 5_000, 50_000])
def test_too_many_users_are_refused(count):
    message = _refused(base_dict(users_m=[[1, 1]] * count))
    assert message.startswith("users_m: ") and f"{limits.MAX_USERS:,}" in message


def test_shadowing_beyond_the_limit_is_refused_and_the_paper_obstacle_passes():
    box = {"x_m": [612, 693], "y_m": [487, 583], "height_m": 200}
    fine = {"size_m": 1000, "cell_m": 12.5}
    assert scenario_from_dict(base_dict(grid=fine, obstacles=[box] * 10)).obstacles
    message = _refused(base_dict(grid={"size_m": 1000, "cell_m": 2.5}, obstacles=[box] * 5))
    assert message.startswith("obstacles: implies grid points x users x obstacles")


def test_rate_tables_beyond_the_limit_are_refused():
    data = base_dict(grid={"size_m": 1000, "cell_m": 2.5}, users_m=[[1, 1]] * 900,
                     channel={"fading": "none"})
    assert _refused(data).startswith("users_m: implies grid points x users")


@pytest.mark.parametrize("path,value", [
    (("uav", "altitude_m"), 1e308), (("channel", "cell_edge_snr_db"), 1e308),
    (("channel", "cell_edge_snr_db"), -1e308), (("channel", "path_loss_exponent"), 1e308),
    (("uav", "flight_power_w"), 1e308), (("grid", "size_m"), 10 ** 400),
    (("grid", "size_m"), -10 ** 400), (("uav", "speed_mps"), 1e-300),
    (("uav", "battery_wh"), 10 ** 30), (("grid", "cell_m"), 5e-324),
    (("uav", "altitude_m"), float("inf")), (("channel", "rayleigh_sigma"), 1e6),
])
def test_numbers_outside_their_physical_range_are_user_errors(path, value):
    data = base_dict()
    data[path[0]][path[1]] = value
    message = _refused(data)
    assert message.startswith(f"{path[0]}.{path[1]}: ")
    assert len(message) < 200   # a 400-digit integer is not quoted in full


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cell=st.floats(1e-3, 1000), speed=st.floats(0.01, 1000), battery=st.floats(1e-3, 1e6),
       flight=st.floats(1e-3, 1e6), comm=st.floats(1e-3, 1e6))
def test_energy_never_raises_for_a_validated_scenario(cell, speed, battery, flight, comm):
    data = base_dict(grid={"size_m": 1000, "cell_m": cell},
                     uav={"speed_mps": speed, "battery_wh": battery, "flight_power_w": flight,
                          "comm_power_w": comm, "start_m": [0, 0], "final_m": [0, 0]},
                     landing_spots_m=[])
    try:
        scenario = scenario_from_dict(data)
    except UserError:
        return
    energy = Energy.from_scenario(scenario)
    assert energy.flight_units > energy.landed_units > 0


_NUMBER = st.one_of(st.integers(-10 ** 400, 10 ** 400), st.floats(), st.integers(-5, 5000),
                    st.floats(-1e4, 1e4), st.sampled_from([0, 1e-300, 1e308, 12.5, 2.5]))
_VALUE = st.recursive(st.one_of(_NUMBER, st.none(), st.booleans(), st.text(max_size=8)),
                      lambda inner: st.one_of(st.lists(inner, max_size=4),
                                              st.dictionaries(st.text(max_size=4), inner,
                                                              max_size=3)), max_leaves=12)
_LEAVES = [(s, k) for s in ("grid", "uav", "channel") for k in base_dict().get(s, {})] + [
    ("channel", "path_loss_exponent"), ("channel", "fading"), ("channel", "rayleigh_sigma"),
    ("channel", "nlos_factor")]


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(changes=st.lists(st.tuples(st.sampled_from(_LEAVES), _VALUE), min_size=1, max_size=4),
       users=st.one_of(st.none(), st.integers(0, 3000)),
       obstacles=st.one_of(st.none(), st.lists(
           st.fixed_dictionaries({"x_m": st.lists(_NUMBER, min_size=2, max_size=2),
                                  "y_m": st.lists(_NUMBER, min_size=2, max_size=2),
                                  "height_m": _NUMBER}), max_size=3)))
def test_fuzzed_scenarios_are_valid_or_one_user_error_within_a_time_bound(changes, users,
                                                                          obstacles):
    data = copy.deepcopy(base_dict())
    for (section, key), value in changes:
        data[section][key] = value
    if users is not None:
        data["users_m"] = [[500, 500]] * users
    if obstacles is not None:
        data["obstacles"] = obstacles
    start = time.process_time()
    try:
        scenario = scenario_from_dict(data)
    except UserError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 400
    else:
        assert scenario.grid_points <= limits.MAX_GRID_POINTS_PER_AXIS
        Energy.from_scenario(scenario)
    assert time.process_time() - start < CPU_BOUND_S


def _yaml_file(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("depth", [limits.MAX_YAML_DEPTH + 1, 1_000, 20_000])
def test_deep_nesting_is_refused_without_recursion(tmp_path, depth):
    path = _yaml_file(tmp_path, "name: " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(UserError, match="nested deeper than"):
        load_scenario(path)


@pytest.mark.parametrize("where", ["channel.fading", "name", "users_m"])
@pytest.mark.parametrize("levels", [4, 6, 9])
def test_alias_bombs_are_refused_before_expansion(tmp_path, where, levels):
    data = copy.deepcopy(base_dict())
    text = yaml.safe_dump(data)
    anchors = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        anchors.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    bomb = "{" + ", ".join(anchors) + "}"
    section, _, key = where.rpartition(".")
    lines = [line for line in text.splitlines() if not line.startswith(f"{where}:")]
    if section:
        text = "\n".join(lines) + "\n"
        text = text.replace("channel:\n", f"channel:\n  {key}: {bomb}\n")
    else:
        text = "\n".join(line for line in lines if not line.startswith(f"{key}:")
                         and not line.startswith("- -")) + f"\n{key}: {bomb}\n"
    path = _yaml_file(tmp_path, text)
    assert yaml.safe_load(text)   # the bomb is valid YAML (not expanded here)
    start = time.process_time()
    with pytest.raises(UserError) as err:
        load_scenario(path)
    message = str(err.value)
    assert "YAML nodes" in message or "must be" in message
    assert len(message) < 300 and "lol" not in message
    assert time.process_time() - start < CPU_BOUND_S


def test_a_small_alias_is_still_read(tmp_path):
    assert load_user_yaml(_yaml_file(tmp_path, "a: &x [1, 2]\nb: *x\n", "t.yaml"),
                          "file") == {"a": [1, 2], "b": [1, 2]}


def test_oversized_files_are_refused_before_reading(tmp_path):
    path = tmp_path / "big.yaml"
    with open(path, "wb") as f:
        f.truncate(limits.MAX_FILE_BYTES + 1)
    with pytest.raises(UserError, match="above the limit"):
        load_scenario(path)
    with pytest.raises(UserError, match="above the limit"):
        read_user_file(path, "thing", max_bytes=10)


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/null", "fifo", "folder"])
def test_only_regular_files_are_read(tmp_path, special):
    if special == "fifo":
        special = tmp_path / "pipe"
        os.mkfifo(special)   # open() on it would block for ever without a writer
    elif special == "folder":
        special = tmp_path
    with pytest.raises(UserError, match="not a regular file"):
        load_scenario(special)


@pytest.mark.parametrize("spec", ["x" * 300, "/tmp/" + "y" * 5000, "a/" * 3000 + "b.yaml"])
def test_unopenable_paths_are_user_errors(spec):
    with pytest.raises(UserError) as err:
        load_scenario(spec)
    assert len(str(err.value)) < 400


@pytest.mark.parametrize("text", [b"\xff\xfe name", b"name: \x00\x01"])
def test_undecodable_or_binary_files_are_user_errors(tmp_path, text):
    path = tmp_path / "bin.yaml"
    path.write_bytes(text)
    with pytest.raises(UserError):
        load_scenario(path)


def test_unknown_keys_and_values_are_quoted_short(tmp_path):
    message = _refused(base_dict(channel={"fading": "r" * 10_000}))
    assert message.startswith("channel.fading: ") and len(message) < 200
    data = base_dict()
    data["k" * 10_000] = 1
    assert len(_refused(data)) < 200
    data = base_dict()
    data[10 ** 5000] = 1
    message = _refused(data)
    assert "unknown key" in message and "digits" in message


def test_the_issue_examples_end_in_one_line_and_exit_2(tmp_path):
    """The command line: one stderr line, exit 2, for each class-1 to class-3 example."""
    cases = {"battery": base_dict(uav={"battery_wh": 100_000}),
             "comm": base_dict(uav={"comm_power_w": 0.001}),
             "sigma": base_dict(channel={"rayleigh_sigma": 1e6}),
             "altitude": base_dict(uav={"altitude_m": 1e308}),
             "size": base_dict(grid={"size_m": 10 ** 400, "cell_m": 100})}
    paths = []
    for name, data in cases.items():
        paths.append(_yaml_file(tmp_path, yaml.safe_dump(data), f"{name}.yaml"))
    paths += ["/dev/zero", "z" * 300]
    for path in paths:
        proc = subprocess.run([sys.executable, "-m", "uav_ls_rl.cli", "optimal", "--scenario",
                               str(path)], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, (path, proc.stderr[-500:])
        assert len(proc.stderr.strip().splitlines()) == 1 and proc.stdout == ""
