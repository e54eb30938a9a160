# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl demo``: one mission flown by the three ROS 2 nodes as separate processes.

It starts ``uav_sim_node``, ``channel_node`` and ``policy_node`` on a private
``ROS_DOMAIN_ID``, watches every topic from an observer node of its own, and prints the
collected data, the share of the optimum, landed steps and whether the UAV returned; then
it draws the trajectory. Each node runs in its own process group, which is interrupted,
then killed, on the way out: after the mission, on Ctrl-C, on SIGTERM or when a node dies.

:class:`NodeGroup` and :class:`MissionObserver` are reused by the integration tests and
``bench/bench_ros.py``.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from uav_ls_rl.errors import UserError

NODES = ("uav_sim_node", "channel_node", "policy_node")
#: Default private domains of the demo (tests use 40..79, the MAVLink tests 80..120).
DEMO_DOMAINS = range(1, 40)


class NodeFailed(UserError):
    """A node process died (or never came up) before the mission ended."""

    exit_code = 1


def params_file() -> Path:
    """``config/params.yaml`` of the source tree, else of an installed ``share/uav_ls_rl``."""
    candidates = [Path(__file__).resolve().parents[2] / "config" / "params.yaml",
                  Path(sys.prefix) / "share" / "uav_ls_rl" / "config" / "params.yaml"]
    candidates += [Path(p) / "share" / "uav_ls_rl" / "config" / "params.yaml"
                   for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for path in candidates:
        if path.is_file():
            return path
    raise UserError("config/params.yaml not found (neither in the source tree nor installed)")


#: Fast DDS participant profile of the demo, tests and benchmark. A participant announces
#: itself 5 times at start, then every 3 s; here a newcomer is regularly missed by all
#: 5, so nodes met only 3 s late. 20 announcements 100 ms apart make discovery prompt.
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="uav_ls_rl_prompt_discovery" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <initialAnnouncements>
        <count>20</count><period><sec>0</sec><nanosec>100000000</nanosec></period>
      </initialAnnouncements>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>
"""


def fastdds_profile() -> Path:
    """The profile above as a file (rewritten atomically, so concurrent runs agree)."""
    from uav_ls_rl.files import atomic_write_text
    path = Path(tempfile.gettempdir()) / f"uav_ls_rl_fastdds_{os.getuid()}.xml"
    if not path.is_file() or path.read_text() != FASTDDS_PROFILE:
        atomic_write_text(path, FASTDDS_PROFILE)
    return path


def ros_env(domain_id: int) -> dict[str, str]:
    """Environment of a node process: the private domain, Fast DDS, this machine only.

    A Fast DDS profile file the user set is kept; otherwise :data:`FASTDDS_PROFILE`.
    """
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(fastdds_profile()))
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    return env


def init_ros(domain_id: int):
    """Initialize rclpy in this process on the given domain; returns the context.

    The environment of :func:`ros_env` (discovery range, RMW, Fast DDS profile) holds only
    while rclpy initializes, so that nothing else in this process (other tests) inherits
    it. Signal handlers stay Python's: Ctrl-C raises ``KeyboardInterrupt`` here and the
    caller's ``finally`` tears the node processes down.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    keys = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION",
            "FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_LOCALHOST_ONLY")
    saved = {key: os.environ.get(key) for key in keys}
    env = ros_env(domain_id)
    try:
        for key in keys:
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
    """Starts node processes on one domain and guarantees none outlives it.

    Use as a context manager; leaving it (normally, by exception or by Ctrl-C) sends
    SIGINT to every process group, waits ``grace_s``, then SIGKILLs what is left.
    """

    domain_id: int
    log_dir: Path
    grace_s: float = 5.0
    nodes: list[NodeProcess] = field(default_factory=list)

    def start(self, name: str, params: dict[str, object] | None = None,
              params_path: Path | None = None, extra_args: list[str] | None = None,
              ) -> NodeProcess:
        """Start ``uav_ls_rl.nodes.<name>`` with ``--ros-args`` (params file, then ``-p``)."""
        cmd = [sys.executable, "-m", f"uav_ls_rl.nodes.{name}", "--ros-args"]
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


#: What the demo needs to follow a mission; tests observe every topic of the contract.
MISSION_TOPICS = ("/uav/state", "/uav/cmd", "/sum_rate", "/user_rates")


def make_observer(context, model, name: str = "mission_observer", topics=None):
    """A node that records the contract's ``topics`` (default all; see MissionObserver)."""
    return MissionObserver.create(context, model, name, topics)


