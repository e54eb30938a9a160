# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A fleet over DDS: point reservations (in the core and racing on the service) and the demo."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from nodes_support import free_domain, node_command, NodeGroup, REPO, run_node, wait_for
from uav_ls_rl.fleet import FleetModel, fly_fleet, separated
from uav_ls_rl.fleet_deciders import decider_for, plan, PlanFollower
from uav_ls_rl.fleet_reservation import Request, Reservations
from uav_ls_rl.fleet_steps import FleetSteps
from uav_ls_rl.scenario import fleet_from_dict, load_fleet

FLEET_TWO = REPO / "test" / "fleet_two.yaml"
#: Two UAVs side by side on a 3 x 3 grid with batteries for many flying steps.
RACE = {"name": "race", "grid": {"size_m": 200, "cell_m": 100},
        "uavs": [{"start_m": [0, 0], "final_m": [200, 200], "altitude_m": 40,
                  "speed_mps": 12.5, "battery_wh": 20, "flight_power_w": 400,
                  "comm_power_w": 40},
                 {"start_m": [200, 0], "final_m": [0, 200], "altitude_m": 40,
                  "speed_mps": 12.5, "battery_wh": 20, "flight_power_w": 400,
                  "comm_power_w": 40}],
        "channel": {"cell_edge_snr_db": 10}, "users_m": [[100, 100]],
        "landing_spots_m": [[100, 100]]}


def race_model() -> FleetModel:
    return FleetModel(fleet_from_dict(RACE))


def action_to(model, u: int, point: int, target: int) -> int:
    """The action that takes UAV ``u`` from ``point`` to ``target``."""
    hits = np.flatnonzero((model.models[u].next_point[point] == target)
                          & ~model.models[u].off_grid[point])
    return int(hits[0])


def test_the_planned_mission_is_granted_move_by_move():
    """Replaying the plan through the reservations grants every move and ends every UAV."""
    model = FleetModel(load_fleet(FLEET_TWO))
    planned = plan(model, "priority")
    reservations = Reservations(model)
    step = iter(range(1, 1000))

    def through_reservations(points, spent, active):
        t = next(step)
        joint = PlanFollower(model, planned).act(points, spent, active)
        for u in np.flatnonzero(active):
            grant = reservations.reserve(Request(int(u), t, int(points[u]), int(spent[u]),
                                                 int(joint[u])))
            assert grant.granted, grant.reason
        return joint

    flown = fly_fleet(model, through_reservations)
    assert flown.returned and flown.collected_data == planned.collected_data
    assert all(done is not None for done in reservations.done_at)


def test_the_plan_follower_flies_the_joint_optimum_and_refuses_a_state_off_the_plan():
    """``planner joint``: fly_fleet of the follower is the exact optimum; off the plan, none."""
    from uav_ls_rl.errors import UserError
    from uav_ls_rl.fleet_planner import optimal_fleet_mission
    model = FleetModel(load_fleet(FLEET_TWO))
    follower = decider_for(model, "joint")
    assert fly_fleet(model, follower.act).collected_data == pytest.approx(
        optimal_fleet_mission(model)[0].collected_data, rel=1e-12)
    with pytest.raises(ValueError, match="not on the plan"):
        follower.act(np.array([12, 4]), np.array([0, 0]), np.array([True, True]))
    with pytest.raises(UserError, match="planner 'best'"):
        decider_for(model, "best")


def test_reservations_refuse_a_held_point_a_swap_and_a_done_uavs_point():
    """A point after a step holds one UAV; no two swap; a done UAV holds its point after."""
    model = race_model()
    r = Reservations(model)
    east = action_to(model, 0, 0, 1)
    west = action_to(model, 1, 2, 1)
    assert r.reserve(Request(0, 1, 0, 0, east)).granted
    refused = r.reserve(Request(1, 1, 2, 0, west))
    assert not refused.granted and "held by uav 1" in refused.reason
    assert r.reserve(Request(1, 1, 2, 0, 0)).granted            # it stays instead
    spent = int(model.models[0].step(0, 0, east)[1])
    # step 2: uav 1 from point 1 to point 2 while uav 2 goes from 2 to 1: a swap
    assert r.reserve(Request(0, 2, 1, spent, action_to(model, 0, 1, 2))).granted
    swap = r.reserve(Request(1, 2, 2, spent, action_to(model, 1, 2, 1)))
    assert not swap.granted and "other way" in swap.reason
    wrong = r.reserve(Request(1, 2, 5, spent, 0))
    assert not wrong.granted and "not 5" in wrong.reason


