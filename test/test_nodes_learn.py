# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``policy_node -p learn:=true`` over DDS: missions in a row, adapting to the true world."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

from conftest import write_scenario
from nodes_support import free_domain
from test_adapt import NOMINAL, TRUE, untrained_weights

from uav_ls_rl.policy import QPolicy
from uav_ls_rl.scenario import scenario_from_dict
from uav_ls_rl.adapt.world import World, fly_mission

MISSIONS = 3


def test_policy_node_learns_across_missions_and_saves_its_weights(tmp_path):
    nominal = write_scenario(tmp_path, NOMINAL, "nominal.yaml")
    true = write_scenario(tmp_path, TRUE, "true.yaml")
    weights = untrained_weights(tmp_path / "w.pt", scenario_from_dict(NOMINAL))
    saved = tmp_path / "adapted" / "policy.pt"
    process = subprocess.Popen(
        [sys.executable, "-m", "uav_ls_rl.cli", "demo", "--learn", "--scenario", str(nominal),
         "--world", str(true), "--weights", str(weights), "--missions", str(MISSIONS),
         "--seed", "1", "--save-weights", str(saved), "--json",
         "--report", str(tmp_path / "learn.json"), "--domain-id", str(free_domain()),
         "--timeout", "300"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
        start_new_session=True)
    try:
        out, err = process.communicate(timeout=360)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    assert process.returncode == 0, err
    result = json.loads(out)
    assert json.loads((tmp_path / "learn.json").read_text()) == result   # --report
    missions = result["missions"]
    assert [m["mission"] for m in missions] == list(range(1, MISSIONS + 1))
    assert all(m["returned"] for m in missions)          # the shield holds on every mission
    # Each mission's line is the message of policy_node's report (~/mission_report).
    assert all(re.match(r"collected [\d.]+ bit/Hz over \d+ steps", m["policy_node"])
               for m in missions), missions
    assert [(m["mission_report"]["mission"], m["mission_report"]["learning"])
            for m in missions] == [(str(k), "adapted") for k in range(1, MISSIONS + 1)]
    # Mission 1 flies the prior's plan, re-planned as the rates arrive: not the untrained
    # weights' mission.
    world = World(scenario_from_dict(TRUE))
    first = fly_mission(world, QPolicy.load(weights, scenario_from_dict(NOMINAL)).act)
    assert first.ratio < 0.5 and missions[0]["ratio"] > first.ratio + 0.3
    # Learning from the measured rates carried into the next missions and the saved weights.
    # The node decides in a state once its rate has come, as adapt does: deciding before it,
    # mission 1 flies through the shadow beside the spot the truth rests on and every later
    # mission settles at 89.5% of the optimum.
    assert max(m["ratio"] for m in missions[1:]) >= 0.95
    adapted = QPolicy.load(saved, scenario_from_dict(NOMINAL))
    assert adapted.metadata["adapted"]["missions"] == MISSIONS
    assert result["final"]["ratio"] == fly_mission(world, adapted.act).ratio >= 0.95


def test_start_mission_is_refused_while_a_mission_is_flown(tmp_path):
    from std_srvs.srv import Trigger

    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.nodes.harness import NodeGroup, Observing, wait_until

    nominal = write_scenario(tmp_path, NOMINAL, "nominal.yaml")
    model = MissionModel(scenario_from_dict(NOMINAL))
    domain = free_domain()
    with Observing(domain, model) as (observer, _):
        client = observer.create_client(Trigger, "/uav_sim_node/start_mission")
        with NodeGroup(domain, tmp_path) as group:
            group.start("uav_sim_node", {"scenario": nominal})
            deadline = time.monotonic() + 60
            wait_until(group, deadline, "the simulator's first state", lambda: observer.states)
            assert client.wait_for_service(timeout_sec=30.0)
            future = client.call_async(Trigger.Request())
            wait_until(group, deadline, "an answer", future.done)
    assert future.result().success is False
    assert "still being flown" in future.result().message
    assert len(observer.states) == 1 and observer.states[0][1].battery_wh == NOMINAL["uav"][
        "battery_wh"]
