# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A launch file run as ``ros2 launch`` runs it, with the real ROS 2 launch system.

``launch`` and ``launch_ros`` are not on the package index; ``.ci/run`` adds them to the
venv with ``../shared/ros2-launch/install-into`` when that folder lies beside the
checkout, and the launch tests skip, saying why, where they are missing. A launch runs
in a child process (``python -m uav_ls_rl.nodes.launcher uav_ls_rl FILE ...``: a
``launch.LaunchService`` including the file) in its own process group, with the
environment of a sourced colcon workspace: the package's install folder first on
``AMENT_PREFIX_PATH`` and ``PYTHONPATH``. SIGINT to the group ends it, as Ctrl-C ends
``ros2 launch``.
"""

from __future__ import annotations

import importlib.util
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from nodes_support import group_alive, installed_env

#: Where ``install-into VENV`` builds the message package that ``launch_ros`` imports.
COMPOSITION = "composition_interfaces"
INSTALL_HINT = ('eval "$(../shared/ros2-launch/install-into .venv)" (.ci/run does it when '
                "../shared/ros2-launch lies beside the checkout)")
_ESCAPES = re.compile(r"\x1b\[[0-9;]*m")


def composition_prefix() -> Path | None:
    """The ``composition_interfaces`` prefix: on ``AMENT_PREFIX_PATH``, or in the venv."""
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    for prefix in [p for p in prefixes if p] + [str(Path(sys.prefix) / "ros2-launch" /
                                                    COMPOSITION)]:
        if (Path(prefix) / "share" / COMPOSITION).is_dir():
            return Path(prefix)
    return None


def skip_reason() -> str | None:
    """Why launch files cannot run here, or ``None``."""
    missing = [name for name in ("launch", "launch_ros")
               if importlib.util.find_spec(name) is None]
    if missing:
        return (f"the ROS 2 launch system is not installed ({', '.join(missing)} missing): "
                + INSTALL_HINT)
    if composition_prefix() is None:
        return f"{COMPOSITION}, which launch_ros imports, is not built: " + INSTALL_HINT
    return None


def launch_env(install: Path, domain: int, log_dir: Path) -> dict[str, str]:
    """A sourced workspace with the launch system, on a private domain."""
    env = installed_env(install, domain)
    prefix = composition_prefix()
    site = next(prefix.glob("lib/python3*/site-packages"))
    for key, value in (("AMENT_PREFIX_PATH", str(prefix)), ("PYTHONPATH", str(site)),
                       ("LD_LIBRARY_PATH", str(prefix / "lib"))):
        parts = [p for p in env.get(key, "").split(os.pathsep) if p]
        if value not in parts:
            env[key] = os.pathsep.join(parts + [value])
    env["AMENT_PREFIX_PATH"] += os.pathsep + sys.prefix      # the ros-jazzy wheels
    env["ROS_LOG_DIR"] = str(log_dir / "ros_log")
    return env


def launch_command(launch_file: str, *arguments: str) -> list[str]:
    """The ``ros2 launch uav_ls_rl FILE ...`` of this suite (a path runs that file)."""
    where = [launch_file] if os.sep in launch_file else ["uav_ls_rl", launch_file]
    return [sys.executable, "-m", "uav_ls_rl.nodes.launcher", *where, *arguments]


def run_launcher(install: Path, domain: int, log_dir: Path, *words: str,
                 timeout: float = 60) -> subprocess.CompletedProcess:
    """``python -m uav_ls_rl.nodes.launcher WORDS`` that is expected to end by itself."""
    return subprocess.run([sys.executable, "-m", "uav_ls_rl.nodes.launcher", *words],
                          cwd=log_dir, env=launch_env(install, domain, log_dir),
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, start_new_session=True)


def run_launch(install: Path, domain: int, log_dir: Path, launch_file: str,
               *arguments: str) -> subprocess.CompletedProcess:
    """A launch that is expected to end by itself (a refused argument)."""
    return run_launcher(install, domain, log_dir, *launch_command(launch_file, *arguments)[3:])


class Launched:
    """A launch running in its own process group; leaving the ``with`` interrupts it."""

    def __init__(self, install: Path, domain: int, log_dir: Path, launch_file: str,
                 *arguments: str):
        self.log_path = log_dir / "launch.log"
        with open(self.log_path, "ab") as log:
            self.process = subprocess.Popen(
                launch_command(launch_file, *arguments), cwd=log_dir,
                env=launch_env(install, domain, log_dir), stdin=subprocess.DEVNULL,
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    def output(self) -> str:
        """What launch and its processes printed so far, without colour codes."""
        return _ESCAPES.sub("", self.log_path.read_text(errors="replace"))

    def check(self) -> None:
        """``AssertionError`` if the launch ended or one of its processes died."""
        text = self.output()
        died = [line for line in text.splitlines() if "process has died" in line]
        code = self.process.poll()
        if died or code is not None:
            state = "is running" if code is None else f"exited with code {code}"
            tail = "\n".join(text.splitlines()[-15:])
            raise AssertionError(f"launch {state}; {'; '.join(died)}\n{tail}")

    def wait_for(self, condition, timeout: float, what: str):
        """Poll ``condition`` while every process lives; ``AssertionError`` after ``timeout``."""
        deadline = time.monotonic() + timeout
        while True:
            value = condition()
            if value:
                return value
            self.check()
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout:g} s waiting for {what}:\n"
                                     + "\n".join(self.output().splitlines()[-15:]))
            time.sleep(0.05)

    def parameters(self, context, node_name: str, names, timeout: float = 30) -> dict:
        """:func:`node_parameters` of one of the launch's nodes; a dead process says why not."""
        try:
            return node_parameters(context, node_name, list(names), timeout)
        except AssertionError:
            self.check()
            raise

    def interrupt(self, timeout: float = 30) -> int:
        """Ctrl-C: SIGINT to the process group; the launch's exit code once all have ended."""
        _signal(self.process.pid, signal.SIGINT)
        try:
            code = self.process.wait(timeout=timeout)
            deadline = time.monotonic() + timeout
            while group_alive(self.process.pid) and time.monotonic() < deadline:
                time.sleep(0.05)
            return code
        finally:
            _signal(self.process.pid, signal.SIGKILL)
            self.process.wait()

    def __enter__(self) -> "Launched":
        return self

    def __exit__(self, *exc) -> None:
        if self.process.poll() is None or group_alive(self.process.pid):
            self.interrupt(timeout=10)