def test_the_fleets_steps_wait_for_every_uav_and_keep_a_done_one_in_place():
    """Step t exists once each UAV reported it or was done before; done ones do not act."""
    steps = FleetSteps(2)
    steps.add(0, 0, 3, 0, False)
    assert steps.at(0) is None
    steps.add(1, 0, 5, 0, False)
    assert steps.at(0).points.tolist() == [3, 5]
    steps.add(0, 1, 4, 9, True)
    assert steps.at(1) is None
    steps.add(1, 1, 6, 9, False)
    steps.add(1, 2, 7, 18, False)
    two = steps.at(2)
    assert two.points.tolist() == [4, 7] and two.acted.tolist() == [False, True]
    assert two.done.tolist() == [True, False] and not steps.over


def _service_client(domain: int):
    """A node with two clients of the service, on ``domain`` in this process."""
    from rcl_interfaces.srv import SetParametersAtomically

    from uav_ls_rl.nodes.fleet_wire import RESERVE_SERVICE
    from uav_ls_rl.nodes.harness import init_ros
    context = init_ros(domain)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node("race_clients", context=context)
    clients = [node.create_client(SetParametersAtomically, RESERVE_SERVICE) for _ in range(2)]
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return context, node, clients, executor


def _ask_at_once(executor, clients, requests, timeout=30.0):
    """Send both requests before either is answered; return both answers."""
    from uav_ls_rl.nodes.fleet_wire import request_to_srv
    futures = [c.call_async(request_to_srv(r)) for c, r in zip(clients, requests)]
    deadline = time.monotonic() + timeout
    while not all(f.done() for f in futures):
        assert time.monotonic() < deadline, "the reservation service did not answer"
        executor.spin_once(timeout_sec=0.05)
    return [f.result().result for f in futures]


def test_two_policies_racing_for_one_point_over_dds_exactly_one_gets_it(tmp_path):
    """reservation_node as a process: at each step both UAVs ask at once for one point."""
    import rclpy

    from uav_ls_rl.nodes.fleet_wire import request_to_srv
    model = race_model()
    scenario = tmp_path / "race.yaml"
    import yaml
    scenario.write_text(yaml.safe_dump(RACE))
    domain = free_domain()
    with NodeGroup(domain, tmp_path) as group:
        node_proc = group.start("reservation_node", {"scenario": scenario})
        context, node, clients, executor = _service_client(domain)
        try:
            wait_for(lambda: all(c.service_is_ready() for c in clients), 60,
                     "the reservation service")
            points, spent = [0, 2], [0, 0]
            for step in range(1, 7):
                common = [q for q in range(model.num_points) if q not in points and all(
                    np.any((m.next_point[p] == q) & ~m.off_grid[p])
                    for m, p in zip(model.models, points))]
                assert common, f"no common neighbour of {points}"
                q = common[step % len(common)]
                asks = [Request(u, step, points[u], spent[u], action_to(model, u, points[u], q))
                        for u in range(2)]
                answers = _ask_at_once(executor, clients, asks if step % 2 else asks[::-1])
                if step % 2 == 0:
                    answers = answers[::-1]
                granted = [a.successful for a in answers]
                assert granted.count(True) == 1, (step, [a.reason for a in answers])
                winner = granted.index(True)
                loser = 1 - winner
                stay_here = Request(loser, step, points[loser], spent[loser], 0)
                stay = _ask_at_once(executor, clients[:1], [stay_here])[0]
                assert stay.successful, stay.reason
                before = list(points)
                for u, action in ((winner, asks[winner].action), (loser, 0)):
                    nxt, cost, _, _ = model.models[u].step(points[u], spent[u], action)
                    points[u], spent[u] = int(nxt), int(cost)
                assert separated(np.array(before), np.array(points))
            bad = request_to_srv(Request(0, 7, points[0], spent[0], 0))
            bad.parameters = bad.parameters[:3]
            future = clients[0].call_async(bad)
            while not future.done():
                executor.spin_once(timeout_sec=0.05)
            assert not future.result().result.successful
            assert "integer parameters" in future.result().result.reason
            assert node_proc.process.poll() is None, "a malformed request stopped the node"
        finally:
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    assert "refused a malformed reservation" in node_proc.output()


