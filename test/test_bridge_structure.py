# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's safety structure: one authority decides, one phase table changes the phase.

The phase rule is read from the source with ``ast``: outside ``phases.py`` no code assigns
an attribute called ``phase`` or ``_phase``, so every change goes through
:meth:`PhaseMachine.go` and its table.
"""

from __future__ import annotations

import ast

import pytest
from nodes_support import REPO

from uav_ls_rl.mavlink.authority import FlightAuthority
from uav_ls_rl.mavlink.phases import Phase, PhaseError, PhaseMachine

PACKAGE = REPO / "uav_ls_rl"
PHASE_ATTRIBUTES = {"phase", "_phase"}


def phase_assignments(tree: ast.AST) -> list[int]:
    """Lines that assign (or ``setattr``) an attribute named like the phase."""
    lines = []
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        elif (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setattr"
              and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)
              and node.args[1].value in PHASE_ATTRIBUTES):
            lines.append(node.lineno)
        for target in targets:
            for part in ast.walk(target):
                if isinstance(part, ast.Attribute) and part.attr in PHASE_ATTRIBUTES:
                    lines.append(node.lineno)
    return lines


def test_the_phase_changes_only_through_the_phase_table():
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        lines = phase_assignments(ast.parse(path.read_text(), str(path)))
        if lines:
            found[str(path.relative_to(REPO))] = lines
    # the scan sees the one assignment that is allowed: the machine's own
    assert "uav_ls_rl/mavlink/phases.py" in found
    del found["uav_ls_rl/mavlink/phases.py"]
    assert found == {}, f"the phase is assigned past the phase table: {found}"


def test_the_scan_finds_a_direct_assignment():
    code = "self._phase = Phase.STOPPED\nx.phase += 1\nsetattr(y, '_phase', 2)\nok = 1\n"
    assert phase_assignments(ast.parse(code)) == [1, 2, 3]


def test_the_phase_machine_refuses_a_change_the_table_forbids():
    machine = PhaseMachine()
    with pytest.raises(PhaseError):
        machine.go(Phase.FLYING)   # not before the vehicle's heartbeat
    assert machine.phase is Phase.STARTING
    assert machine.go(Phase.WAITING_HEARTBEAT)
    assert not machine.go(Phase.WAITING_HEARTBEAT)   # the same phase: no change
    assert machine.go(Phase.STOPPED)
    with pytest.raises(PhaseError):
        machine.go(Phase.WAITING_HEARTBEAT)   # stopped is final


def test_the_authority_suspends_once_and_only_the_operator_resumes():
    authority = FlightAuthority()
    assert authority.may_take_off() and authority.may_command()
    authority.airborne()
    assert authority.controlling and authority.flown
    assert authority.suspend("mode changed to LOITER")
    assert not authority.suspend("found disarmed in flight")   # the first reason stays
    assert authority.suspended == "mode changed to LOITER"
    assert not authority.controlling and not authority.may_take_off()
    assert not authority.may_command()
    assert not authority.suspend("battery failsafe", rename=True)
    assert authority.suspended == "battery failsafe"
    assert authority.resume(link_up=False) == (False, "no live link to the autopilot")
    assert authority.resume(link_up=True) == (True, "battery failsafe")
    assert authority.may_take_off() and authority.resume(True) == (False, "not suspended")


def test_the_mission_end_forbids_take_off_even_after_a_landing():
    authority = FlightAuthority()
    authority.landed(4)
    assert authority.landed_mode == 4 and authority.may_take_off()
    assert authority.end_mission() and not authority.end_mission()
    assert not authority.may_take_off() and not authority.may_command()
    authority.landed(4)
    assert not authority.may_take_off()
    authority.suspend("mode changed to STABILIZE while landed")
    assert authority.resume(True) == (False, "the mission is over")
    authority.taking_off()
    assert authority.landed_mode is None


def calls_in(path, class_name: str) -> set[str]:
    """The ``self.<method>`` names that a class's methods call."""
    tree = ast.parse(path.read_text(), str(path))
    cls = next(node for node in tree.body
               if isinstance(node, ast.ClassDef) and node.name == class_name)
    return {node.func.attr for node in ast.walk(cls)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and getattr(node.func.value, "id", None) == "self"}


def test_the_intake_records_and_never_calls_the_flights_decisions():
    intake = calls_in(PACKAGE / "mavlink" / "telemetry.py", "IntakeMixin")
    flight = {"_suspend", "_watch_vehicle", "_statustext_after_mode_change", "_set_phase",
              "_command", "_take_off", "_report_step", "_stream_tick"}
    assert intake & flight == set()
    assert "_suspend" in calls_in(PACKAGE / "mavlink" / "controller.py", "FlightController")


def test_one_battery_parser_reads_both_battery_messages():
    from uav_ls_rl.mavlink.telemetry import battery_reading
    from uav_ls_rl.mavlink.wire import mavlink
    cells = [15800] + [0xFFFF] * 9
    status = mavlink.MAVLink_battery_status_message(0, 0, 0, 0, cells, 1250, 0, 0, 87)
    assert battery_reading(status) == (0.87, 15.8, 12.5)
    unknown = mavlink.MAVLink_battery_status_message(0, 0, 0, 0, [0xFFFF] * 10, -1, 0, 0, -1)
    assert battery_reading(unknown) == (None, None, None)
    sys_status = mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 12600, 300, 40, 0, 0, 0, 0,
                                                    0, 0)
    assert battery_reading(sys_status) == (0.4, 12.6, 3.0)
    no_voltage = mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0)
    assert battery_reading(no_voltage) == (None, None, None)


def test_the_setpoint_stream_counts_latency_once_per_target_and_stops():
    from uav_ls_rl.mavlink.link import now
    from uav_ls_rl.mavlink.stream import SetpointStream
    sent = []
    stream = SetpointStream(sent.append)
    stream.hold_at((1.0, 2.0, -10.0), stream=False)
    assert stream.target is None and stream.hold == (1.0, 2.0, -10.0)
    stream.stream_hold()
    assert stream.target == (1.0, 2.0, -10.0)
    stream.airborne()
    stream.aim((5.0, 0.0, -10.0), received=now() - 100.0)   # waited for the take-off
    stream.send(stream.target)
    assert sent == [(5.0, 0.0, -10.0)] * 2 and stream.sent_count == 2
    assert len(stream.latency_s) == 1 and 0.0 <= stream.latency_s[0] < 50.0
    assert stream.due(now() + 1.0, 10.0) and not stream.due(now() - 1.0, 10.0)
    stream.stop()
    assert stream.target is None and stream.hold == (5.0, 0.0, -10.0)
