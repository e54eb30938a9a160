# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""ArduCopter SITL as a child process, for the tests and benchmarks that fly the real autopilot.

``UAV_LS_RL_SITL`` names a ``run-sitl``-style launcher (``-I N``, ``--speedup S``, ``-w``,
other options passed to ``arducopter``). Each :class:`Sitl` runs in its own temporary
directory (SITL writes ``eeprom.bin`` and logs there) on an instance number claimed with a
``flock`` (:mod:`autopilot_support`) whose TCP ports 5760+10N are free, so several run side
by side and parallel test runs never share one. Extra parameters go into a defaults file
written there.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import subprocess
import time
from pathlib import Path

import autopilot_support
from autopilot_support import AutopilotMonitor, ChildAutopilot, port_free

SITL_ENV = "UAV_LS_RL_SITL"
SPEEDUP = 10
#: A battery the mission cannot exhaust: the scenario's model then governs the mission.
LARGE_BATTERY = {"SIM_BATT_CAP_AH": 1000.0, "BATT_CAPACITY": 1000000.0}
MISSION_PARM = Path(__file__).resolve().parent.parent / "config" / "ardupilot_mission.parm"
#: SITL's clock runs SPEEDUP times faster: the companion-loss timeout, 2 s of wall clock,
#: and a bridge heartbeat at 10 Hz of wall clock (1 Hz of SITL's time).
SCALED = {"FS_GCS_TIMEOUT": 20.0}
HEARTBEAT_RATE_HZ = 10.0
#: Instance numbers the tests use (ports 5760+10N .. 5763+10N).
INSTANCES = range(1, 60)


def parm_file(path: Path = MISSION_PARM) -> dict[str, float]:
    """The parameters of a ``.parm`` file (``NAME VALUE`` lines, ``#`` comments)."""
    values = {}
    for line in path.read_text().splitlines():
        fields = line.split("#", 1)[0].split()
        if fields:
            values[fields[0]] = float(fields[1])
    return values


def mission_params(**changes: float) -> dict[str, float]:
    """``config/ardupilot_mission.parm``, a large battery and the scaled timeout."""
    return {**parm_file(), **LARGE_BATTERY, **SCALED, **changes}


def launcher() -> Path | None:
    """The launcher named by ``UAV_LS_RL_SITL``, or ``None`` (the SITL tests skip)."""
    return autopilot_support.launcher(SITL_ENV)


def skip_reason() -> str:
    """Why the SITL tests do not run here."""
    return (f"{SITL_ENV} does not name a run-sitl launcher (set it to the path of "
            "ArduCopter SITL's run-sitl to fly the real autopilot)")


def _ports_free(instance: int) -> bool:
    """SITL instance N listens on TCP 5760+10N (serial0), +2 (serial1) and +3 (serial2)."""
    return all(port_free(5760 + 10 * instance + k) for k in (0, 2, 3))


def _runnable(path: Path, workdir: Path) -> Path:
    """The launcher, or a copy of its folder with the run bits set if they are missing."""
    if os.access(path, os.X_OK) and all(os.access(p, os.X_OK) for p in path.parent.iterdir()
                                        if p.name == "arducopter"):
        return path
    copy = workdir / "sitl"
    shutil.copytree(path.parent, copy)
    for item in copy.iterdir():
        item.chmod(item.stat().st_mode | stat.S_IWUSR | stat.S_IXUSR)
    return copy / path.name


class Sitl(ChildAutopilot):
    """One ArduCopter SITL: ``url`` for the bridge (serial0), ``monitor_url`` for a watcher."""

    def __init__(self, params: dict[str, float] | None = None, speedup: int = SPEEDUP):
        path = launcher()
        if path is None:
            raise RuntimeError(skip_reason())
        super().__init__("sitl", INSTANCES, _ports_free, "sitl.log")
        try:
            run = _runnable(path, self.workdir)
            self.args = [str(run), "-I", str(self.instance), "--speedup", str(speedup)]
            if params:
                extra = self.workdir / "extra.parm"
                extra.write_text("".join(f"{k} {v}\n" for k, v in params.items()))
                self.args += ["--defaults", f"{run.parent / 'copter.parm'},{extra}"]
            self.port = 5760 + 10 * self.instance
            self._launch(wipe=True)
        except BaseException:
            self.stop()
            raise

    def _launch(self, wipe: bool) -> None:
        self._spawn(self.args + (["-w"] if wipe else []))
        deadline = time.monotonic() + 30
        while port_free(self.port):
            if self.process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"SITL did not listen on {self.port}: "
                                   f"{self.log_path.read_text()[-500:]}")
            time.sleep(0.05)

    def reboot(self) -> None:
        """Restart the autopilot as a power cycle does: same instance and saved state."""
        self._kill()
        self._launch(wipe=False)

    @property
    def url(self) -> str:
        """``fcu_url`` of serial0 (SITL's clock starts when a client connects here)."""
        return f"tcp:127.0.0.1:{self.port}"

    @property
    def monitor_url(self) -> str:
        """serial1, for a second client watching the vehicle."""
        return f"tcp:127.0.0.1:{self.port + 2}"