def _figures(out: str) -> dict[str, float]:
    found = {f"uav{u}": float(v) for u, v in re.findall(r"uav(\d)\s+collected\s+([\d.]+)", out)}
    found["fleet"] = float(re.search(r"fleet collected data\s+([\d.]+)", out).group(1))
    return found


@pytest.mark.parametrize("planner", [None, "joint"])
def test_fleet_demo_flies_the_plan_over_dds_with_separation_held(tmp_path, planner):
    """``demo --scenario FLEET.yaml [--planner]``: tallies equal ``fly_fleet`` of the plan.

    Its ``--report`` file holds the printed tallies.
    """
    model = FleetModel(load_fleet(FLEET_TWO))
    reference = fly_fleet(model, decider_for(model, planner or "priority").act)
    out_png = tmp_path / "fleet.png"
    report = tmp_path / "fleet.json"
    proc = subprocess.run(
        [sys.executable, "-m", "uav_ls_rl.cli", "demo", "--scenario", str(FLEET_TWO),
         "--domain-id", str(free_domain()), "--out", str(out_png), "--timeout", "240",
         "--report", str(report), *(["--planner", planner] if planner else [])],
        capture_output=True, text=True, timeout=300)
    assert f"of the same {planner or 'priority'} plan" in proc.stdout
    assert proc.returncode == 0, proc.stdout + proc.stderr
    figures = _figures(proc.stdout)
    assert figures["fleet"] == pytest.approx(reference.collected_data, rel=1e-6)
    for u, uav in enumerate(reference.uavs):
        assert figures[f"uav{u + 1}"] == pytest.approx(uav.collected_data, rel=1e-6)
    assert f"held at all {reference.steps} joint steps" in proc.stdout
    assert proc.stdout.count("returned yes") == model.size
    assert out_png.stat().st_size > 0
    written = json.loads(report.read_text())
    assert {"fleet": f"{written['collected_data']:.3f}",
            **{f"uav{u + 1}": f"{uav['collected_data']:.3f}"
               for u, uav in enumerate(written["uavs"])}} == {
        k: f"{v:.3f}" for k, v in figures.items()}
    assert written["separation_checked_steps"] == reference.steps
    assert written["separation_broken_steps"] == [] and written["tally_matches"] is True
    assert written["in_process"]["collected_data"] == pytest.approx(reference.collected_data)


@pytest.fixture(scope="module")
def learned_fleet(tmp_path_factory):
    """Fleet weights of ``fleet_two``, trained to its joint optimum (some 600 missions)."""
    out = tmp_path_factory.mktemp("learned_fleet") / "run"
    train = subprocess.run(
        [sys.executable, "-m", "uav_ls_rl.cli", "train", "--scenario", str(FLEET_TWO), "--out",
         str(out), "--episodes", "4000", "--stop-ratio", "1.0", "--no-progress"],
        capture_output=True, text=True, timeout=600)
    assert train.returncode == 0, train.stdout + train.stderr
    return FLEET_TWO, out


