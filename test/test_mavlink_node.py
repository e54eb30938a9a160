# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``mavlink_bridge_node`` as a real process: ROS topics in and out, the test vehicle below.

Each test runs the console script on a private ROS domain (80..120, claimed) limited to
localhost, talks to it through real rclpy, and flies the test vehicle over loopback TCP.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mav_vehicle import MavVehicle, mav2  # noqa: E402
from nodes_support import MAVLINK_DOMAINS, free_domain, wait_for  # noqa: E402

from uav_ls_rl.nodes.messages import state_from_msg  # noqa: E402

SCENARIO = "paper_fig3_snr10"   # 100 m cells, 40 m altitude, landing spot (100, 600)
ALT = 40.0
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
FAST = ["heartbeat_timeout_s:=0.5", "arm_retry_s:=0.2", "min_step_s:=0.05"]


def node_command(*params: str) -> list[str]:
    """The console script with ``-p`` parameters."""
    script = os.path.join(os.path.dirname(sys.executable), "mavlink_bridge_node")
    if not os.path.exists(script):
        script = shutil.which("mavlink_bridge_node")
    assert script, "console script mavlink_bridge_node is not installed"
    args = [script, "--ros-args"]
    for param in params:
        args += ["-p", param]
    return args


@pytest.fixture
def ros_env(monkeypatch):
    """A private ROS domain on localhost, for this process and the node's."""
    domain = free_domain(MAVLINK_DOMAINS)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    return dict(os.environ)


class Probe:
    """A test-side rclpy node: publishes waypoints, records pose, diagnostics and state."""

    def __init__(self, domain: int):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("mavlink_bridge_probe", context=self.context)
        self.lock = threading.Lock()
        self.poses: list[PoseStamped] = []
        self.diagnostics: list[DiagnosticStatus] = []
        self.preflight: list[DiagnosticStatus] = []
        self.states = []
        self.waypoint_pub = self.node.create_publisher(PoseStamped, "/uav/waypoint", RELIABLE)
        self.node.create_subscription(PoseStamped, "/uav/pose", self._keep(self.poses),
                                      RELIABLE)
        self.mission: list[DiagnosticStatus] = []
        self.batteries: list[BatteryState] = []
        self.node.create_subscription(BatteryState, "/uav/battery", self._keep(self.batteries),
                                      RELIABLE)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                      RELIABLE)
        self.node.create_subscription(Float64MultiArray, "/uav/state", lambda m: self._keep(
            self.states)(state_from_msg(m)), LATCHED)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        with self.lock:
            for status in msg.status:
                kind = status.name.rsplit(": ", 1)[-1]
                store = {"mission": self.mission, "preflight": self.preflight}
                store.get(kind, self.diagnostics).append(status)

    def _keep(self, store: list):
        def keep(msg):
            with self.lock:
                store.append(msg)
        return keep

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:   # shut down under us
            pass

    def send(self, x: float, y: float, z: float) -> None:
        """Publish one waypoint."""
        msg = PoseStamped()
        msg.header.frame_id = "map"
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
        msg.pose.orientation.w = 1.0
        self.waypoint_pub.publish(msg)

    def wait(self, predicate, timeout: float, what: str) -> None:
        """Wait (bounded) until ``predicate()`` holds."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if predicate():
                    return
            time.sleep(0.02)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def resume(self):
        """Call the bridge's ``~/resume`` (std_srvs/Trigger); return the response."""
        client = self.node.create_client(Trigger, "/mavlink_bridge_node/resume")
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(Trigger.Request())
        self.wait(lambda: future.done(), 10, "the ~/resume answer")
        return future.result()

    def close(self) -> None:
        """Stop spinning and shut the private context down."""
        self.context.try_shutdown()
        self.thread.join(5)
        self.executor.shutdown(1)
        self.node.destroy_node()


@pytest.fixture
def probe(ros_env):
    """The test-side ROS node on the private domain."""
    probe = Probe(int(ros_env["ROS_DOMAIN_ID"]))
    yield probe
    probe.close()


@pytest.fixture
def launch(ros_env, tmp_path):
    """Start bridge processes in their own process groups; kill the groups afterwards."""
    procs = []

    def start(*params: str, name: str = "bridge"):
        if not any(p.startswith("preflight:=") for p in params):
            # The test vehicle has no parameters, fence or rally points to check.
            params = (*params, "preflight:=off")
        out = open(tmp_path / f"{name}.log", "w")
        proc = subprocess.Popen(node_command(*params), env=ros_env, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)
        proc.log_path = tmp_path / f"{name}.log"
        procs.append((proc, out))
        return proc

    yield start
    for proc, out in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        out.close()


