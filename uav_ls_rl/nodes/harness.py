# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The process harness: node processes on a private domain, an observer, mission start.

``uav-ls-rl demo``, the integration tests and ``bench/bench_ros.py`` fly missions with
it. Every node runs in its own process group (:class:`NodeGroup`), which is interrupted,
then killed, on the way out, so that none outlives its caller. The DDS settings of every
process come from :func:`ros_env`: the private domain, this machine only, Fast DDS with
``config/fastdds_profile.xml``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from uav_ls_rl.errors import UserError
from uav_ls_rl.nodes.observer import make_observer
from uav_ls_rl.share import find_share_file

#: The nodes of a simulated mission, in the order they start.
NODES = ("uav_sim_node", "channel_node", "policy_node")
#: What the demo needs to follow a mission; tests observe every topic of the contract.
FOLLOWED_TOPICS = ("uav/state", "uav/cmd", "step_sum_rate", "sum_rate", "user_rates")
_DDS_KEYS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION",
             "FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_LOCALHOST_ONLY")


class NodeFailed(UserError):
    """A node process died (or never came up) before the mission ended."""

    exit_code = 1


def params_file() -> Path:
    """``config/params.yaml`` of the source tree, else of an installed ``share/uav_ls_rl``."""
    return find_share_file("config/params.yaml")


def fastdds_profile() -> Path:
    """``config/fastdds_profile.xml``: prompt discovery (see the file's comment)."""
    return find_share_file("config/fastdds_profile.xml")


def ros_env(domain_id: int) -> dict[str, str]:
    """Environment of a node process: the private domain, Fast DDS, this machine only.

    A Fast DDS profile file the user set is kept; otherwise :func:`fastdds_profile`.
    """
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(fastdds_profile()))
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    return env


