# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``launch/mission.launch.py`` and ``launch/flight.launch.py`` run by the real launch system.

Each launch runs as ``ros2 launch uav_ls_rl FILE ...`` runs it (``launch_support``): the
package built with colcon, a ``LaunchService`` including the installed file, a private
ROS domain, SIGINT at the end. A mission on the paper's Fig. 3 scenario flies to its end
with the tally of ``uav-ls-rl evaluate``, in the namespace given; a params file's values
stand unless the launch line sets them; a launch file including the mission keeps its own
arguments; unknown arguments and bad values stop the launch with one line; a broken copy
of the launch file fails the same mission check; the launcher refuses a bad command line.
``test_sitl`` flies ``flight.launch.py`` on ArduCopter SITL.
"""

from __future__ import annotations

import re

import pytest
import yaml

from launch_support import Launched, run_launch, run_launcher, shipped_params, skip_reason
from nodes_support import CONTRACT, free_domain, named_endpoints, REPO
from test_launch_file import module_constant
from sitl_support import evaluate_figure
from uav_ls_rl.mission import MissionModel
from uav_ls_rl.nodes.harness import Observing
from uav_ls_rl.scenario import load_scenario

pytestmark = pytest.mark.skipif(skip_reason() is not None, reason=str(skip_reason()))

SCENARIO = "paper_fig3_snr10"
NODES = ("uav_sim_node", "channel_node", "policy_node")


def fly_launched(install, log_dir, launch_file: str, *arguments: str):
    """Launch a mission, wait for its end, Ctrl-C; the policy's tally, the states, the graph.

    ``AssertionError`` when the launch fails, a process dies or the mission does not end.
    """
    domain = free_domain()
    model = MissionModel(load_scenario(SCENARIO))
    given = dict(argument.split(":=", 1) for argument in arguments)
    ns = f"/{given['namespace']}" if given.get("namespace") else ""
    with Observing(domain, model, namespace=ns) as (observer, _), \
            Launched(install, domain, log_dir, launch_file, *arguments) as launched:
        launched.wait_for(lambda: observer.done, 120, "the done state")
        tally = launched.wait_for(lambda: re.search(
            r"mission done: collected ([\d.]+) bit/Hz over (\d+) steps(.*)$",
            launched.output(), re.M), 30, "the policy's tally")
        publishers = {topic: launched.wait_for(
            lambda: named_endpoints(observer.get_publishers_info_by_topic(ns + topic)), 10,
            f"a named publisher of {ns + topic}") for topic in CONTRACT}
        root = {topic: observer.count_publishers(topic) for topic in CONTRACT} if ns else {}
        code = launched.interrupt()
        output = launched.output()
    return dict(collected=float(tally.group(1)), steps=int(tally.group(2)),
                rest=tally.group(3), states=[s for _, s in observer.states],
                publishers=publishers, root=root, code=code, output=output)


def test_mission_in_a_namespace_flies_to_its_end_with_the_tally_of_evaluate(install, tmp_path):
    """``namespace:=uav1 expected:=true``: evaluate's figure, every topic under ``/uav1``."""
    mission = fly_launched(install, tmp_path, "mission.launch.py", "namespace:=uav1",
                           "expected:=true")
    figure = evaluate_figure(SCENARIO)
    assert mission["collected"] == pytest.approx(figure["collected_data"], abs=1e-6)
    assert mission["steps"] == figure["steps"] and "INCOMPLETE" not in mission["rest"]
    # the last state (latched: the observer has it even if it joined after the first)
    last = mission["states"][-1]
    assert last.done and (last.x_m, last.y_m) == (1000.0, 1000.0)
    for topic, infos in mission["publishers"].items():
        assert {info.node_namespace for info in infos} == {"/uav1"}, topic
    assert mission["root"] == {topic: 0 for topic in CONTRACT}
    # Ctrl-C: the launch and each node end cleanly
    assert mission["code"] == 0, mission["output"][-2000:]
    for name in NODES:
        assert re.search(rf"\[{name}-\d\]: process has finished cleanly", mission["output"]), name
    assert "Traceback" not in mission["output"]


@pytest.mark.parametrize("namespace", ["", "uav1"])
def test_params_file_values_stand_unless_the_launch_line_sets_them(install, tmp_path, namespace):
    """A user's params file governs every parameter the launch line leaves unset.

    In a namespace too: the file's sections are keyed for any namespace. ``sigterm_timeout``
    is launch's own setting, which every launch file takes.
    """
    params = shipped_params(install)
    edits = {"uav_sim_node": {"step_period_s": 0.05, "frame_id": "world"},
             "channel_node": {"seed": 7, "expected": True},
             "policy_node": {"shield": False, "state_timeout_s": 9.0, "frame_id": "world"}}
    for node, values in edits.items():
        params[f"/**/{node}"]["ros__parameters"].update(values)
    params_file = tmp_path / "my_params.yaml"
    params_file.write_text(yaml.safe_dump(params))
    line = {"channel_node": {"seed": 3}, "policy_node": {"frame_id": "odom"},
            "uav_sim_node": {"frame_id": "odom"}}
    domain = free_domain()
    model = MissionModel(load_scenario(SCENARIO))
    prefix = f"/{namespace}" if namespace else ""
    with Observing(domain, model, topics=["uav/state"],
                   namespace=namespace) as (observer, context), \
            Launched(install, domain, tmp_path, "mission.launch.py",
                     f"params_file:={params_file}", "seed:=3", "frame_id:=odom",
                     *([f"namespace:={namespace}"] if namespace else []),
                     "sigterm_timeout:=20") as launched:
        for node, values in edits.items():
            wanted = {**values, **line.get(node, {})}
            assert launched.parameters(context, f"{prefix}/{node}", wanted) == wanted, node
        assert launched.interrupt() == 0