@pytest.fixture
def vehicle():
    """A fast ArduCopter-like vehicle on loopback TCP."""
    vehicle = MavVehicle(transport="tcp", arm_refusal_s=0.5, speed_mps=300.0).start()
    yield vehicle
    vehicle.stop()


def log_of(proc) -> str:
    """What the node printed so far."""
    return proc.log_path.read_text()


def near(vehicle: MavVehicle, x: float, y: float, radius: float = 2.0) -> bool:
    """Whether the vehicle is within ``radius`` of grid point ``(x, y)``."""
    return math.hypot(vehicle.position[0] - y, vehicle.position[1] - x) <= radius


def test_flight_through_ros(launch, probe, vehicle):
    proc = launch(f"fcu_url:={vehicle.url}", f"scenario:={SCENARIO}", "publish_state:=true",
                  *FAST)
    # The bridge arms and takes off by itself, then reports the first state.
    probe.wait(lambda: probe.states, 30, "the first /uav/state")
    first = probe.states[0]
    assert (first.x_m, first.y_m, first.landed, first.ls_available, first.done) == \
        (0.0, 0.0, False, False, False)
    assert 25.0 < first.battery_wh <= 31.0
    assert vehicle.armed and vehicle.altitude > ALT - 2
    probe.wait(lambda: any(s.level == DiagnosticStatus.OK and
                           {v.key: v.value for v in s.values}.get("mode") == "GUIDED"
                           for s in probe.diagnostics), 5, "diagnostics OK in GUIDED")
    probe.wait(lambda: probe.poses and abs(probe.poses[-1].pose.position.z - ALT) < 2, 5,
               "/uav/pose at altitude")
    probe.wait(lambda: probe.waypoint_pub.get_subscription_count() > 0, 10, "matching")

    probe.send(100.0, 0.0, ALT)
    vehicle.wait_for(lambda: near(vehicle, 100, 0), 10, "waypoint (100, 0)")
    probe.wait(lambda: (probe.states[-1].x_m, probe.states[-1].y_m) == (100.0, 0.0), 5,
               "/uav/state at (100, 0)")
    probe.wait(lambda: abs(probe.poses[-1].pose.position.x - 100) < 2, 5, "/uav/pose x")

    # Bad waypoints are dropped with a warning; the node keeps running and holding.
    t_bad = time.monotonic()
    probe.send(float("nan"), 0.0, ALT)
    probe.send(150.0, 0.0, ALT)
    probe.send(5000.0, 0.0, ALT)
    probe.wait(lambda: log_of(proc).count("dropped waypoint") >= 3, 5, "three warnings")
    vehicle.wait_heartbeats(1)
    assert proc.poll() is None and near(vehicle, 100, 0)
    bad = [r for r in vehicle.messages("SET_POSITION_TARGET_LOCAL_NED") if r.time > t_bad
           and not (r.msg.x, r.msg.y) == (0.0, 100.0)]
    assert bad == []

    # Fly to the landing spot and land on it (z = 0).
    probe.send(100.0, 600.0, ALT)
    probe.wait(lambda: probe.states[-1].ls_available, 10, "state at the landing spot")
    probe.send(100.0, 600.0, 0.0)
    vehicle.wait_for(lambda: vehicle.on_ground and not vehicle.armed, 15, "landed")
    assert near(vehicle, 100, 600)
    probe.wait(lambda: probe.states[-1].landed, 5, "landed state")
    assert probe.states[-1].ls_available and not probe.states[-1].done

    # Link loss shows as an error on /diagnostics; recovery as OK, still on the ground.
    vehicle.drop_link()
    probe.wait(lambda: probe.diagnostics[-1].level == DiagnosticStatus.ERROR, 5,
               "diagnostics ERROR on link loss")
    assert {v.key: v.value for v in probe.diagnostics[-1].values}["link"] == "down"
    t_back = time.monotonic()
    vehicle.restore_link()
    # Back on the ground after a link loss: suspended, no arming until ~/resume.
    probe.wait(lambda: probe.diagnostics[-1].level == DiagnosticStatus.WARN
               and "after a link loss" in probe.diagnostics[-1].message, 10,
               "diagnostics WARN: suspended")
    probe.send(100.0, 500.0, ALT)
    vehicle.wait_heartbeats(2)
    assert not [r for r in vehicle.commands(mav2.MAV_CMD_COMPONENT_ARM_DISARM)
                if r.time > t_back] and vehicle.on_ground
    assert proc.poll() is None
    answer = probe.resume()
    assert answer.success, answer.message
    probe.send(100.0, 500.0, ALT)
    vehicle.wait_for(lambda: near(vehicle, 100, 500) and vehicle.altitude > ALT - 2, 15,
                     "take-off and waypoint after ~/resume")


