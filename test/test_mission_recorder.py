# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``mission_recorder`` on its own: SIGINT keeps what it recorded, bad output is refused.

Stopping at the mission's done state, namespaces and the re-tally are checked with the
missions of ``test_nodes_mission.py`` and ``test_nodes_demo.py``.
"""

from __future__ import annotations

import re
import signal

from mcap.reader import make_reader

from nodes_support import (free_domain, NodeGroup, node_command, Observing, read_recording,
                           run_node, wait_for)
from uav_ls_rl.mission import MissionModel, UavState
from uav_ls_rl.nodes.messages import state_to_msg
from uav_ls_rl.nodes.mission_recorder import message_definition
from uav_ls_rl.nodes.topics import TOPICS
from uav_ls_rl.scenario import load_scenario

MODEL = MissionModel(load_scenario("paper_fig3_snr10"))


def test_sigint_closes_the_file_with_what_was_recorded(tmp_path):
    """States published, then SIGINT: exit 0, a complete MCAP file, no temporary left."""
    from std_msgs.msg import Float64MultiArray

    from uav_ls_rl.nodes.common import LATCHED

    output = tmp_path / "rec" / "flight.mcap"
    domain = free_domain()
    with Observing(domain, MODEL) as (observer, _), NodeGroup(domain, tmp_path) as group:
        recorder = group.start("mission_recorder", {"output": output})
        wait_for(lambda: "recording 11 topics" in recorder.output(), 30, "the recorder")
        assert not output.exists()   # written under a temporary name until closed
        states = observer.create_publisher(Float64MultiArray, "uav/state", LATCHED)
        wait_for(lambda: states.get_subscription_count() >= 2, 20, "the recorder's match")
        sent = [UavState(100.0 * i, 0.0, 31.0 - i, False, False, False) for i in range(3)]
        for state in sent:
            states.publish(state_to_msg(state))
        wait_for(lambda: len(observer.states) == 3, 10, "the states")
        recorder.process.send_signal(signal.SIGINT)
        assert recorder.process.wait(timeout=20) == 0, recorder.output()
    logged = int(re.search(r"recorded (\d+) messages", recorder.output()).group(1))
    messages = read_recording(output)
    assert len(messages) == logged
    xs = [msg.data[0] for topic, msg in messages if topic == "/uav/state"]
    assert xs == [s.x_m for s in sent][:len(xs)]
    with open(output, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert {c.topic for c in summary.channels.values()} == (
        {f"/{t}" for t in TOPICS} | {"/diagnostics"})
    assert sorted(p.name for p in output.parent.iterdir()) == ["flight.mcap"]


def test_output_that_is_not_mcap_is_refused(tmp_path):
    """``output:=x.bag``: one fatal line, exit 2, no file."""
    run = run_node(node_command("mission_recorder", f"output:={tmp_path / 'x.bag'}"),
                   free_domain())
    assert run.returncode == 2, run.stdout + run.stderr
    assert "must end in .mcap" in run.stderr and "Traceback" not in run.stderr
    assert not list(tmp_path.iterdir())


def test_output_that_cannot_be_written_is_refused_at_start(tmp_path):
    """A folder where the file should go, or a file where a folder should: one line, exit 2."""
    (tmp_path / "folder.mcap").mkdir()
    (tmp_path / "plain").write_text("a file")
    domain = free_domain()
    for output, text in ((tmp_path / "folder.mcap", "is a folder, not a file"),
                         (tmp_path / "plain" / "x.mcap", "is not a folder")):
        run = run_node(node_command("mission_recorder", f"output:={output}"), domain)
        lines = [line for line in (run.stdout + run.stderr).splitlines() if line.strip()]
        assert run.returncode == 2 and len(lines) == 1, lines
        assert lines[0].startswith("[FATAL]") and text in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.mcap", "plain"]
    assert not list((tmp_path / "folder.mcap").iterdir())


def test_message_definition_has_each_dependency_once():
    """rosbag2's layout: the type's own text, then each nested type once after ``MSG:``."""
    text = message_definition("nav_msgs/msg/Path")
    assert text.startswith("# An array of poses")
    headers = re.findall(r"^MSG: (\S+)$", text, flags=re.MULTILINE)
    assert headers == ["std_msgs/msg/Header", "builtin_interfaces/msg/Time",
                       "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Pose",
                       "geometry_msgs/msg/Point", "geometry_msgs/msg/Quaternion"]
    assert text.count("=" * 80) == len(headers)