@pytest.mark.parametrize("launch_file, argument, message", [
    ("mission.launch.py", "scenaro:=paper_fig3_snr10", "no launch argument 'scenaro'"),
    ("mission.launch.py", "seed:=abc", "seed:=abc is not an integer"),
    ("mission.launch.py", "expected:=yes", "expected:=yes is not true or false"),
    ("flight.launch.py", "altitude_m:=high", "altitude_m:=high is not a number"),
    ("flight.launch.py", "heartbeat_timeout_s:=1.0", "no launch argument 'heartbeat_timeout_s'"),
    ("fleet.launch.py", "uavs:=two", "uavs:=two is not an integer"),
    ("fleet.launch.py", "seed:=1", "uavs:=N (1..16, the scenario's fleet size) is required"),
])
def test_unknown_argument_or_bad_value_stops_the_launch_in_one_line(
        install, tmp_path, launch_file, argument, message):
    run = run_launch(install, free_domain(), tmp_path, launch_file, argument)
    output = run.stdout + run.stderr
    assert run.returncode == 1, output
    errors = [line for line in output.splitlines() if "ERROR" in line]
    assert len(errors) == 1 and f"{launch_file}: {message}" in errors[0], output
    assert "Traceback" not in output and "process started" not in output, output


@pytest.mark.parametrize("old, new, arguments, named", [
    ('"policy_node": (', '"policy_nod": (', (), "policy_nod"),               # executable
    ('"seed": ("int"', '"seed": ("float"', ("seed:=3",), "channel_node"),    # parameter type
])
def test_a_broken_copy_of_the_launch_file_fails_the_mission_check(
        install, tmp_path, old, new, arguments, named):
    """The check that passes the shipped file fails a copy with one mistake."""
    text = (install / "share" / "uav_ls_rl" / "launch" / "mission.launch.py").read_text()
    assert old in text
    broken = tmp_path / "mission.launch.py"
    broken.write_text(text.replace(old, new, 1))
    with pytest.raises(AssertionError, match=named):
        fly_launched(install, tmp_path, str(broken), "expected:=true", *arguments)


@pytest.mark.parametrize("launch_file", ["mission.launch.py", "flight.launch.py",
                                         "fleet.launch.py"])
def test_show_args_lists_every_argument_of_the_file(install, tmp_path, launch_file):
    path = install / "share" / "uav_ls_rl" / "launch" / launch_file
    run = run_launcher(install, free_domain(), tmp_path, "--show-args", "uav_ls_rl", launch_file)
    assert run.returncode == 0, run.stderr
    listed = set(re.findall(r"^    '(\w+)':$", run.stdout, re.M))
    assert listed == set(module_constant(path, "ARGUMENTS")) | set(module_constant(path, "COMMON"))


@pytest.mark.parametrize("words, message", [
    (("uav_ls_rl", "nope.launch.py"), "no launch file nope.launch.py in "),
    (("no_such_package", "mission.launch.py"), "package no_such_package not found"),
    (("missing/mission.launch.py",), "no launch file missing/mission.launch.py"),
    (("seed:=3", "uav_ls_rl", "mission.launch.py"), "launch arguments come after the file"),
])
def test_launcher_refuses_a_bad_command_line_in_one_line(install, tmp_path, words, message):
    run = run_launcher(install, free_domain(), tmp_path, *words)
    assert run.returncode == 2 and run.stdout == "", run.stdout + run.stderr
    assert run.stderr.count("\n") == 1 and message in run.stderr, run.stderr