class MissionObserver:
    """An outside subscriber to every topic: states, commands, rates, pose, battery, RViz.

    Built lazily (rclpy is imported only when a demo or test runs).
    """

    @staticmethod
    def create(context, model, name: str, only=None):
        """Create the observer node in ``context``, subscribed to ``only`` these topics."""
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg
        from rclpy.node import Node
        from sensor_msgs.msg import BatteryState
        from std_msgs.msg import Float64, Float64MultiArray, UInt8
        from visualization_msgs.msg import MarkerArray

        from uav_ls_rl.nodes.common import LATCHED_QUEUE as LATCHED
        from uav_ls_rl.nodes.common import RELIABLE_QUEUE as RELIABLE
        from uav_ls_rl.nodes.messages import DataTally, state_from_msg

        class _Observer(Node):
            def __init__(self):
                super().__init__(name, context=context)
                self.model = model
                self.tally = DataTally(model.step_s)
                self.states = []          # (arrival perf_counter, UavState)
                self.commands = []        # (arrival perf_counter, action)
                self.received: dict[str, list] = {}
                self.subscriptions_by_topic = {}
                topics = [("/uav/state", Float64MultiArray, LATCHED),
                          ("/uav/pose", PoseStamped, RELIABLE),
                          ("/uav/battery", BatteryState, RELIABLE),
                          ("/uav/cmd", UInt8, RELIABLE),
                          ("/uav/waypoint", PoseStamped, RELIABLE),
                          ("/user_rates", Float64MultiArray, RELIABLE),
                          ("/sum_rate", Float64, RELIABLE),
                          ("/uav/path", PathMsg, LATCHED),
                          ("/scenario/markers", MarkerArray, LATCHED)]
                for topic, msg_type, qos in topics:
                    self.received[topic] = []
                    if only is not None and topic not in only:
                        continue
                    self.subscriptions_by_topic[topic] = self.create_subscription(
                        msg_type, topic, self._recorder(topic), qos)

            def _recorder(self, topic):
                def record(msg):
                    now = time.perf_counter()
                    self.received[topic].append(msg)
                    if topic == "/uav/state":
                        try:
                            state = state_from_msg(msg)
                        except ValueError:
                            return   # not a mission state: the nodes drop it as well
                        self.states.append((now, state))
                        self.tally.add_state(collecting=len(self.states) > 1)
                    elif topic == "/uav/cmd":
                        self.commands.append((now, int(msg.data)))
                    elif topic == "/sum_rate":
                        self.tally.add_rate(msg.data)
                return record

            def matched(self, topic: str) -> int:
                """How many publishers this observer's subscription to ``topic`` matched."""
                return self.subscriptions_by_topic[topic].get_publisher_count()

            @property
            def done(self) -> bool:
                return bool(self.states) and self.states[-1][1].done

            def result(self):
                """The observed mission as a :class:`MissionResult`, and its timing."""
                from uav_ls_rl.mission import MissionResult
                from uav_ls_rl.nodes.messages import grid_point
                trajectory = [[s.x_m, s.y_m] for _, s in self.states]
                steps = len(self.states) - 1
                final = self.model.points_m[self.model.final].tolist()
                result = MissionResult(
                    self.tally.collected, trajectory,
                    [a for _, a in self.commands][:steps],
                    [s.landed for _, s in self.states[1:]], trajectory[-1] == final)
                expected = sum(float(self.model.collected(grid_point(self.model, s.x_m, s.y_m)))
                               for _, s in self.states[1:])
                # steps/s of the loop alone: from the first step's state to the last
                elapsed = self.states[-1][0] - self.states[1][0] if steps > 1 else 0.0
                return result, expected, elapsed

        return _Observer()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", default="paper_fig3_snr10",
                        help="scenario YAML file, or a shipped name (default: %(default)s)")
    parser.add_argument("--weights", help="weights file or train output folder (default: "
                        "the shipped weights trained for the scenario)")
    parser.add_argument("--out", default="out/demo_mission.png", metavar="PNG",
                        help="trajectory figure (default: %(default)s)")
    parser.add_argument("--sampled", action="store_true",
                        help="channel_node samples fading (default: expected rates, the "
                        "numbers 'evaluate' and the optimum use)")
    parser.add_argument("--seed", type=int, default=0, help="fading seed with --sampled")
    parser.add_argument("--no-shield", action="store_true", help="fly without the shield")
    parser.add_argument("--step-period", type=float, default=0.0, metavar="S",
                        help="uav_sim_node step_period_s: 0 steps at once, > 0 in real time")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: random "
                        f"in {DEMO_DOMAINS.start}..{DEMO_DOMAINS.stop - 1})")
    parser.add_argument("--timeout", type=float, default=300.0, metavar="S",
                        help="give up when the mission is not over after this long")