def init_ros(domain_id: int) -> Context:
    """Initialize rclpy in this process on the given domain; returns the context.

    The environment of :func:`ros_env` (discovery range, RMW, Fast DDS profile) holds only
    while rclpy initializes, so that nothing else in this process (other tests) inherits
    it. Signal handlers stay Python's: Ctrl-C raises ``KeyboardInterrupt`` here and the
    caller's ``finally`` tears the node processes down.
    """
    saved = {key: os.environ.get(key) for key in _DDS_KEYS}
    env = ros_env(domain_id)
    try:
        for key in _DDS_KEYS:
            if key in env:
                os.environ[key] = env[key]
            else:
                os.environ.pop(key, None)
        context = Context()
        rclpy.init(context=context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    return context


@dataclass
class NodeProcess:
    """One node in its own process group, its output in a log file."""

    name: str
    process: subprocess.Popen
    log_path: Path

    def output(self) -> str:
        """Everything the node wrote so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def tail(self, lines: int = 6) -> str:
        """The last lines the node wrote."""
        return "\n".join(self.output().strip().splitlines()[-lines:])


@dataclass
class NodeGroup:
    """Starts node processes on one domain (in one namespace) and none outlives it.

    Use as a context manager; leaving it (normally, by exception or by Ctrl-C) sends
    SIGINT to every process group, waits ``grace_s``, then SIGKILLs what is left.
    """

    domain_id: int
    log_dir: Path
    grace_s: float = 5.0
    nodes: list[NodeProcess] = field(default_factory=list)
    namespace: str = ""

    def start(self, name: str, params: dict[str, object] | None = None,
              params_path: Path | None = None, extra_args: list[str] | None = None,
              ) -> NodeProcess:
        """Start ``uav_ls_rl.nodes.<name>`` with ``--ros-args`` (params file, then ``-p``)."""
        cmd = [sys.executable, "-m", f"uav_ls_rl.nodes.{name}", "--ros-args"]
        if self.namespace:
            cmd += ["-r", f"__ns:={self.namespace}"]
        if params_path is not None:
            cmd += ["--params-file", str(params_path)]
        for key, value in (params or {}).items():
            text = str(value).lower() if isinstance(value, bool) else str(value)
            cmd += ["-p", f"{key}:={text}"]
        cmd += extra_args or []
        log_path = self.log_dir / f"{name}.log"
        with open(log_path, "ab") as log:
            process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log,
                                       stderr=subprocess.STDOUT, env=ros_env(self.domain_id),
                                       start_new_session=True)
        node = NodeProcess(name, process, log_path)
        self.nodes.append(node)
        return node

    def check_alive(self) -> None:
        """Raise :class:`NodeFailed` naming the first node that has exited."""
        for node in self.nodes:
            code = node.process.poll()
            if code is not None:
                raise NodeFailed(f"{node.name} exited with code {code} before the mission "
                                 f"ended; its last output:\n{node.tail()}")

    def stop(self) -> dict[str, int]:
        """Interrupt every process group, wait, kill the rest; return the exit codes."""
        codes = {}
        try:
            for node in self.nodes:
                _signal_group(node.process, signal.SIGINT)
            deadline = time.monotonic() + self.grace_s
            for node in self.nodes:
                try:
                    node.process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        finally:   # even if a second Ctrl-C cuts the grace period short
            for node in self.nodes:
                _signal_group(node.process, signal.SIGKILL)  # also any child it left behind
                codes[node.name] = node.process.wait()
        return codes

    def __enter__(self) -> "NodeGroup":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _signal_group(process: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(process.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


class Observing:
    """rclpy on a private domain with a :class:`MissionObserver` spinning in a thread.

    ``with Observing(domain, model) as (observer, context):``; the main thread stays free
    to watch the node processes and to receive Ctrl-C. ``namespace`` is the mission's
    (``/uav1``: the observer subscribes to ``/uav1/uav/state``, ...). ``extra`` are
    factories ``context -> Node`` of further nodes to spin beside it (the recorder);
    they are in :attr:`extra_nodes`.
    """

    def __init__(self, domain_id: int, model, name: str = "mission_observer", topics=None,
                 namespace: str = "", extra=()):
        self.domain_id, self.model, self.name, self.topics = domain_id, model, name, topics
        self.namespace, self.extra = namespace, tuple(extra)
        self.extra_nodes = []

    def __enter__(self):
        self.context = init_ros(self.domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        try:
            self.observer = self.make_observer()
            self.executor.add_node(self.observer)
            for factory in self.extra:
                self.extra_nodes.append(factory(self.context))
                self.executor.add_node(self.extra_nodes[-1])
        except BaseException:
            self._close()
            raise
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        return self.observer, self.context

    def make_observer(self):
        """The observer node (a subclass observes something else)."""
        return make_observer(self.context, self.model, self.name, self.topics, self.namespace)

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except (ExternalShutdownException, RuntimeError):
            pass

    def __exit__(self, *exc) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=2.0)
        self._close()

    def _close(self) -> None:
        for node in [getattr(self, "observer", None), *self.extra_nodes]:
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_mission(group: NodeGroup, observer, node_params: dict, deadline: float,
                  also=()) -> None:
    """Start the simulator, the channel, then the policy, each once the observer hears the last.

    One at a time because Fast DDS participants that start in the same instant can miss
    each other's first announcements and only meet at the next one, 3 s later. The
    observer (and each of ``also``, e.g. a recorder) matches the channel's topics before the
    first step, so its tally is complete; the policy sends its first command only once the
    simulator, the observer and ``also`` all subscribe to ``uav/cmd`` (unless
    ``node_params["policy_node"]`` sets its own ``min_subscribers``).
    """
    watchers = (observer, *also)
    group.start("uav_sim_node", node_params["uav_sim_node"], params_file())
    wait_until(group, deadline, "uav_sim_node did not come up",
               lambda: observer.states and all(w.matched("uav/state") for w in watchers))
    group.start("channel_node", node_params["channel_node"], params_file())
    wait_until(group, deadline, "channel_node did not come up",
               lambda: all(w.matched("step_sum_rate") and w.matched("sum_rate")
                           and w.matched("user_rates") for w in watchers))
    group.start("policy_node", {"min_subscribers": 2 + len(also),
                                **node_params["policy_node"]}, params_file())


def wait_until(group: NodeGroup, deadline: float, what: str, condition) -> None:
    """Poll ``condition`` until it holds; :class:`NodeFailed` if a node dies or time is up."""
    while not condition():
        group.check_alive()
        if time.monotonic() > deadline:
            raise NodeFailed(f"{what} in time")
        time.sleep(0.01)
