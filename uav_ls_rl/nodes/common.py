# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""What every node shares: the spin/shutdown pattern, parameter declaration, QoS, topics."""

from __future__ import annotations

import sys
from typing import Any, Callable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from uav_ls_rl.errors import UserError

#: Reliable, depth 10: the default of the topic contract.
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Reliable and transient local (latched): late joiners get the last message.
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

DEFAULT_SCENARIO = "paper_fig3_snr10"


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


def run(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create and spin a node with the Jazzy shutdown pattern.

    A :class:`UserError` while the node is built (bad scenario, mismatched weights), or a
    parameter of the wrong type or out of its range, is logged as one line and exits with
    code 2, without a traceback.
    """
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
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


#: Subscriber side of :data:`RELIABLE` / :data:`LATCHED` for streams that must not lose a
#: message when the subscriber falls behind (``channel_node``'s one answer per state, the
#: rate tally, observers): the depth of a reader's queue does not enter QoS matching.
RELIABLE_QUEUE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QUEUE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
