# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``mission_recorder``: every topic of one mission into an MCAP file, as rosbag2 writes it.

It subscribes to the contract's topics (:data:`TOPICS`, relative: those of its own
namespace) and ``/diagnostics``, keeps each message as it came off the wire (CDR, through
a raw subscription: the bytes ``serialize_message`` would make, without decoding and
encoding each message) with its ROS 2 message definition (``ros2msg`` schemas), in the
layout rosbag2's MCAP storage and Foxglove read. It stops at the mission's ``done`` state
once the channel's answer to it is in (``step_sum_rate`` names the step it answers), or
``done_wait_s`` later, or at SIGINT; either way the file is closed and only then renamed
into place. An ``output`` that cannot be written is refused at start. ``uav-ls-rl demo
--record`` runs it in process.
"""

from __future__ import annotations

import re
import sys
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from uav_ls_rl import __version__
from uav_ls_rl.errors import UserError
from uav_ls_rl.files import atomic_path, check_writable
from uav_ls_rl.nodes.common import declare, LATCHED_QUEUE, RELIABLE_QUEUE, run
from uav_ls_rl.nodes.messages import answer_from_msg, state_from_msg
from uav_ls_rl.nodes.topics import DIAGNOSTICS, message_class, TOPICS
from uav_ls_rl.share import find_share_file

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}
_SEPARATOR = "=" * 80


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` text of ``pkg/msg/Name`` with its dependencies, as rosbag2 stores it.

    The ``.msg`` files come from the packages' share folders; each dependency follows once,
    after a line of ``=`` and ``MSG: pkg/msg/Name``.
    """
    order: list[str] = []
    texts: dict[str, str] = {}

    def visit(name: str) -> None:
        if name in texts:
            return
        package, _, short = name.split("/")
        try:
            texts[name] = find_share_file(f"msg/{short}.msg", package).read_text()
        except UserError as exc:
            raise UserError(f"message definition of {name}: {exc}") from None
        order.append(name)
        for line in texts[name].splitlines():
            fields = line.split("#", 1)[0].split()
            if len(fields) < 2 or "=" in fields[1]:
                continue   # blank, comment or constant
            base = re.sub(r"\[.*\]$", "", fields[0]).split("<=", 1)[0]
            if base not in _PRIMITIVES:
                dep = base.split("/")
                visit(f"{dep[0]}/msg/{dep[-1]}" if len(dep) > 1 else f"{package}/msg/{base}")

    visit(type_name)
    parts = [texts[type_name].rstrip("\n")]
    parts += [f"{_SEPARATOR}\nMSG: {name}\n{texts[name].rstrip()}" for name in order[1:]]
    return "\n".join(parts) + "\n"


