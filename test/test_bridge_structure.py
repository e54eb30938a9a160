# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's structure: components that own their state, one authority, one phase table.

The rules are read from the source with ``ast``: outside ``phases.py`` no code assigns an
attribute called ``phase`` or ``_phase``, so every change goes through
:meth:`PhaseMachine.go` and its table; no class of the bridge assigns or reads another
object's private state, so each component owns its own; there are no mixins, and
``controller.py`` is a small facade.
"""

from __future__ import annotations

import ast

import pytest
from nodes_support import REPO

from uav_ls_rl.mavlink.authority import FlightAuthority
from uav_ls_rl.mavlink.phases import Phase, PhaseError, PhaseMachine

PACKAGE = REPO / "uav_ls_rl"
PHASE_ATTRIBUTES = {"phase", "_phase"}


def written_attributes(tree: ast.AST):
    """``(object, attribute, line)`` of each attribute assignment; ``setattr`` as object."""
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Assign):
            targets = list(node.targets)
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        elif isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setattr":
            name = node.args[1] if len(node.args) >= 2 else None
            yield "setattr", getattr(name, "value", None), node.lineno
        while targets:
            target = targets.pop()
            if isinstance(target, (ast.Tuple, ast.List)):
                targets += target.elts
            elif isinstance(target, (ast.Subscript, ast.Starred)):
                targets.append(target.value)   # self.x[k] = ... writes self.x
            elif isinstance(target, ast.Attribute):
                yield ast.unparse(target.value), target.attr, node.lineno


def phase_assignments(tree: ast.AST) -> list[int]:
    """Lines that assign (or ``setattr``) an attribute named like the phase."""
    return sorted(line for _, attr, line in written_attributes(tree)
                  if attr in PHASE_ATTRIBUTES)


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


def classes_of_the_bridge():
    """``(module, class)`` of every class in ``uav_ls_rl/mavlink/``."""
    for path in sorted((PACKAGE / "mavlink").glob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                yield path.name, node


def foreign_writes(cls: ast.ClassDef) -> list[str]:
    """Attributes a class assigns on anything but ``self`` (another object's state)."""
    return [f"setattr at line {line}" if obj == "setattr" else f"{obj}.{attr} at line {line}"
            for obj, attr, line in written_attributes(cls) if obj != "self"]


def private_reach(cls: ast.ClassDef) -> list[str]:
    """Reads of another object's private attribute (``self.x._y``, ``other._y``)."""
    found = []
    for node in ast.walk(cls):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name)
                         and node.value.id in ("self", "cls", "mavlink"))):
            found.append(f"{ast.unparse(node)} at line {node.lineno}")
    return found


#: pymavlink's connection hooks: the link sets them on the connection it opened.
PYMAVLINK_HOOKS = {"conn.handle_eof", "conn.handle_disconnect"}


def test_no_class_of_the_bridge_writes_another_objects_state():
    found = {}
    for module, cls in classes_of_the_bridge():
        writes = [w for w in foreign_writes(cls) if w.split(" at ")[0] not in PYMAVLINK_HOOKS]
        writes += private_reach(cls)
        if writes:
            found[f"{module}:{cls.name}"] = writes
    assert found == {}, f"state written or read past its owner: {found}"


def test_the_scans_find_a_foreign_write_and_a_private_read():
    code = ("class A:\n    def f(self, b):\n        self.x = 1\n        b.y = 2\n"
            "        self.c.z += 1\n        setattr(b, 'w', 3)\n        self.d[b.k] = b.v\n"
            "        self.e.f[0] = 1\n        return self.c._q\n")
    cls = ast.parse(code).body[0]
    assert sorted(foreign_writes(cls)) == ["b.y at line 4", "self.c.z at line 5",
                                           "self.e.f at line 8", "setattr at line 6"]
    assert private_reach(cls) == ["self.c._q at line 9"]


def test_the_bridge_has_no_mixins_and_a_small_facade():
    names = {cls.name: cls for _, cls in classes_of_the_bridge()}
    assert not [n for n in names if n.endswith("Mixin")]
    assert names["FlightController"].bases == []
    lines = (PACKAGE / "mavlink" / "controller.py").read_text().count("\n")
    assert lines <= 300, f"controller.py has {lines} lines"


def calls_in(path, class_name: str) -> set[str]:
    """The ``self.<method>`` names that a class's methods call."""
    tree = ast.parse(path.read_text(), str(path))
    cls = next(node for node in tree.body
               if isinstance(node, ast.ClassDef) and node.name == class_name)
    return {node.func.attr for node in ast.walk(cls)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and getattr(node.func.value, "id", None) == "self"}


def methods_of(path, class_name: str) -> set[str]:
    """The methods a class defines."""
    tree = ast.parse(path.read_text(), str(path))
    cls = next(node for node in tree.body
               if isinstance(node, ast.ClassDef) and node.name == class_name)
    return {node.name for node in cls.body if isinstance(node, ast.FunctionDef)}


def test_the_intake_records_and_never_calls_the_flight():
    path = PACKAGE / "mavlink" / "vehicle.py"
    # its own methods and the log: nothing of the flight is within its reach
    assert calls_in(path, "Vehicle") - methods_of(path, "Vehicle") == {"_log"}
    assert "heartbeat" in methods_of(PACKAGE / "mavlink" / "safety.py", "Safety")


def wire(msg, system: int = 1, component: int = 1):
    """``msg`` as the vehicle ``system``/``component`` sends it, packed and parsed again."""
    from uav_ls_rl.mavlink.wire import mavlink
    sender = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    return mavlink.MAVLink(None).parse_char(msg.pack(sender))


def test_the_vehicle_takes_messages_in_and_queues_events_for_the_flight():
    from uav_ls_rl.mavlink.config import BridgeConfig
    from uav_ls_rl.mavlink.vehicle import Vehicle
    from uav_ls_rl.mavlink.wire import mavlink
    logged = []
    vehicle = Vehicle(BridgeConfig(), lambda level, text: logged.append(text))
    ack = mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_NAV_LAND,
                                              mavlink.MAV_RESULT_ACCEPTED)
    vehicle.handle(wire(ack))
    assert vehicle.next_event() is None   # no vehicle yet: nothing taken in
    guided = 4   # ArduCopter GUIDED
    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        guided, mavlink.MAV_STATE_ACTIVE, 3)
    vehicle.handle(wire(heartbeat))
    assert vehicle.target == (1, 1) and vehicle.armed and vehicle.mode == "GUIDED"
    assert vehicle.in_guided() and vehicle.heartbeat_fresh()
    vehicle.handle(wire(ack))
    vehicle.handle(wire(ack, system=2))   # another vehicle's ack is not ours
    position = mavlink.MAVLink_local_position_ned_message(0, 1.0, 2.0, -10.0, 0, 0, 0)
    vehicle.handle(wire(position))
    events = []
    while (event := vehicle.next_event()) is not None:
        events.append(event)
    assert [kind for kind, _ in events] == ["heartbeat", "ack", "position"]
    assert events[0][1] is False   # it was not armed before this HEARTBEAT
    assert events[1][1] == (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_RESULT_ACCEPTED)
    assert vehicle.position == (1.0, 2.0, -10.0) and not vehicle.on_ground()
    assert logged == ["vehicle 1/1 is ardupilot"]
    vehicle.forget_link()
    assert vehicle.autopilot is None and not vehicle.heartbeat_fresh()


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