def _signal(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)
    except ProcessLookupError:
        pass


def node_parameters(context, node_name: str, names: list[str], timeout: float = 20) -> dict:
    """The values a running node holds for ``names``, through its ``get_parameters`` service."""
    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import parameter_value_to_python

    node = rclpy.create_node("parameter_reader", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(GetParameters, f"{node_name}/get_parameters")
        if not client.wait_for_service(timeout_sec=timeout):
            raise AssertionError(f"no {node_name}/get_parameters service in {timeout:g} s")
        deadline = time.monotonic() + timeout
        while True:   # a request sent while the service is still matching can be lost
            future = client.call_async(GetParameters.Request(names=list(names)))
            executor.spin_until_future_complete(future, timeout_sec=2.0)
            if future.done():
                return {name: parameter_value_to_python(value)
                        for name, value in zip(names, future.result().values)}
            client.remove_pending_request(future)
            if time.monotonic() > deadline:
                raise AssertionError(f"{node_name}/get_parameters did not answer in "
                                     f"{timeout:g} s")
    finally:
        executor.shutdown()
        node.destroy_node()


def shipped_params(install: Path) -> dict:
    """The installed ``config/params.yaml``, as a dictionary."""
    import yaml
    return yaml.safe_load((install / "share" / "uav_ls_rl" / "config" /
                           "params.yaml").read_text())