class McapRecording:
    """An MCAP file being written under a temporary name; :meth:`close` renames it in place."""

    def __init__(self, path: str | Path):
        from mcap.writer import Writer

        self.path = Path(path)
        self._stack = ExitStack()
        tmp = self._stack.enter_context(atomic_path(self.path))
        self._file = self._stack.enter_context(open(tmp, "wb"))
        self._writer = Writer(self._file)
        self._writer.start(profile="ros2", library=f"uav_ls_rl {__version__}")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._sequence = 0
        self.count = 0
        self.closed = False

    def add_topic(self, topic: str, type_name: str, definition: str) -> None:
        """Register a topic (its fully qualified name) with its schema."""
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, "ros2msg", definition.encode())
        self._channels[topic] = self._writer.register_channel(topic, "cdr",
                                                              self._schemas[type_name])

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialized (CDR) message."""
        self._sequence += 1
        self._writer.add_message(self._channels[topic], log_time_ns, bytes(data),
                                 publish_time_ns, self._sequence)
        self.count += 1

    def close(self, commit: bool = True) -> None:
        """Finish the file and move it in place (``commit``), or delete it."""
        if self.closed:
            return
        self.closed = True
        if commit:
            self._writer.finish()
            self._stack.close()
        else:
            self._stack.__exit__(RuntimeError, RuntimeError("recording dropped"), None)


class MissionRecorder(Node):
    """Subscribes to every mission topic of its namespace and writes them to ``output``."""

    def __init__(self, standalone: bool = False, **node_options):
        super().__init__("mission_recorder", **node_options)
        self.standalone = standalone
        output = declare(self, "output", "", "MCAP file to write; empty: "
                         "mission_<date>_<time>.mcap in the working directory")
        self.stop_at_done = declare(self, "stop_at_done", True,
                                    "stop at the mission's done state; false: at SIGINT only")
        self.done_wait_s = declare(self, "done_wait_s", 2.0, "at done, how long to wait for "
                                   "the channel's last answer before closing the file",
                                   0.0, 60.0)
        if not output:
            output = time.strftime("mission_%Y%m%d_%H%M%S.mcap")
        if not output.endswith(".mcap"):
            raise UserError(f"output {output!r}: must end in .mcap")
        check_writable(output, "output file")
        self.output = Path(output)
        self.done_step: int | None = None     # the step of the mission's done state
        self.answered = -1                    # the highest step the channel has answered
        self.done_at: float | None = None
        self.finished = False
        self.lock = threading.Lock()   # the demo closes the file from another thread
        topics = [*TOPICS.items(), DIAGNOSTICS]
        definitions = {type_name: message_definition(type_name) for _, (type_name, _) in topics}
        self.recording = McapRecording(self.output)
        self.subscriptions_by_topic = {}
        try:
            for topic, (type_name, latched) in topics:
                sub = self.create_subscription(
                    message_class(type_name), topic, self._writer_for(topic), LATCHED_QUEUE
                    if latched else RELIABLE_QUEUE, raw=True)
                self.recording.add_topic(sub.topic_name, type_name, definitions[type_name])
                self.subscriptions_by_topic[topic] = sub
        except BaseException:
            self.recording.close(commit=False)
            raise
        self.create_timer(0.1, self.check_done)
        self.get_logger().info(f"recording {len(self.subscriptions_by_topic)} topics of "
                               f"namespace {self.get_namespace()} to {self.output}")

    def _writer_for(self, topic: str):
        def write(data: bytes, info) -> None:
            received = info.get("received_timestamp") or time.time_ns()
            with self.lock:
                if self.finished:
                    return
                self.recording.write(self.subscriptions_by_topic[topic].topic_name, data,
                                     received, info.get("source_timestamp") or received)
            try:
                if topic == "uav/state":
                    state = state_from_msg(deserialize_message(data, Float64MultiArray))
                    if state.done and self.done_at is None:
                        self.done_at, self.done_step = time.monotonic(), state.step
                elif topic == "step_sum_rate":
                    answer = answer_from_msg(deserialize_message(data, Float64MultiArray))
                    self.answered = max(self.answered, answer.step)
            except ValueError:
                return   # recorded as it came; it is not a mission state or an answer
            self.check_done()
        return write

    def matched(self, topic: str) -> int:
        """How many publishers the subscription to ``topic`` matched."""
        return self.subscriptions_by_topic[topic].get_publisher_count()

    def check_done(self) -> None:
        """At done: close once the done state is answered, or ``done_wait_s`` after done."""
        if self.finished or not self.stop_at_done or self.done_at is None:
            return
        if (self.answered >= self.done_step
                or time.monotonic() - self.done_at >= self.done_wait_s):
            self.finish()

    def finish(self, commit: bool = True) -> None:
        """Close the file (in place if ``commit``); a standalone recorder then exits."""
        with self.lock:
            if self.finished:
                return
            self.finished = True
            self.recording.close(commit)
        if commit:
            self.get_logger().info(f"recorded {self.recording.count} messages to "
                                   f"{self.output}")
        if self.standalone:
            rclpy.try_shutdown(context=self.context)

    def destroy_node(self) -> None:
        """Closing the node (SIGINT, end of the demo) keeps what was recorded."""
        self.finish()
        super().destroy_node()


def recorder_factory(output: str | Path, namespace: str = ""):
    """``context -> MissionRecorder`` writing ``output``: the recorder of ``demo --record``."""
    from rclpy.parameter import Parameter

    overrides = [Parameter("output", value=str(output))]
    return lambda context: MissionRecorder(context=context, namespace=namespace or None,
                                           parameter_overrides=overrides)


def main(args: list[str] | None = None) -> int:
    """Console script ``mission_recorder``."""
    return run(lambda: MissionRecorder(standalone=True), args)


if __name__ == "__main__":
    sys.exit(main())
