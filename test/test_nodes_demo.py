# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl demo`` end to end: the figures and the PNG, and teardown on crash and Ctrl-C."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from nodes_support import CONTRACT, free_domain, group_alive, make_weights, retally, wait_for

SCENARIO = "paper_fig3_snr10"


@pytest.fixture(scope="module")
def weights(tmp_path_factory) -> Path:
    """Untrained weights for the scenario."""
    return make_weights(tmp_path_factory.mktemp("demo") / "w.pt", SCENARIO, seed=1)


def demo(*args: str) -> subprocess.Popen:
    """Start ``uav-ls-rl demo`` on a private domain, in its own process group."""
    return subprocess.Popen(
        [sys.executable, "-m", "uav_ls_rl.cli", "demo", "--scenario", SCENARIO,
         "--domain-id", str(free_domain()), *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
        start_new_session=True)


def children(pid: int) -> list[int]:
    """Pids whose parent is ``pid``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry))
    return found


def finish(process: subprocess.Popen, timeout: float = 60) -> tuple[str, str]:
    """Wait for the demo; kill its group if it hangs (never leave it running)."""
    try:
        return process.communicate(timeout=timeout)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def test_demo_flies_a_mission_and_prints_the_figures(weights, tmp_path):
    """Exit 0, the collected data equal to the in-process evaluation, the figure, the record.

    The MCAP file read back re-tallies to the printed collected data, has every topic of
    the contract in the namespace with its ROS 2 message definition, and nothing is left
    beside it. The ``--report`` file holds the printed figures.
    """
    from mcap.reader import make_reader

    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.scenario import load_scenario

    png = tmp_path / "out" / "mission.png"
    record = tmp_path / "rec" / "mission.mcap"
    report = tmp_path / "report" / "demo.json"
    process = demo("--weights", str(weights), "--out", str(png), "--record", str(record),
                   "--namespace", "uav7/", "--report", str(report))
    out, err = finish(process)
    assert process.returncode == 0, out + err
    for text in ("collected data", "% of the optimum", "landed steps", "returned        yes",
                 "steps/s over DDS", str(png), f"messages to {record}"):
        assert text in out, out
    difference = float(re.search(r"relative difference ([0-9.e+-]+)", out).group(1))
    assert difference < 1e-3
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "step " in err   # progress

    printed = float(re.search(r"collected data +([0-9.]+) bit/Hz", out).group(1))
    steps = int(re.search(r"landed steps +\d+ of (\d+)", out).group(1))
    collected, states, topics = retally(record, "/uav7", MissionModel(load_scenario(SCENARIO)))
    assert states == steps + 1
    assert abs(collected - printed) < 1e-3
    assert topics - {"/diagnostics"} == {"/uav7" + topic for topic in CONTRACT}
    with open(record, "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    for topic, type_name in CONTRACT.items():
        channel = channels["/uav7" + topic]
        schema = summary.schemas[channel.schema_id]
        assert (schema.name, schema.encoding, channel.message_encoding) == (
            type_name, "ros2msg", "cdr")
    assert b"MSG: std_msgs/msg/Header" in summary.schemas[
        channels["/uav7/uav/pose"].schema_id].data
    assert sorted(p.name for p in record.parent.iterdir()) == ["mission.mcap"]
    assert_report_holds_the_printed_figures(out, report)


def assert_report_holds_the_printed_figures(out: str, report: Path) -> None:
    """Each figure the demo printed is the ``--report`` file's, to the digits printed."""
    import json
    figures = json.loads(report.read_text())
    assert sorted(p.name for p in report.parent.iterdir()) == ["demo.json"]

    def printed(pattern):
        return re.search("^  " + pattern, out, flags=re.M).groups()

    assert printed(r"collected data +([0-9.]+) bit/Hz")[0] == f"{figures['collected_data']:.3f}"
    expected, share, optimum = printed(
        r"expected data +([0-9.]+) bit/Hz of this trajectory = ([0-9.]+)% of the optimum "
        r"([0-9.]+) bit/Hz")
    assert expected == f"{figures['expected_data']:.3f}"
    assert share == f"{100 * figures['ratio']:.1f}"
    assert optimum == f"{figures['optimal_data']:.3f}"
    evaluated, rel = printed(r"evaluate +([0-9.]+) bit/Hz in process \(relative difference "
                             r"([0-9.e+-]+)\)")
    assert evaluated == f"{figures['evaluate_data']:.3f}"
    assert rel == f"{figures['relative_difference']:.1e}"
    landed, steps = printed(r"landed steps +(\d+) of (\d+)")
    assert (int(landed), int(steps)) == (figures["landed_steps"], figures["steps"])
    assert len(figures["trajectory"]) == figures["steps"] + 1
    assert printed(r"returned +(\S+)")[0] == "yes" and figures["returned"] is True
    assert printed(r"policy_node +(.+)")[0] == figures["policy_node"] != ""
    values = figures["mission_report"]
    assert int(values["steps"]) == figures["steps"]
    assert float(values["collected_bit_per_hz"]) == pytest.approx(figures["collected_data"],
                                                                  abs=1e-3)
    assert printed(r"closed loop +(\d+) steps/s")[0] == f"{figures['steps_per_s']:.0f}"
    messages, file = printed(r"recorded +(\d+) messages to (\S+)")
    assert {"messages": int(messages), "file": file} == figures["record"]
    assert printed(r"trajectory +(\S+)")[0] == figures["trajectory_png"]
    assert (figures["rates"], figures["namespace"], figures["shield"]) == (
        "expected", "/uav7", True)


@pytest.mark.parametrize("how", ["node crash", "ctrl-c"])
def test_demo_tears_the_nodes_down(weights, tmp_path, how):
    """A node killed mid-mission, or Ctrl-C: a clear message, no process, no record left."""
    record = tmp_path / "rec" / "m.mcap"
    process = demo("--weights", str(weights), "--out", str(tmp_path / "m.png"),
                   "--step-period", "0.2", "--record", str(record))
    try:
        nodes = wait_for(lambda: len(children(process.pid)) == 3 and children(process.pid),
                         30, "the three node processes")
        time.sleep(1.0)
        if how == "node crash":
            policy = [pid for pid in nodes
                      if b"policy_node" in Path(f"/proc/{pid}/cmdline").read_bytes()]
            os.kill(policy[0], signal.SIGKILL)
        else:
            process.send_signal(signal.SIGINT)
        out, err = finish(process, timeout=30)
    finally:
        finish(process, timeout=30)
    if how == "node crash":
        assert process.returncode == 1, out + err
        assert "policy_node exited with code -9 before the mission ended" in err, err
    else:
        assert process.returncode == 130, out + err
        assert "interrupted" in err
    assert "Traceback" not in err, err
    for pid in nodes:
        assert not group_alive(pid), f"node process {pid} outlived the demo"
    assert not list(record.parent.iterdir())   # neither the record nor its temporary


@pytest.mark.parametrize("option, message", [
    (["--record", "{tmp}/x.bag"], "must end in .mcap"),
    (["--namespace", "/uav-1"], "--namespace /uav-1: names of letters")])
def test_demo_refuses_a_bad_record_name_or_namespace(weights, tmp_path, option, message):
    """``--record x.bag``, ``--namespace /uav-1``: one line, exit 2, nothing written."""
    process = demo("--weights", str(weights), *[o.format(tmp=tmp_path) for o in option])
    out, err = finish(process)
    assert process.returncode == 2
    assert err.count("\n") == 1 and message in err, err
    assert "starting" not in out and not list(tmp_path.iterdir())


def test_demo_refuses_foreign_weights_before_starting_nodes(tmp_path):
    """Weights of another scenario: one line, exit 2, no node started."""
    foreign = make_weights(tmp_path / "other.pt", "paper_fig3_snr-15")
    process = demo("--weights", str(foreign))
    out, err = finish(process)
    assert process.returncode == 2
    assert err.count("\n") == 1 and "trained for scenario 'paper_fig3_snr-15'" in err, err
    assert "starting" not in out