def test_mission_ending_away_from_final_is_reported_failed(launch, probe, vehicle, tmp_path):
    from conftest import TINY, write_scenario
    scenario = write_scenario(tmp_path, TINY)     # 8 Wh: about 8 flying steps
    proc = launch(f"fcu_url:={vehicle.url}", f"scenario:={scenario}", "publish_state:=true",
                  *FAST)
    probe.wait(lambda: probe.states, 30, "the first uav/state")
    probe.wait(lambda: probe.waypoint_pub.get_subscription_count() > 0, 10, "matching")
    while not probe.states[-1].done:               # hover at the start until the end
        count = len(probe.states)
        assert count < 20, "the mission never ended"
        probe.send(0.0, 0.0, ALT)
        probe.wait(lambda: len(probe.states) > count, 10, f"state {count}")
    batteries = [s.battery_wh for s in probe.states]
    assert batteries[0] == TINY["uav"]["battery_wh"]
    assert all(b < a for a, b in zip(batteries, batteries[1:]))   # a flying step each
    probe.wait(lambda: probe.mission and "mission FAILED" in probe.mission[-1].message, 10,
               "the failure on /diagnostics")
    assert probe.mission[-1].level == DiagnosticStatus.ERROR
    assert "away from final_m (400, 400)" in log_of(proc)
    # The latched ~/mission_report reaches a subscriber that joins after the mission.
    reports = []
    with probe.lock:
        probe.node.create_subscription(DiagnosticStatus, "/mavlink_bridge_node/mission_report",
                                       probe._keep(reports), LATCHED)
    probe.wait(lambda: reports, 10, "the latched ~/mission_report")
    values = {kv.key: kv.value for kv in reports[-1].values}
    assert len(reports) == 1 and reports[-1].level == DiagnosticStatus.ERROR
    assert reports[-1].message.startswith("mission FAILED: done after")
    assert (values["outcome"], values["at_final"]) == ("done away from final", "false")
    assert (values["x_m"], values["y_m"]) == ("0", "0")
    assert int(values["steps"]) == len(probe.states) - 1
    vehicle.wait_for(lambda: vehicle.on_ground and not vehicle.armed, 15, "landed")
    assert near(vehicle, 0, 0) and len(vehicle.commands(mav2.MAV_CMD_NAV_LAND)) == 1
    probe.send(100.0, 0.0, ALT)
    probe.wait(lambda: "the mission is over" in log_of(proc), 5, "the waypoint dropped")
    t0 = time.monotonic()
    vehicle.wait_heartbeats(2)
    assert [r for r in vehicle.commands() if r.time > t0] == [] and proc.poll() is None


def test_sigint_lands_the_vehicle(launch, vehicle):
    # The default heartbeat timeout: a bridge stalled by a loaded machine keeps its link,
    # and the test waits for the bridge's own events, not for times.
    proc = launch(f"fcu_url:={vehicle.url}", f"scenario:={SCENARIO}", "arm_retry_s:=0.2",
                  "min_step_s:=0.05")
    wait_for(lambda: "airborne at" in log_of(proc), 60, "the bridge airborne")
    vehicle.wait_for(lambda: vehicle.armed and vehicle.altitude > ALT - 2, 30, "take-off")
    t_signal = time.monotonic()
    proc.send_signal(signal.SIGINT)
    assert proc.wait(60) == 0
    assert "shutting down while flying: landing" in log_of(proc)
    lands = vehicle.commands(mav2.MAV_CMD_NAV_LAND)
    assert lands and all(r.time > t_signal for r in lands)   # the shutdown's landing only
    vehicle.wait_for(lambda: vehicle.on_ground and not vehicle.armed, 30, "landed")


@pytest.mark.parametrize("url", [
    "nonsense", "tcp:127.0.0.1:notaport", "udpin:127.0.0.1", "/dev/ttyS0,99999999999999999999",
    "tcp:127.0.0.1:99999999999999999999", "/dev/ttyS0,0", "udpout:127.0.0.1:70000",
    "/dev/uav-ls-rl-no-such-port,57600", "tcp:" + "h" * 300 + ":5760"])
def test_bad_fcu_url_exits_2_with_one_line(ros_env, url):
    result = subprocess.run(node_command(f"fcu_url:={url}"), env=ros_env, capture_output=True,
                            text=True, timeout=60, start_new_session=True)
    assert result.returncode == 2
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert len(lines) == 1 and "fcu_url" in lines[0] and "Traceback" not in lines[0]