def run(args: argparse.Namespace) -> int:
    """Fly the mission, print the figures, draw the PNG; always tear the nodes down."""
    from uav_ls_rl.mission import MissionModel, fly
    from uav_ls_rl.planner import optimal_mission
    from uav_ls_rl.policy import QPolicy
    from uav_ls_rl.scenario import load_scenario, resolve_scenario_path

    if args.domain_id is not None and not 0 <= args.domain_id <= 101:
        raise UserError(f"--domain-id {args.domain_id}: must be in 0..101")
    if not 0 <= args.step_period <= 60:
        raise UserError(f"--step-period {args.step_period:g}: must be in 0..60 s")
    scenario_path = resolve_scenario_path(args.scenario).resolve()
    scenario = load_scenario(scenario_path)
    weights = args.weights
    if weights is not None and Path(weights).is_dir():   # a train output folder, as evaluate
        weights = Path(weights) / "policy.pt"
    policy = QPolicy.load(weights, scenario)   # refuse bad weights before any node starts
    model = MissionModel(scenario)
    shield = not args.no_shield
    optimum = optimal_mission(model)[0].collected_data
    reference = fly(model, lambda p, s: policy.act(p, s, shield=shield))
    domain = args.domain_id if args.domain_id is not None else random.choice(DEMO_DOMAINS)
    params = {"scenario": scenario_path}
    node_params = {
        "uav_sim_node": {**params, "step_period_s": float(args.step_period)},
        "channel_node": {**params, "expected": not args.sampled, "seed": args.seed},
        "policy_node": {**params, "weights": Path(policy.path).resolve(), "shield": shield,
                        "state_timeout_s": max(5.0, 3.0 * args.step_period)},
    }
    print(f"demo: {scenario.name} on ROS_DOMAIN_ID {domain}: starting "
          f"{', '.join(NODES)} as separate processes", flush=True)

    previous_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    log_dir = Path(tempfile.mkdtemp(prefix="uav_ls_rl_demo_"))
    ok = False
    try:
        result, expected, elapsed, policy_line = _fly(args, model, domain, node_params, log_dir)
        ok = True
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        if ok:
            for path in log_dir.iterdir():
                path.unlink()
            log_dir.rmdir()
        else:
            print(f"demo: node logs kept in {log_dir}", file=sys.stderr)

    from uav_ls_rl.commands.optimal import describe
    from uav_ls_rl.plots import plot_mission
    rel = abs(result.collected_data - reference.collected_data) / max(
        abs(reference.collected_data), 1e-12)
    print(describe(scenario.name, result))
    print(f"  collected data  {result.collected_data:.3f} bit/Hz, tallied from /sum_rate "
          f"({'sampled fading' if args.sampled else 'expected rates'})")
    print(f"  expected data   {expected:.3f} bit/Hz of this trajectory = "
          f"{100 * expected / optimum:.1f} % of the optimum {optimum:.3f} bit/Hz")
    if not args.sampled:
        print(f"  evaluate        {reference.collected_data:.3f} bit/Hz in process "
              f"(relative difference {rel:.1e})")
    print(f"  landed steps    {result.landed_steps} of {result.steps}")
    print(f"  returned        {'yes' if result.returned else 'NO'}")
    if policy_line:
        print(f"  policy_node     {policy_line}")
    if elapsed > 0:
        print(f"  closed loop     {(result.steps - 1) / elapsed:.0f} steps/s over DDS "
              f"({result.steps} steps in {elapsed:.2f} s)")
    plot_mission(model, result, args.out,
                 title=f"{scenario.name}: mission flown by the ROS 2 nodes")
    print(f"  trajectory      {args.out}")
    return 0 if result.returned else 1


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _fly(args, model, domain, node_params, log_dir):
    """Start the nodes, follow the mission to its end, stop the nodes."""
    with Observing(domain, model, topics=MISSION_TOPICS) as (observer, _):
        with NodeGroup(domain, log_dir) as group:
            deadline = time.monotonic() + args.timeout
            start_mission(group, observer, node_params, deadline)
            progress = _Progress(model)
            done_at = None
            while True:
                time.sleep(0.05)
                progress.show(observer)
                if observer.done:
                    done_at = done_at or time.monotonic()
                    if observer.tally.complete and _policy_line(group) or (
                            time.monotonic() - done_at > 3.0):
                        break
                else:
                    group.check_alive()
                if time.monotonic() > deadline:
                    raise NodeFailed(f"the mission did not end within {args.timeout:g} s "
                                     f"({len(observer.states)} states seen)")
            progress.close()
            policy_line = _policy_line(group)
            codes = group.stop()
        bad = {name: code for name, code in codes.items() if code != 0}
        if bad:
            print(f"demo: nodes exited with {bad} on shutdown", file=sys.stderr)
        result, expected, elapsed = observer.result()
        return result, expected, elapsed, policy_line