class Monitor(AutopilotMonitor):
    """A second MAVLink client on SITL's serial1: an independent witness of the vehicle."""

    NAME = "SITL"

    def __init__(self, url: str):
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil
        conn = mavutil.mavlink_connection(url, source_system=254, retries=5)
        conn.wait_heartbeat(timeout=30)
        self._watch(conn, position_interval_us=2e5)


def start_controller(sitl: Sitl, log=None, **changes):
    """A :class:`FlightController` on ``sitl`` with wall-clock timeouts for the speedup.

    It records its completed steps in ``controller.steps``.
    """
    from uav_ls_rl.mavlink import BridgeConfig, FlightController
    values = dict(fcu_url=sitl.url, altitude_m=40.0, min_step_s=0.05, arm_retry_s=0.5,
                  takeoff_timeout_s=60.0, land_timeout_s=60.0,
                  heartbeat_rate_hz=HEARTBEAT_RATE_HZ)
    values.update(changes)
    controller = FlightController(BridgeConfig(**values), log=log)
    controller.steps = []
    controller.on_step = controller.steps.append
    controller.start()
    return controller


def wait_landed_near(monitor: Monitor, points, radius_m: float, timeout: float,
                     what: str) -> tuple[tuple[float, float], float]:
    """Wait for a landing near one of ``points``; return it and the wall seconds taken."""
    start = time.monotonic()
    monitor.wait(lambda m: m.landed_near(points, radius_m) is not None, timeout,
                 f"{what}: landed and disarmed within {radius_m:g} m of one of {points}")
    return monitor.landed_near(points, radius_m), time.monotonic() - start


def evaluate_figure(scenario: str) -> dict:
    """What ``uav-ls-rl evaluate --json`` reports for the shipped weights."""
    import json
    import sys
    out = subprocess.run([sys.executable, "-m", "uav_ls_rl.cli", "evaluate", "--scenario",
                          scenario, "--json"], capture_output=True, text=True, check=True,
                         timeout=300)
    return json.loads(out.stdout)


