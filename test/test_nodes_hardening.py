# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Node start-up with bad arguments, two commanders, a channel restart: real processes.

Every wait is for an event (a log line, a message, a process exit), never for a time.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess

import pytest
import yaml
from conftest import TINY

from nodes_support import free_domain, group_alive, make_weights, node_command, wait_for
from uav_ls_rl.nodes.harness import NodeGroup, Observing, ros_env
from uav_ls_rl.mission import MissionModel, fly
from uav_ls_rl.policy import QPolicy
from uav_ls_rl.scenario import load_scenario, resolve_scenario_path

NODES = ("uav_sim_node", "channel_node", "policy_node", "mavlink_bridge_node")
TIMEOUT_S = 60.0
PAPER = "paper_fig3_snr10"


def _bad_scenarios(folder):
    """Scenario files that fail validation, one of each kind."""
    base = yaml.safe_load(resolve_scenario_path("paper_fig3_snr10").read_text())
    files = {}
    for name, change in {"altitude": ("uav", "altitude_m", 1e308),
                         "battery": ("uav", "battery_wh", 100_000),
                         "sigma": ("channel", "rayleigh_sigma", 1e6)}.items():
        data = yaml.safe_load(yaml.safe_dump(base))
        data[change[0]][change[1]] = change[2]
        files[name] = folder / f"{name}.yaml"
        files[name].write_text(yaml.safe_dump(data))
    files["deep"] = folder / "deep.yaml"
    files["deep"].write_text("name: " + "[" * 5000 + "]" * 5000 + "\n")
    files["fifo"] = folder / "fifo.yaml"
    os.mkfifo(files["fifo"])
    files["zero"] = "/dev/zero"
    return files


def _run_all(commands: dict, domain: int) -> dict:
    env = ros_env(domain)
    running = {key: subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
               for key, cmd in commands.items()}
    results = {}
    try:
        for key, process in running.items():
            out, err = process.communicate(timeout=TIMEOUT_S)
            results[key] = (process.returncode, out, err)
    finally:
        for process in running.values():
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
    return results


def _one_fatal_line(result, key):
    code, out, err = result
    lines = [line for line in (out + err).splitlines() if line.strip()]
    assert code == 2, (key, out, err)
    assert len(lines) == 1 and lines[0].startswith("[FATAL]"), (key, out, err)
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("node", NODES)
def test_arguments_rcl_cannot_parse_are_one_fatal_line(node):
    bad = {"empty value": ["-p", "seed:="], "unclosed list": ["-p", "seed:=[1, 2"],
           "unknown flag": ["--bogus-flag"], "trailing remap": ["-r"],
           "bad remap": ["-r", "::="], "bad log level": ["--log-level", "shouting"]}
    commands = {key: node_command(node) + args for key, args in bad.items()}
    for key, result in _run_all(commands, free_domain()).items():
        line = _one_fatal_line(result, key)
        assert "cannot start" in line and ", at /" not in line


@pytest.mark.parametrize("node", NODES)
def test_a_scenario_that_fails_validation_is_one_line_from_every_node(node, tmp_path):
    files = _bad_scenarios(tmp_path)
    commands = {key: node_command(node, f"scenario:={path}") for key, path in files.items()}
    for key, result in _run_all(commands, free_domain()).items():
        line = _one_fatal_line(result, key)
        assert str(files[key]) in line


@pytest.fixture
def mission_groups(tmp_path):
    """A private domain with an observer, and node groups that are always torn down."""
    domain = free_domain()
    groups = []

    def group(name):
        folder = tmp_path / name
        folder.mkdir()
        groups.append(NodeGroup(domain, folder))
        return groups[-1]

    scenario_file = tmp_path / "tiny.yaml"
    scenario_file.write_text(yaml.safe_dump(TINY))
    model = MissionModel(load_scenario(scenario_file))
    with Observing(domain, model) as (observer, _):
        try:
            yield observer, group, scenario_file, model
        finally:
            for g in groups:
                g.stop()
            for g in groups:
                for node in g.nodes:
                    assert not group_alive(node.process.pid), node.name


def _start_sim_and_channel(observer, group, scenario_file, step_period_s):
    sim = group("sim").start("uav_sim_node", {"scenario": scenario_file,
                                              "step_period_s": step_period_s})
    wait_for(lambda: observer.states and observer.matched("/uav/state"), TIMEOUT_S,
             "the simulator")
    channel = group("channel").start("channel_node", {"scenario": scenario_file,
                                                      "expected": True})
    wait_for(lambda: observer.matched("/sum_rate"), TIMEOUT_S, "the channel")
    return sim, channel


def _tally_line(node):
    match = re.search(r"mission done: collected ([0-9.]+) bit/Hz over (\d+) steps(.*?);",
                      node.output())
    return (float(match.group(1)), int(match.group(2)), match.group(3)) if match else None