class Observing:
    """rclpy on a private domain with a :class:`MissionObserver` spinning in a thread.

    ``with Observing(domain, model) as (observer, context):``; the main thread stays free
    to watch the node processes and to receive Ctrl-C.
    """

    def __init__(self, domain_id: int, model, name: str = "mission_observer", topics=None):
        self.domain_id, self.model, self.name, self.topics = domain_id, model, name, topics

    def __enter__(self):
        import threading

        from rclpy.executors import SingleThreadedExecutor
        self.context = init_ros(self.domain_id)
        self.observer = make_observer(self.context, self.model, self.name, self.topics)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.observer)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        return self.observer, self.context

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException
        try:
            self.executor.spin()
        except (ExternalShutdownException, RuntimeError):
            pass

    def __exit__(self, *exc) -> None:
        import rclpy
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=2.0)
        self.observer.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_mission(group: NodeGroup, observer, node_params: dict, deadline: float) -> None:
    """Start the simulator, the channel, then the policy, each once the observer hears the last.

    One at a time because Fast DDS participants that start in the same instant can miss
    each other's first announcements and only meet at the next one, 3 s later. The
    observer matches ``/sum_rate`` before the first step, so its tally is complete; the
    policy (``min_subscribers`` 2) sends its first command only once the simulator and the
    observer both subscribe to ``/uav/cmd``.
    """
    group.start("uav_sim_node", node_params["uav_sim_node"], params_file())
    wait_until(group, deadline, "uav_sim_node did not come up",
               lambda: observer.states and observer.matched("/uav/state"))
    group.start("channel_node", node_params["channel_node"], params_file())
    wait_until(group, deadline, "channel_node did not come up",
               lambda: observer.matched("/sum_rate") and observer.matched("/user_rates"))
    group.start("policy_node", {**node_params["policy_node"], "min_subscribers": 2},
                params_file())


def wait_until(group: NodeGroup, deadline: float, what: str, condition) -> None:
    """Poll ``condition`` until it holds; :class:`NodeFailed` if a node dies or time is up."""
    while not condition():
        group.check_alive()
        if time.monotonic() > deadline:
            raise NodeFailed(f"{what} in time")
        time.sleep(0.01)


def _policy_line(group: NodeGroup) -> str:
    for node in group.nodes:
        if node.name == "policy_node":
            for line in node.output().splitlines():
                if "mission done:" in line:
                    return line.split("mission done:", 1)[1].strip()
    return ""


class _Progress:
    """One updating line on a terminal, a line per quarter of the battery otherwise."""

    def __init__(self, model):
        self.full_wh = model.energy.battery_j / 3600.0
        self.tty = sys.stderr.isatty()
        self.shown = -1
        self.quarter = -1

    def show(self, observer) -> None:
        """Report the latest state, if it is new."""
        steps = len(observer.states) - 1
        if steps == self.shown:
            return
        self.shown = steps
        state = observer.states[-1][1]
        line = (f"step {steps:4d}  ({state.x_m:5.0f}, {state.y_m:5.0f}) m  "
                f"{'landed' if state.landed else 'flying'}  battery {state.battery_wh:6.2f} Wh"
                f"  collected {observer.tally.collected:9.2f} bit/Hz")
        quarter = int(4 * (1.0 - state.battery_wh / self.full_wh))
        if self.tty:
            print("\r" + line, end="", file=sys.stderr, flush=True)
        elif quarter != self.quarter or state.done:
            print(line, file=sys.stderr, flush=True)
        self.quarter = quarter

    def close(self) -> None:
        """End the updating line."""
        if self.tty and self.shown >= 0:
            print(file=sys.stderr)
