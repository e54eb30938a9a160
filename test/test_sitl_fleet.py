# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""A fleet of two on two ArduCopter SITLs: each its own instance and bridge, kept apart.

Each SITL (its own instance number, speedup 10, the mission's parameters) is flown by a
``mavlink_bridge_node`` in its UAV's namespace, with the bridge's origin at that UAV's
start point: each autopilot's home is its UAV's start. The fleet's shared nodes and each
UAV's ``fleet_policy_node`` fly the small fleet scenario to its end with fleet weights
trained in the test (some 600 missions, seconds): each UAV's tally is the figure
``evaluate --json`` gives for the same weights. A monitor on
each SITL's second port follows the vehicles in the autopilots' own positions; they never
come within one cell of each other, so none lands on a spot another holds and none meets
another at a point. Runs when ``UAV_LS_RL_SITL`` names a ``run-sitl`` launcher.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import threading
import time

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from nodes_support import free_domain, NodeGroup, REPO  # noqa: E402
from sitl_support import (HEARTBEAT_RATE_HZ, launcher, mission_params, Monitor,  # noqa: E402
                          Sitl, skip_reason)

from uav_ls_rl.fleet import FleetModel  # noqa: E402
from uav_ls_rl.scenario import load_fleet  # noqa: E402

pytestmark = pytest.mark.skipif(launcher() is None, reason=skip_reason())

FLEET_TWO = REPO / "test" / "fleet_two.yaml"
#: Wall seconds of one landed step at speedup 10.
MIN_STEP_S = 0.3
#: Position jitter the check of one cell's distance allows (m).
JITTER_M = 10.0
#: On the ground: below this height (m); on a spot: within this distance of it (m).
GROUND_M, ON_SPOT_M = 1.0, 5.0


class Watch:
    """Both monitors polled in a thread: each vehicle's grid position, the closest approaches.

    ``closest_m``: of the two vehicles at any time (both in flight between points);
    ``closest_on_spot_m``: of a vehicle to another that is on the ground on a spot.
    """

    def __init__(self, sitls, origins, spots):
        self.sitls, self.origins, self.spots = sitls, origins, spots
        self.monitors: list[Monitor] = []
        self.closest_m = self.closest_on_spot_m = math.inf
        self.rests = 0   # polls that saw a vehicle on the ground on a spot
        self.error: BaseException | None = None
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def grid_xy(self, u: int):
        """UAV ``u``'s position in grid metres from its autopilot's local NED, or None."""
        ned = self.monitors[u].ned
        if ned is None:
            return None
        north, east, _ = ned
        origin_north, origin_east = self.origins[u]
        return east - origin_east, north - origin_north

    def on_spot(self, u: int, point) -> bool:
        """Whether UAV ``u`` is on the ground on a landing spot."""
        return -self.monitors[u].ned[2] < GROUND_M and any(
            math.dist(point, spot) <= ON_SPOT_M for spot in self.spots)

    def _run(self) -> None:
        try:
            monitors = [Monitor(s.monitor_url) for s in self.sitls]
            if not all(m.conn.target_system for m in monitors):
                raise RuntimeError("a monitor heard no heartbeat on its SITL's second port")
            self.monitors = monitors
            while not self.stopping.is_set():
                for monitor in self.monitors:
                    monitor.poll()
                points = [self.grid_xy(u) for u in range(len(self.monitors))]
                if all(p is not None for p in points):
                    apart = math.dist(*points)
                    self.closest_m = min(self.closest_m, apart)
                    if any(self.on_spot(u, p) for u, p in enumerate(points)):
                        self.rests += 1
                        self.closest_on_spot_m = min(self.closest_on_spot_m, apart)
                time.sleep(0.01)
        except BaseException as exc:   # reported by the test
            self.error = exc

    def stop(self) -> None:
        self.stopping.set()
        self.thread.join(timeout=10)
        for monitor in self.monitors:
            monitor.close()


def learned_weights(out):
    """Fleet weights of fleet_two trained to its joint optimum, and ``evaluate --json`` of them."""
    cli = [sys.executable, "-m", "uav_ls_rl.cli"]
    train = subprocess.run(cli + ["train", "--scenario", str(FLEET_TWO), "--out", str(out),
                                  "--episodes", "4000", "--stop-ratio", "1.0", "--no-progress"],
                           capture_output=True, text=True, timeout=600)
    assert train.returncode == 0, train.stdout + train.stderr
    evaluate = subprocess.run(cli + ["evaluate", "--scenario", str(FLEET_TWO), "--weights",
                                     str(out), "--json"], capture_output=True, text=True,
                              timeout=300)
    assert evaluate.returncode == 0, evaluate.stderr
    expected = json.loads(evaluate.stdout)
    assert expected["kind"] == "fleet" and expected["returned"]
    return expected


def test_two_sitls_fly_learned_fleet_weights_apart_with_the_tally_of_evaluate(tmp_path):
    from uav_ls_rl.nodes.fleet_observer import FleetObserving
    from uav_ls_rl.nodes.fleet_wire import FLEET_ANSWERS, uav_namespace
    weights = tmp_path / "weights"
    expected = learned_weights(weights)
    model = FleetModel(load_fleet(FLEET_TWO))
    cell = model.fleet.members[0].cell_m
    # each autopilot's home is its UAV's start: grid (0, 0) lies at minus the start
    origins = [(-m.scenario.start_m[1], -m.scenario.start_m[0]) for m in model.models]
    sitls = []
    watch = None
    try:
        for _ in range(model.size):
            sitls.append(Sitl(mission_params()))
        assert len({s.instance for s in sitls}) == model.size
        domain = free_domain(range(121, 161))
        deadline = time.monotonic() + 600

        def wait(condition, what, groups):
            while not condition():
                for group in groups:
                    group.check_alive()
                assert time.monotonic() < deadline, f"timed out waiting for {what}"
                time.sleep(0.05)

        with FleetObserving(domain, model) as observer, \
                NodeGroup(domain, tmp_path) as root:
            groups = [root]
            root.start("reservation_node", {"scenario": FLEET_TWO})
            root.start("fleet_channel_node", {"scenario": FLEET_TWO, "expected": True})
            wait(lambda: observer.reserve.service_is_ready() and observer.matched(FLEET_ANSWERS),
                 "the reservation service and the fleet channel", groups)
            bridges = []
            for u, (sitl, (north, east)) in enumerate(zip(sitls, origins)):
                ns = uav_namespace(u)
                logs = tmp_path / ns.strip("/")
                logs.mkdir()
                group = NodeGroup(domain, logs, namespace=ns)
                groups.append(group)
                bridges.append(group.start("mavlink_bridge_node", {
                    "fcu_url": sitl.url, "scenario": FLEET_TWO, "uav": u + 1,
                    "publish_state": True, "min_step_s": MIN_STEP_S, "origin_north_m": north,
                    "origin_east_m": east, "arm_retry_s": 0.5,
                    "heartbeat_rate_hz": HEARTBEAT_RATE_HZ}))
            try:
                wait(lambda: all(observer.steps.states), "both vehicles' first states "
                     "(armed, at altitude)", groups)
                # SITL's clock runs once the bridge is on serial0: only then does serial1
                # send the heartbeat a monitor waits for
                watch = Watch(sitls, origins, model.fleet.members[0].landing_spots_m)
                wait(lambda: watch.error is not None or watch.monitors, "both monitors", groups)
                assert watch.error is None, repr(watch.error)
                policies = []
                for u, group in enumerate(groups[1:]):
                    policies.append(group.start("fleet_policy_node", {
                        "scenario": FLEET_TWO, "uav": u + 1, "weights": weights,
                        "min_subscribers": 2}))
                wait(lambda: observer.done and observer.complete, "the fleet's end", groups)
                wait(lambda: all("mission over: landing" in b.output() for b in bridges),
                     "both landings", groups)
                wait(lambda: all("mission done: collected" in p.output() for p in policies),
                     "both policies' tallies", groups)
                for u, member in enumerate(model.models):
                    x, y = member.scenario.final_m
                    north, east = origins[u]
                    watch_monitor = lambda m, x=x + east, y=y + north: m.landed_at(x, y)  # noqa
                    wait(lambda u=u, f=watch_monitor: watch.error is not None
                         or f(watch.monitors[u]),
                         f"uav{u + 1} landed and disarmed at its final point", groups)
                    assert watch.error is None, repr(watch.error)
            finally:
                for group in groups[1:]:
                    group.stop()
        assert watch.error is None, repr(watch.error)
        seen = observer.result()
        assert seen.returned and observer.broken == [] and observer.checked == expected["steps"]
        assert seen.collected_data == pytest.approx(expected["collected_data"], rel=1e-9)
        for u, (flown, evaluated) in enumerate(zip(seen.uavs, expected["uavs"])):
            assert flown.collected_data == pytest.approx(evaluated["collected_data"], rel=1e-9)
            assert flown.trajectory == evaluated["trajectory"]
            assert flown.landed_steps == evaluated["landed_steps"]
            # the UAV's own policy node tallies the same from its step_sum_rate
            policy_log = policies[u].output()
            assert "learned policy" in policy_log
            tally = re.findall(r"mission done: collected ([\d.]+) bit/Hz", policy_log)
            assert [float(t) for t in tally] == [
                pytest.approx(evaluated["collected_data"], abs=1e-5)], policy_log[-2000:]
        # the autopilots' own positions: none within one cell of a vehicle resting on a
        # spot, none at another's point (the closest two in flight between points are
        # more than half a cell apart)
        assert watch.rests > 0
        assert watch.closest_on_spot_m >= cell - JITTER_M, watch.closest_on_spot_m
        assert watch.closest_m > cell / 2, watch.closest_m
        print(f"closest approach: {watch.closest_m:.1f} m in flight, "
              f"{watch.closest_on_spot_m:.1f} m to a vehicle resting on a spot "
              f"(cell {cell:g} m)")
    finally:
        if watch is not None:
            watch.stop()
        for sitl in sitls:
            sitl.stop()
