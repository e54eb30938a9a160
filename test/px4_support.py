# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""PX4 SITL (SIH quadcopter) as a child process, for the tests that fly real PX4.

``UAV_LS_RL_PX4_SITL`` names a ``run-px4-sitl``-style launcher (``-i N``, ``-w DIR``,
``-s SPEED``). Each :class:`Px4Sitl` runs in its own temporary directory on an instance
number claimed with a ``flock`` (:mod:`autopilot_support`: parallel test runs never share
one) whose UDP ports are free: PX4 instance N sends to 14540+N (offboard, the bridge's
link) and binds 14580+N, 18570+N (GCS) and 14280+N (payload, which sends to 14030+N: the
monitor's link). The suite's own MAVLink test vehicles bind ephemeral ports (32768 and
up), ArduCopter SITL TCP 5760+10N: none of these. Instances above 9 all send to 14549, so
only 0..9 are used.

The launcher's folder may hold ``bin/px4-*`` as small files naming ``px4`` where links
were (a copy that flattened them): PX4's startup needs the links, so such a folder is
copied into the temporary directory with the links made again.
"""

from __future__ import annotations

import os
import shutil
import socket
import struct
import time
from pathlib import Path

import autopilot_support
from autopilot_support import AutopilotMonitor, ChildAutopilot, port_free, REAL32

PX4_ENV = "UAV_LS_RL_PX4_SITL"
#: Lockstep speed factor: PX4's clock runs this much faster than the wall clock.
SPEED = 5
INSTANCES = range(10)
MISSION_PARAMS = Path(__file__).resolve().parent.parent / "config" / "px4_mission.params"
#: QGroundControl's parameter file type MAV_PARAM_TYPE_INT32 (REAL32 is 9).
INT32 = 6


def launcher() -> Path | None:
    """The launcher named by ``UAV_LS_RL_PX4_SITL``, or ``None`` (the PX4 tests skip)."""
    return autopilot_support.launcher(PX4_ENV)


def skip_reason() -> str:
    """Why the PX4 tests do not run here."""
    return (f"{PX4_ENV} does not name a run-px4-sitl launcher (set it to the path of "
            "PX4 SITL's run-px4-sitl to fly real PX4)")


def params_file(path: Path = MISSION_PARAMS) -> dict[str, tuple[float, int]]:
    """A QGroundControl parameter file: ``{name: (value, type)}``."""
    values = {}
    for line in path.read_text().splitlines():
        fields = line.split("#", 1)[0].split()
        if fields:
            values[fields[2]] = (float(fields[3]), int(fields[4]))
    return values


#: PX4's clock runs SPEED times faster: offboard loss after 3 s of wall clock (PX4's rcS
#: would make it 0.5 s, which a bridge on a loaded machine can miss).
SCALED = {"COM_OF_LOSS_T": (3.0 * SPEED, REAL32)}
#: A simulated battery that drains over a day of PX4's time: the scenario's model then
#: governs the mission.
LARGE_BATTERY = {"SIM_BAT_DRAIN": (86400.0, REAL32)}


def mission_params(large_battery: bool = True) -> dict[str, tuple[float, int]]:
    """``config/px4_mission.params``, the scaled timeout and (by default) a large battery."""
    return {**params_file(), **SCALED, **(LARGE_BATTERY if large_battery else {})}


def _ports_free(instance: int) -> bool:
    """PX4 instance N's UDP ports (see above) are free."""
    return all(port_free(p + instance, socket.SOCK_DGRAM, "0.0.0.0")
               for p in (14540, 14580, 18570, 14280, 14030, 13030, 19450))


def _runnable(path: Path, workdir: Path) -> Path:
    """A copy of the launcher's folder where ``bin/px4-*`` are the links to ``px4`` again.

    PX4's startup script calls ``px4-param``, ``px4-commander`` ...: links to the one
    binary, which a copy that flattened links into small files (or dropped the run bits)
    no longer has.
    """
    bin_dir = path.parent / "bin"
    if all(p.is_symlink() or os.access(p, os.X_OK) for p in bin_dir.iterdir()):
        return path
    copy = workdir / "px4-sitl"
    shutil.copytree(path.parent, copy, symlinks=True)
    for item in copy.rglob("*"):
        if not item.is_symlink():
            item.chmod(item.stat().st_mode | 0o700)
    for item in (copy / "bin").iterdir():
        if item.name.startswith("px4-") and not item.is_symlink() \
                and item.stat().st_size < 64 and item.read_text().strip() == "px4":
            item.unlink()
            item.symlink_to("px4")
    return copy / path.name


class Px4Sitl(ChildAutopilot):
    """One PX4 SITL: ``url`` for the bridge (offboard link), ``monitor_url`` for a witness."""

    def __init__(self, params: dict[str, tuple[float, int]] | None = None, speed: int = SPEED):
        path = launcher()
        if path is None:
            raise RuntimeError(skip_reason())
        super().__init__("px4", INSTANCES, _ports_free, "px4.log")
        self.speed = speed
        self.params = dict(params or {})
        self.boots = 0
        try:
            run = _runnable(path, self.workdir)
            (self.workdir / "rootfs").mkdir()
            self.args = [str(run), "-i", str(self.instance), "-w",
                         str(self.workdir / "rootfs"), "-s", str(speed)]
            self._launch()
        except BaseException:
            self.stop()
            raise

    def _launch(self) -> None:
        self.boots += 1
        self._log_start = self.log_path.stat().st_size
        self._spawn(self.args)
        self.wait_log("Startup script returned successfully", 60)
        if self.params:   # again after a reboot: PX4's rcS resets the timeouts
            self.set_params(self.params)

    def wait_log(self, text: str, timeout: float) -> None:
        """Wait until PX4 prints ``text`` in this boot's output."""
        deadline = time.monotonic() + timeout
        while text not in self.boot_log():
            if self.process.poll() is not None or time.monotonic() > deadline:
                tail = self.boot_log()[-800:]
                raise RuntimeError(f"PX4 did not print {text!r}: {tail}")
            time.sleep(0.05)

    def boot_log(self) -> str:
        """What PX4 printed since its last (re)start."""
        with open(self.log_path, "rb") as log:
            log.seek(self._log_start)
            return log.read().decode(errors="replace")

    def set_params(self, params: dict[str, tuple[float, int]]) -> None:
        """PARAM_SET each parameter over the monitor link, confirmed by PX4's echo."""
        monitor = Px4Monitor(self.monitor_url)
        try:
            for name, (value, kind) in params.items():
                monitor.set_param(name, value, kind)
        finally:
            monitor.close()

    def reboot(self) -> None:
        """Kill PX4 and start it again as a power cycle does: same instance, saved params."""
        self._kill()
        self._launch()

    def ready_to_arm(self, timeout: float = 60.0, passes: int = 3) -> None:
        """Wait until PX4's prearm checks pass in ``passes`` SYS_STATUS reports in a row."""
        monitor = Px4Monitor(self.monitor_url)
        try:
            monitor.wait(lambda m: m.prearm_passes >= passes, timeout,
                         "PX4's prearm checks to pass")
        finally:
            monitor.close()

    @property
    def url(self) -> str:
        """``fcu_url`` of the offboard link (PX4 sends to 14540+N)."""
        return f"udpin:0.0.0.0:{14540 + self.instance}"

    @property
    def monitor_url(self) -> str:
        """The payload link (PX4 sends to 14030+N), for a second client watching the vehicle.

        PX4 answers the first peer a link hears from and no other, so every monitor listens
        on the port PX4 sends to from its start (one monitor at a time).
        """
        return f"udpin:127.0.0.1:{14030 + self.instance}"


def _int32_as_float(value: int) -> float:
    """PX4 carries an INT32 parameter's bytes in PARAM_SET's float field."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def _param_value(msg) -> float:
    if msg.param_type == INT32:
        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
    return msg.param_value


class Px4Monitor(AutopilotMonitor):
    """A second MAVLink client on PX4's payload link: an independent witness of the vehicle.

    It answers what :class:`sitl_support.Monitor` does (``armed``, ``custom_mode``, ``ned``,
    ``heartbeats``, ``changes``, :meth:`wait`, :meth:`landed_at`), from PX4's own messages,
    and keeps PX4 hearing from it.
    """

    NAME = "PX4"

    def __init__(self, url: str, timeout: float = 30.0):
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil
        self.mavlink = mavutil.mavlink
        self.conn = mavutil.mavlink_connection(url, source_system=254)
        deadline = time.monotonic() + timeout
        while True:
            self._heartbeat()
            if self.conn.wait_heartbeat(timeout=1.0) is not None:
                break
            if time.monotonic() > deadline:
                raise AssertionError(f"no HEARTBEAT from PX4 on {url}")
        self._beat = 0.0
        #: SYS_STATUS reports in a row whose health has PX4's prearm checks passing.
        self.prearm_passes = 0
        self._watch(self.conn, position_interval_us=1e5)

    def _heartbeat(self) -> None:
        # Not a ground station's (MAV_TYPE_GCS): PX4's GCS-link-loss failsafe stays the
        # mission's business, not the witness's.
        self.conn.mav.heartbeat_send(self.mavlink.MAV_TYPE_GENERIC,
                                     self.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def _before_poll(self) -> None:
        if time.monotonic() - self._beat > 0.5:
            self._beat = time.monotonic()
            self._heartbeat()

    def _is_vehicle(self, msg) -> bool:
        return msg.get_srcComponent() == 1 and msg.autopilot == self.mavlink.MAV_AUTOPILOT_PX4

    def _other(self, msg) -> None:
        if msg.get_type() == "SYS_STATUS":
            passing = msg.onboard_control_sensors_health & self.mavlink.MAV_SYS_STATUS_PREARM_CHECK
            self.prearm_passes = self.prearm_passes + 1 if passing else 0

    def _param_wire(self, value: float, kind: int) -> float:
        """INT32 byte-wise in the float field, as PX4 wants it."""
        return _int32_as_float(value) if kind == INT32 else float(value)

    def _param_value(self, msg) -> float:
        return _param_value(msg)

    def set_mode(self, name: str) -> int:
        """MAV_CMD_DO_SET_MODE to a PX4 mode named as pymavlink's ``px4_map`` names it."""
        from uav_ls_rl.mavlink.autopilots import Px4
        return self.command(self.mavlink.MAV_CMD_DO_SET_MODE, *Px4().set_mode_params(name))

    def get_param(self, name: str, timeout: float = 10.0) -> float | None:
        """A parameter's value (INT32 decoded); ``None`` if PX4 has no such parameter."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.conn.mav.param_request_read_send(self.conn.target_system,
                                                  self.conn.target_component, name.encode(), -1)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                msg = self.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
                if msg is not None and msg.param_id == name:
                    return _param_value(msg)
        return None

    def set_param(self, name: str, value: float, kind: int = REAL32,
                  timeout: float = 10.0) -> None:
        """PARAM_SET (INT32 byte-wise, as PX4 wants it), confirmed by PX4's echo."""
        wire = _int32_as_float(value) if kind == INT32 else float(value)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.conn.mav.param_set_send(self.conn.target_system, self.conn.target_component,
                                         name.encode(), wire, kind)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                msg = self.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
                if msg is not None and msg.param_id == name \
                        and abs(_param_value(msg) - value) < 1e-3:
                    return
        raise AssertionError(f"PX4 did not confirm {name} = {value}")