def bridge_reports(context):
    """A node keeping the bridge's latched ``~/mission_report`` (``.reports``, in order)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.node import Node
    from uav_ls_rl.nodes.bridge_report import REPORT_TOPIC
    from uav_ls_rl.nodes.common import LATCHED_QUEUE

    node = Node("bridge_report_reader", context=context)
    node.reports = []
    node.create_subscription(DiagnosticStatus, REPORT_TOPIC, node.reports.append,
                             LATCHED_QUEUE)
    return node


def fly_mission(sitl: Sitl, scenario: str, min_step_s: float, log_dir: Path,
                timeout_s: float, domain: int, bridge_params: dict | None = None) -> dict:
    """Fly a whole mission: policy_node + channel_node + the bridge on SITL.

    The bridge gets only ``fcu_url``, ``scenario``, ``publish_state`` and ``min_step_s``
    (plus ``bridge_params``), the policy ``state_timeout_s``; the channel answers with
    expected rates so that the tally compares with ``evaluate``. Returns the observed
    mission, the wall time, the bridge's waypoint -> setpoint latencies, its log and its
    ``~/mission_report`` (``bridge_report``: the values by key, ``None`` when none came).
    """
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.scenario import load_scenario
    try:
        from uav_ls_rl.nodes.harness import NodeGroup, Observing
    except ImportError:
        from uav_ls_rl.commands.demo import NodeGroup, Observing

    model = MissionModel(load_scenario(scenario))
    deadline = time.monotonic() + timeout_s
    observing = Observing(domain, model, extra=(bridge_reports,))
    with observing as (observer, _), NodeGroup(domain, log_dir) as group:
        started = time.monotonic()
        bridge = group.start("mavlink_bridge_node", {
            "fcu_url": sitl.url, "scenario": scenario, "publish_state": True,
            "min_step_s": min_step_s, **(bridge_params or {})})
        group.start("channel_node", {"scenario": scenario, "expected": True})

        def wait(condition, what):
            while not condition():
                group.check_alive()
                if time.monotonic() > deadline:
                    raise AssertionError(f"timed out waiting for {what}; bridge log:\n"
                                         f"{bridge.tail(15)}")
                time.sleep(0.05)

        wait(lambda: observer.matched("/sum_rate") and observer.matched("/uav/state"),
             "bridge and channel")
        group.start("policy_node", {"scenario": scenario, "state_timeout_s": 30.0,
                                    "min_subscribers": 2})
        wait(lambda: observer.done, "a done state")
        done_s = time.monotonic() - started
        wait(lambda: "mission over: landed" in bridge.output(), "the landing after done")
        landed_s = time.monotonic() - started
        wait(lambda: observing.extra_nodes[0].reports, "the bridge's ~/mission_report")
    # after the shutdown: the log has the latency summary
    return _flown(observer, model, done_s, landed_s, bridge.output(),
                  observing.extra_nodes[0].reports)


def _flown(observer, model, done_s: float, landed_s: float, bridge_log: str,
           reports: list) -> dict:
    """What :func:`fly_mission` and :func:`fly_flight_launch` report of a mission."""
    from uav_ls_rl.nodes.mission_report import report_values
    result, expected, _ = observer.result()
    latency = re.search(r"latency: p50 ([\d.]+) ms, max ([\d.]+) ms over (\d+)", bridge_log)
    return dict(result=result, expected=expected, states=[s for _, s in observer.states],
                done_s=done_s, landed_s=landed_s, bridge_log=bridge_log, model=model,
                latency_ms=tuple(float(v) for v in latency.groups()) if latency else None,
                bridge_report=report_values(reports[-1]) if reports else None,
                bridge_report_text=reports[-1].message if reports else "")


def fly_flight_launch(sitl: Sitl, scenario: str, min_step_s: float, log_dir: Path,
                      timeout_s: float, domain: int, install: Path,
                      bridge_params: dict | None = None) -> dict:
    """The mission of :func:`fly_mission`, started as a pilot does: ``flight.launch.py``.

    ``ros2 launch uav_ls_rl flight.launch.py fcu_url:=... scenario:=... min_step_s:=...
    params_file:=...`` on the colcon-built package (``launch_support``). The params file is
    the installed ``params.yaml`` with the policy's ``state_timeout_s`` and
    ``min_subscribers``, expected rates and ``bridge_params`` in the bridge's section.
    Returns what :func:`fly_mission` does, with ``bridge_parameters`` (each parameter of
    that section as the running bridge holds it) and ``bridge_section`` (the file's).
    """
    import yaml
    from launch_support import Launched, shipped_params
    from uav_ls_rl.mission import MissionModel
    from uav_ls_rl.nodes.harness import Observing
    from uav_ls_rl.scenario import load_scenario

    params = shipped_params(install)
    params["/**/policy_node"]["ros__parameters"].update(state_timeout_s=30.0, min_subscribers=2)
    params["/**/channel_node"]["ros__parameters"]["expected"] = True
    section = params["/**/mavlink_bridge_node"]["ros__parameters"]
    section.update(bridge_params or {})
    params_file = log_dir / "flight_params.yaml"
    params_file.write_text(yaml.safe_dump(params))
    model = MissionModel(load_scenario(scenario))
    deadline = time.monotonic() + timeout_s
    observing = Observing(domain, model, extra=(bridge_reports,))
    with observing as (observer, context), \
            Launched(install, domain, log_dir, "flight.launch.py", f"fcu_url:={sitl.url}",
                     f"scenario:={scenario}", f"min_step_s:={min_step_s}",
                     f"params_file:={params_file}") as launched:
        started = time.monotonic()
        held = launched.parameters(context, "/mavlink_bridge_node", section)
        launched.wait_for(lambda: observer.done, deadline - time.monotonic(), "a done state")
        done_s = time.monotonic() - started
        launched.wait_for(lambda: "mission over: landed" in launched.output(),
                          deadline - time.monotonic(), "the landing after done")
        landed_s = time.monotonic() - started
        launched.wait_for(lambda: observing.extra_nodes[0].reports,
                          deadline - time.monotonic(), "the bridge's ~/mission_report")
        code = launched.interrupt()
        lines = launched.output().splitlines()
    flown = _flown(observer, model, done_s, landed_s,
                   "\n".join(line for line in lines if "mavlink_bridge_node" in line),
                   observing.extra_nodes[0].reports)
    flown.update(bridge_parameters=held, bridge_section=section, launch_code=code,
                 launch_log="\n".join(lines))
    return flown