def test_a_launch_file_including_the_mission_keeps_its_own_arguments(install, tmp_path):
    """One include per UAV: the parent's arguments on the line are not the mission's to refuse."""
    parent = tmp_path / "fleet.launch.py"
    parent.write_text('''"""Two missions, one include each."""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.substitutions import FindPackageShare
from launch.substitutions import PathJoinSubstitution

MISSION = PathJoinSubstitution([FindPackageShare("uav_ls_rl"), "launch", "mission.launch.py"])


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument("fleet_seed", default_value="0")] + [
        IncludeLaunchDescription(PythonLaunchDescriptionSource(MISSION), launch_arguments={
            "namespace": name, "seed": LaunchConfiguration("fleet_seed"),
            "step_period_s": "0.2"}.items()) for name in ("uav1", "uav2")])
''')
    domain = free_domain()
    model = MissionModel(load_scenario(SCENARIO))
    with Observing(domain, model, topics=["uav/state"]) as (_, context), \
            Launched(install, domain, tmp_path, str(parent), "fleet_seed:=5",
                     "sigterm_timeout:=20") as launched:
        wanted = {"channel_node": {"seed": 5}, "uav_sim_node": {"step_period_s": 0.2},
                  "policy_node": {"scenario": SCENARIO}}
        for ns in ("/uav1", "/uav2"):
            for node, values in wanted.items():   # each answers once it is up and spinning
                assert launched.parameters(context, f"{ns}/{node}", values) == values, (ns, node)
        assert launched.interrupt() == 0
    assert "[ERROR] [launch]" not in launched.output()
    assert "escalating to 'SIGTERM'" not in launched.output()   # 20 s from SIGINT to SIGTERM


def _fly_fleet_launch(install, tmp_path, model, reference, *arguments):
    """Launch ``fleet.launch.py uavs:=2`` on fleet_two; check tallies and separation.

    Each policy waits for two subscribers of its ``uav/cmd`` (its simulator and the
    observer), so the observer sees the first command and answer on a loaded machine too.
    """
    from uav_ls_rl.nodes.fleet_observer import FleetObserving
    from uav_ls_rl.nodes.mission_report import report_values
    domain = free_domain()
    with FleetObserving(domain, model) as observer, \
            Launched(install, domain, tmp_path, "fleet.launch.py", "uavs:=2",
                     f"scenario:={FLEET_TWO}", "expected:=true", "step_period_s:=0.2",
                     "min_subscribers:=2",
                     *arguments) as launched:
        launched.wait_for(lambda: observer.done and observer.complete, 120, "the fleet's end")
        tallies = launched.wait_for(lambda: len(re.findall(
            r"fleet_policy_node-\d\].*mission done: collected ([\d.]+) bit/Hz",
            launched.output())) == 2 and launched.output(), 30, "both policies' tallies")
        launched.wait_for(lambda: all(observer.reports), 30, "both policies' reports")
        code = launched.interrupt()
    reported = [float(report_values(r)["collected_bit_per_hz"]) for r in observer.reports]
    assert reported == [pytest.approx(uav.collected_data, abs=1e-9) for uav in reference.uavs]
    found = {}
    for line in tallies.splitlines():
        hit = re.search(r"\[uav(\d)\.fleet_policy_node.*mission done: collected ([\d.]+)", line)
        if hit:
            found[int(hit.group(1))] = float(hit.group(2))
    assert found == {u + 1: pytest.approx(uav.collected_data, abs=1e-5)
                     for u, uav in enumerate(reference.uavs)}, tallies[-3000:]
    seen = observer.result()
    assert seen.returned and not observer.broken and observer.checked == reference.steps
    assert seen.collected_data == pytest.approx(reference.collected_data, rel=1e-9)
    assert code == 0 and "Traceback" not in launched.output()
    return launched.output()


FLEET_TWO = REPO / "test" / "fleet_two.yaml"


def test_fleet_launch_flies_two_uavs_apart_with_the_tally_of_the_plan(install, tmp_path):
    """``fleet.launch.py uavs:=2``: each UAV in its namespace, tallies of ``fly_fleet``."""
    from uav_ls_rl.fleet import FleetModel, fly_fleet
    from uav_ls_rl.fleet_deciders import decider_for
    from uav_ls_rl.scenario import load_fleet
    model = FleetModel(load_fleet(FLEET_TWO))
    reference = fly_fleet(model, decider_for(model, "priority").act)
    _fly_fleet_launch(install, tmp_path, model, reference)


def test_fleet_launch_flies_learned_weights_with_the_tally_of_evaluate(install, tmp_path):
    """``weights:=DIR``: each UAV's node flies the learned policy; tallies of its mission."""
    import subprocess
    import sys

    from uav_ls_rl.fleet import FleetModel
    from uav_ls_rl.fleet_learn import FleetPolicy
    from uav_ls_rl.scenario import load_fleet
    out = tmp_path / "run"
    train = subprocess.run(
        [sys.executable, "-m", "uav_ls_rl.cli", "train", "--scenario", str(FLEET_TWO), "--out",
         str(out), "--episodes", "4000", "--stop-ratio", "1.0", "--no-progress"],
        capture_output=True, text=True, timeout=600)
    assert train.returncode == 0, train.stdout + train.stderr
    fleet = load_fleet(FLEET_TWO)
    reference = FleetPolicy.load(out / "policy.pt", fleet).mission()
    output = _fly_fleet_launch(install, tmp_path, FleetModel(fleet), reference,
                               f"weights:={out}")
    assert output.count(f"learned policy {out / 'policy.pt'}") == 2