def test_a_second_policy_on_the_mission_makes_both_refuse_until_it_is_gone(mission_groups,
                                                                           tmp_path):
    """Two commanders: neither answers a state twice; with one left, the mission is its own."""
    observer, group, _, _ = mission_groups
    # A long mission: a landing spot at the start and weights that prefer to stay (rest).
    data = yaml.safe_load(resolve_scenario_path(PAPER).read_text())
    data["landing_spots_m"].append([0, 0])
    scenario_file = tmp_path / "rest_at_start.yaml"
    scenario_file.write_text(yaml.safe_dump(data))
    model = MissionModel(load_scenario(scenario_file))
    observer.model = model
    # 0.2 s a step: the mission (about 250 steps) outlasts the second policy's start-up
    # (loading torch) on a loaded machine, so the second joins while it is flown.
    sim, _ = _start_sim_and_channel(observer, group, scenario_file, step_period_s=0.2)
    weights = make_weights(tmp_path / "w.pt", str(scenario_file), prefer=0)
    params = {"scenario": scenario_file, "weights": weights, "min_subscribers": 2,
              "state_timeout_s": 600.0}
    first = group("first").start("policy_node", params)
    wait_for(lambda: len(observer.states) >= 4, TIMEOUT_S, "the mission under way")
    second_group = group("second")
    second = second_group.start("policy_node", params)
    wait_for(lambda: "another commander" in first.output() or observer.done, 2 * TIMEOUT_S,
             "the first's refusal")
    wait_for(lambda: "another commander" in second.output(), TIMEOUT_S, "the second's refusal")
    assert "ERROR" in first.output() and "ERROR" in second.output()
    assert not observer.done
    # Commands never outnumber the states they answer: no state was answered twice. The
    # observer's executor may take a command before the state it led to, so wait for it.
    wait_for(lambda: len(observer.commands) <= len(observer.states), TIMEOUT_S,
             "a state for every command (none answered twice)")
    second_group.stop()
    wait_for(lambda: "commanding again" in first.output(), TIMEOUT_S, "the first's return")
    wait_for(lambda: observer.done and _tally_line(first), 2 * TIMEOUT_S,
             "the end of the mission")
    policy = QPolicy.load(weights, model.scenario)
    reference = fly(model, policy.act)
    result, _, _ = observer.result()
    assert result.trajectory == reference.trajectory and result.returned
    assert len(observer.commands) == reference.steps
    assert "ignored /uav/cmd" not in sim.output()


def test_a_channel_restart_mid_mission_keeps_the_tally_right(mission_groups, tmp_path):
    """Kill -9 channel_node and start it again: the tally is the trajectory's, or says so."""
    observer, group, _, _ = mission_groups
    model = MissionModel(load_scenario(PAPER))
    observer.model = model
    scenario_file = resolve_scenario_path(PAPER)
    _, channel = _start_sim_and_channel(observer, group, scenario_file, step_period_s=0.25)
    weights = make_weights(tmp_path / "w.pt", PAPER, seed=4)
    policy_node = group("policy").start("policy_node", {
        "scenario": scenario_file, "weights": weights, "min_subscribers": 2,
        "state_timeout_s": 600.0, "tally_wait_s": 3.0})
    wait_for(lambda: len(observer.states) >= 6, TIMEOUT_S, "the mission under way")
    os.killpg(channel.process.pid, signal.SIGKILL)
    channel.process.wait(timeout=TIMEOUT_S)
    group("channel_again").start("channel_node", {"scenario": scenario_file,
                                                  "expected": True})
    wait_for(lambda: observer.done and _tally_line(policy_node), 2 * TIMEOUT_S,
             "the policy's tally")
    assert len(observer.states) > 20   # the mission went on well after the restart
    collected, steps, gap = _tally_line(policy_node)
    _, flown, _ = observer.result()   # expected data of the flown trajectory
    assert "restarted during the mission" in policy_node.output()
    assert collected <= flown * (1 + 1e-6)
    if "INCOMPLETE" in gap:
        assert "INCOMPLETE" in policy_node.output() and steps < len(observer.states) - 1
    else:
        assert abs(collected - flown) <= 1e-6 * flown
        assert steps == len(observer.states) - 1


def test_policy_node_refuses_weights_that_load_but_cannot_fly(tmp_path):
    """NaN, infinite or wrongly shaped weights: one line and exit 2 before any command."""
    import torch

    from uav_ls_rl.policy import QNetwork, save_policy

    scenario = load_scenario(PAPER)
    model = MissionModel(scenario)
    meta = {"scenario_hash": scenario.content_hash, "scenario_name": scenario.name,
            "encoding": "onehot"}
    cases = {}
    for name, value, actions in (("nan", float("nan"), 9), ("inf", float("inf"), 9),
                                 ("five_actions", None, 5), ("ten_actions", None, 10)):
        network = QNetwork(model.num_points + 2, (16,), actions)
        if value is not None:
            with torch.no_grad():
                network.layers[-1].bias.fill_(value)
        path = tmp_path / f"{name}.pt"
        save_policy(path, network, meta)
        cases[name] = node_command("policy_node", f"scenario:={PAPER}", f"weights:={path}")
    for key, result in _run_all(cases, free_domain()).items():
        line = _one_fatal_line(result, key)
        assert "corrupt weights file" in line
        assert ("NaN or infinite" in line) == (key in ("nan", "inf"))