def test_fleet_demo_flies_learned_weights_with_the_tally_of_evaluate(learned_fleet, tmp_path):
    """``demo --scenario FLEET --weights W``: each UAV's tally over DDS is ``evaluate``'s."""
    scenario, weights = learned_fleet
    cli = [sys.executable, "-m", "uav_ls_rl.cli"]
    evaluate = subprocess.run(cli + ["evaluate", "--scenario", str(scenario), "--weights",
                                     str(weights), "--json"],
                              capture_output=True, text=True, timeout=300)
    assert evaluate.returncode == 0, evaluate.stderr
    expected = json.loads(evaluate.stdout)
    assert expected["returned"] and expected["kind"] == "fleet"
    proc = subprocess.run(
        cli + ["demo", "--scenario", str(scenario), "--weights", str(weights),
               "--domain-id", str(free_domain()), "--out", str(tmp_path / "fleet.png"),
               "--timeout", "240"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    figures = _figures(proc.stdout)
    assert figures["fleet"] == pytest.approx(expected["collected_data"], rel=1e-6)
    for u, uav in enumerate(expected["uavs"]):
        assert figures[f"uav{u + 1}"] == pytest.approx(uav["collected_data"], rel=1e-6)
        assert f"uav{u + 1}  collected {uav['collected_data']:10.3f} bit/Hz over " \
               f"{uav['steps']} steps" in proc.stdout
    assert f"held at all {expected['steps']} joint steps" in proc.stdout
    assert "evaluate's greedy mission of" in proc.stdout
    assert proc.stdout.count("returned yes") == 2
    landed = re.findall(r"over \d+ steps, (\d+) landed", proc.stdout)
    assert landed == [str(uav["landed_steps"]) for uav in expected["uavs"]]


def test_fleet_policy_node_refuses_single_uav_weights_and_another_fleets(learned_fleet,
                                                                         tmp_path):
    """``weights:=`` of one UAV or of another fleet: one ``[FATAL]`` line, exit 2."""
    from uav_ls_rl.policy import QNetwork, save_policy
    single = tmp_path / "single.pt"
    save_policy(single, QNetwork(27, (8,)), {"scenario_hash": "0" * 64, "encoding": "onehot",
                                             "shield": True})
    import yaml
    from test_fleet_learn import CROSSING
    crossing = tmp_path / "crossing.yaml"
    crossing.write_text(yaml.safe_dump(CROSSING))
    _, weights = learned_fleet
    for scenario, path, message in [
            (FLEET_TWO, single, "single-UAV weights; scenario 'fleet_two' is a fleet of 2"),
            (crossing, weights, "weights were trained for scenario 'fleet_two'")]:
        run = run_node(node_command("fleet_policy_node", f"scenario:={scenario}", "uav:=1",
                                    f"weights:={path}"), free_domain())
        assert run.returncode == 2, run.stdout + run.stderr
        fatal = [line for line in run.stderr.splitlines() if "[FATAL]" in line]
        assert len(fatal) == 1 and message in fatal[0], run.stderr
        assert "Traceback" not in run.stderr


def test_the_learned_decider_is_the_policy_and_refuses_a_done_uav_it_does_not_see():
    """The adapter flies ``FleetPolicy.mission()``; ``active`` must agree with the batteries."""
    from test_fleet_learn import CROSSING

    from uav_ls_rl.fleet_deciders import LearnedDecider
    from uav_ls_rl.fleet_env import FleetObservation
    from uav_ls_rl.fleet_learn import FleetPolicy
    from uav_ls_rl.policy import QNetwork
    import torch
    torch.manual_seed(0)
    model = FleetModel(fleet_from_dict(CROSSING))
    policy = FleetPolicy(QNetwork(FleetObservation(model).obs_size, (8,)), model, {})
    decider = LearnedDecider(policy)
    flown = fly_fleet(model, decider.act)
    mission = policy.mission()
    assert flown.collected_data == mission.collected_data
    assert [u.actions for u in flown.uavs] == [u.actions for u in mission.uavs]
    with pytest.raises(ValueError, match="done UAVs"):
        decider.act(model.starts, np.zeros(2, dtype=np.int64), np.array([True, False]))


def test_fleet_demo_refuses_one_uav_options():
    """Options of the one-UAV demo are refused in one line, exit 2, before any node starts."""
    proc = subprocess.run(
        [sys.executable, "-m", "uav_ls_rl.cli", "demo", "--scenario", str(FLEET_TWO),
         "--no-shield"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "--no-shield applies to a one-UAV demo" in proc.stderr
    assert "Traceback" not in proc.stderr and "starting" not in proc.stdout


@pytest.mark.parametrize("name, params, message", [
    ("fleet_policy_node", ("uav:=1", "planner:=greedy"), "planner 'greedy': must be one of"),
    ("fleet_policy_node", ("uav:=3",), "uav 3: scenario 'fleet_two' has 2 UAVs"),
    ("uav_sim_node", ("uav:=3",), "uav 3: scenario 'fleet_two' has 2 UAV(s)"),
    ("uav_sim_node", (), "a fleet of 2 UAVs; this command flies one UAV (a fleet flies with"),
    ("reservation_node", ("uavs:=3",), "uavs 3: scenario 'fleet_two' flies 2 UAV(s)"),
    ("fleet_channel_node", ("uavs:=1",), "uavs 1: scenario 'fleet_two' flies 2 UAV(s)"),
])
def test_fleet_nodes_refuse_a_bad_uav_planner_or_size_in_one_line(name, params, message):
    """Exit 2 with one ``[FATAL]`` line, no traceback."""
    run = run_node(node_command(name, f"scenario:={FLEET_TWO}", *params), free_domain())
    assert run.returncode == 2, run.stdout + run.stderr
    fatal = [line for line in run.stderr.splitlines() if "[FATAL]" in line]
    assert len(fatal) == 1 and message in fatal[0], run.stderr
    assert "Traceback" not in run.stderr


def test_fleet_channel_drops_a_malformed_state_and_answers_the_next_step(tmp_path):
    """A state off the grid is logged and dropped; the joint step is answered once complete."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from uav_ls_rl.mission import UavState
    from uav_ls_rl.nodes.harness import init_ros
    from uav_ls_rl.nodes.messages import answer_from_msg, state_to_msg
    model = FleetModel(load_fleet(FLEET_TWO))
    domain = free_domain()
    latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with NodeGroup(domain, tmp_path) as group:
        channel = group.start("fleet_channel_node", {"scenario": FLEET_TWO, "expected": True})
        context = init_ros(domain)
        node = rclpy.create_node("fake_fleet", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            pubs = [node.create_publisher(Float64MultiArray, f"/uav{u + 1}/uav/state", latched)
                    for u in range(2)]
            answers = []
            node.create_subscription(Float64MultiArray, "/fleet/step_sum_rate",
                                     lambda m: answers.append(answer_from_msg(m)), 10)

            def spin_until(condition, what):
                deadline = time.monotonic() + 60
                while not condition():
                    assert time.monotonic() < deadline, what
                    executor.spin_once(timeout_sec=0.05)

            spin_until(lambda: all(p.get_subscription_count() for p in pubs)
                       and node.count_publishers("/fleet/step_sum_rate"), "the channel")
            full = [model.models[u].energy.remaining_j(0) / 3600 for u in range(2)]
            # step 1: uav1 at (100, 100) and uav2 at (300, 100), uav2's first report off-grid
            pubs[0].publish(state_to_msg(UavState(100.0, 100.0, full[0] - 0.9, False, False,
                                                  False, 1)))
            pubs[1].publish(state_to_msg(UavState(333.0, 100.0, full[1] - 0.9, False, False,
                                                  False, 1)))
            spin_until(lambda: "dropped /uav2/uav/state" in channel.output(), "the drop")
            assert answers == []
            pubs[1].publish(state_to_msg(UavState(300.0, 100.0, full[1] - 0.9, False, False,
                                                  False, 1)))
            spin_until(lambda: answers, "the answer of step 1")
            points = np.array([model.models[0].index_of((100, 100)),
                               model.models[1].index_of((300, 100))])
            expected = float(model.collected(points, np.ones(2, dtype=bool))) / model.step_s
            assert answers[0].step == 1
            assert answers[0].sum_rate == pytest.approx(expected, rel=1e-12)
            assert channel.process.poll() is None
        finally:
            node.destroy_node()
            rclpy.try_shutdown(context=context)


def test_the_fleet_channel_warns_of_another_channel_and_foreign_sum_rate_publishers(tmp_path):
    """Another run answering on ``/uav2/step_sum_rate``, a stray ``/fleet/sum_rate`` publisher."""
    from std_msgs.msg import Float64, Float64MultiArray

    from uav_ls_rl.nodes.common import RELIABLE
    from uav_ls_rl.nodes.fleet_observer import FleetObserving
    from uav_ls_rl.nodes.fleet_wire import FLEET_ANSWERS, FLEET_SUM_RATE
    from uav_ls_rl.nodes.messages import Answer, answer_to_msg
    model = FleetModel(load_fleet(FLEET_TWO))
    domain = free_domain()
    with FleetObserving(domain, model) as observer, NodeGroup(domain, tmp_path) as group:
        channel = group.start("fleet_channel_node", {"scenario": FLEET_TWO, "expected": True})
        wait_for(lambda: observer.matched(FLEET_ANSWERS), 60, "the fleet channel")
        assert "another publisher" not in channel.output()
        answers = observer.create_publisher(Float64MultiArray, "/uav2/step_sum_rate", RELIABLE)
        stray = observer.create_publisher(Float64, FLEET_SUM_RATE, RELIABLE)
        wait_for(lambda: answers.get_subscription_count() >= 2, 60, "the channel's watch")
        answers.publish(answer_to_msg(Answer(1, 50.0, 12345)))
        stray.publish(Float64(data=1e6))
        wait_for(lambda: "another publisher answers on /uav2/step_sum_rate (channel 12345)"
                 in channel.output() and "1 other publisher(s) on /fleet/sum_rate"
                 in channel.output(), 60, "both warnings")
        assert "/uav1/sum_rate" not in channel.output()   # its own publishers are no stray
        assert channel.process.poll() is None
