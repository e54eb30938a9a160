# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What every node shares: the spin/shutdown pattern, parameter declaration, QoS, topics."""

from __future__ import annotations

import os
import re
import sys
import time
from typing import Any, Callable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from uav_ls_rl.errors import UserError

#: Reliable, depth 10: the default of the topic contract.
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Reliable and transient local (latched): late joiners get the last message.
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

DEFAULT_SCENARIO = "paper_fig3_snr10"
#: A repeated warning (a flood of bad messages) is logged for its first ``WARN_FIRST``
#: occurrences, then at most every ``WARN_EVERY_S``, each line with the count so far.
WARN_FIRST = 10
WARN_EVERY_S = 5.0


def declare(node: Node, name: str, default: Any, description: str,
            low: float | None = None, high: float | None = None, step: float = 0) -> Any:
    """Declare a parameter with a descriptor (and range, if given); return its value."""
    descriptor = ParameterDescriptor(description=description)
    if low is not None and high is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError("ranges apply to numeric parameters")
        if isinstance(default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                     step=int(step))]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=float(step))]
    return node.declare_parameter(name, default, descriptor).value


class RepeatedWarning:
    """A node's warning that may repeat without end: logged with a count, then throttled.

    Each has its own logger object (of the node's name), so that the throttle of one
    (``throttle_duration_sec``, kept per logger and call site by rclpy) never hides another.
    """

    def __init__(self, node: Node):
        self.count = 0
        self._logger = rclpy.logging.get_logger(node.get_logger().name)

    def __call__(self, text: str) -> None:
        """Count one occurrence and log it, unless the throttle holds it back."""
        self.count += 1
        line = f"{text} ({self.count} so far)"
        if self.count <= WARN_FIRST:
            self._logger.warning(line)
        else:
            self._logger.warning(line, throttle_duration_sec=WARN_EVERY_S)


class SumRateIntruders:
    """Publishers on ``sum_rate`` that are not channels, seen for at least ``settle_s``.

    A channel publishes ``sum_rate`` and ``step_sum_rate`` (a killed one stays listed on
    both for a while), so a surplus on ``sum_rate`` is foreign once it lasts: a new
    channel's two publishers are discovered a moment apart.
    """

    def __init__(self, node: Node, settle_s: float = 1.0):
        self.node, self.settle_s = node, settle_s
        self.sum_rate = node.resolve_topic_name("sum_rate")
        self.answers = node.resolve_topic_name("step_sum_rate")
        self.since: float | None = None

    def count(self, settled: bool = False) -> int:
        """How many foreign ``sum_rate`` publishers there are (0 until settled).

        ``settled``: the channels have long been discovered (at the end of a mission).
        """
        extra = self.node.count_publishers(self.sum_rate) - self.node.count_publishers(
            self.answers)
        now = time.monotonic()
        self.since = (self.since or now) if extra > 0 else None
        if self.since is None or not settled and now - self.since < self.settle_s:
            return 0
        return extra


def run(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create and spin a node with the Jazzy shutdown pattern.

    Command-line arguments rcl cannot parse (an unparsable ``-p name:=value``, a bad
    ``--ros-args`` flag), a :class:`UserError` while the node is built (bad scenario,
    mismatched weights), or a parameter of the wrong type or out of its range: each is
    logged as one ``[FATAL]`` line and exits with code 2, without a traceback.
    """
    node = None
    failed = None
    with _held_stderr() as held:
        try:
            rclpy.init(args=args if args is not None else sys.argv)
        except _rclpy.UnknownROSArgsError as exc:
            failed = f"unknown ROS arguments {_one_line(exc)}"
        except _rclpy.RCLError as exc:
            failed = _one_line(exc)
        if failed is not None:
            held.drop()
    if failed is not None:
        print(f"[FATAL] cannot start: {failed}", file=sys.stderr, flush=True)
        return UserError.exit_code
    try:
        node = make_node()
        rclpy.spin(node)
    except UserError as exc:
        print(f"[FATAL] {exc}", file=sys.stderr, flush=True)
        return exc.exit_code
    except ParameterException as exc:  # wrong type or out of range: a user error too
        print(f"[FATAL] {exc}", file=sys.stderr, flush=True)
        return UserError.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


class _held_stderr:
    """Hold what C code writes to stderr (rcl's own log of a parse error) until exit.

    On :meth:`drop` it is discarded, so a start-up failure is our one ``[FATAL]`` line;
    otherwise it is passed on unchanged.
    """

    def __enter__(self) -> "_held_stderr":
        import tempfile
        sys.stderr.flush()
        self.saved = os.dup(2)
        self.file = tempfile.TemporaryFile()
        os.dup2(self.file.fileno(), 2)
        self.keep = True
        return self

    def drop(self) -> None:
        self.keep = False

    def __exit__(self, *exc) -> None:
        sys.stderr.flush()
        os.dup2(self.saved, 2)
        os.close(self.saved)
        if self.keep:
            self.file.seek(0)
            held = self.file.read()
            if held:
                os.write(2, held)
        self.file.close()


def _one_line(exc: Exception) -> str:
    """The message of an rcl error without its source locations (``, at /path/file.c:123``)."""
    text = " ".join(str(exc).split()) or exc.__class__.__name__
    text = re.sub(r"(, at /\S+:\d+)+", "", text)
    text = text.replace("Error: error not set", "").rstrip(" .")
    return text if len(text) <= 300 else text[:297] + "..."


#: Subscriber side of :data:`RELIABLE` / :data:`LATCHED` for streams that must not lose a
#: message when the subscriber falls behind (``channel_node``'s one answer per state, the
#: rate tally, observers): the depth of a reader's queue does not enter QoS matching.
RELIABLE_QUEUE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QUEUE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


def node_named(info) -> bool:
    """Whether DDS has told the node of an endpoint (``get_publishers_info_by_topic``).

    A participant's endpoints can be discovered before its node names arrive; until then
    rclpy reports ``_NODE_NAME_UNKNOWN_`` and ``_NODE_NAMESPACE_UNKNOWN_`` for them.
    """
    return "_UNKNOWN_" not in info.node_name + info.node_namespace
