# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The MAVLink mission protocol for fence and rally points: upload, then read back.

Upload: ``MISSION_COUNT`` -> the autopilot asks for each item (``MISSION_REQUEST_INT``)
-> ``MISSION_ITEM_INT`` -> ``MISSION_ACK``. Read-back: ``MISSION_REQUEST_LIST`` ->
``MISSION_COUNT`` -> ``MISSION_REQUEST_INT`` per item -> ``MISSION_ITEM_INT``. Every wait is
bounded and retried; a failure is a :class:`~uav_ls_rl.mavlink.commands.CommandFailed`.
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_ls_rl.mavlink.commands import CommandFailed
from uav_ls_rl.mavlink.wire import mavlink


@dataclass(frozen=True)
class Item:
    """One mission item: a fence vertex or a rally point (latitude, longitude in 1e-7 deg)."""

    command: int
    frame: int
    param1: float
    lat: int
    lon: int
    alt: float


def type_name(mission_type: int) -> str:
    """``FENCE``, ``RALLY`` ... for messages."""
    entry = mavlink.enums["MAV_MISSION_TYPE"].get(mission_type)
    return entry.name.removeprefix("MAV_MISSION_TYPE_") if entry else str(mission_type)


class MissionProtocol:
    """The mission protocol over the link, with the vehicle's queued mission messages.

    ``wait(predicate, timeout)`` pumps I/O until ``predicate()`` holds (the flight's wait).
    """

    def __init__(self, config, link, vehicle, wait):
        """Talk through ``link`` to ``vehicle``; every wait goes through ``wait``."""
        self._config = config
        self._link = link
        self._vehicle = vehicle
        self._wait = wait

    def _send(self, fn_name: str, *args) -> None:
        self._link.send(fn_name, *self._vehicle.target, *args)

    def _next_mission_msg(self, kinds: tuple[str, ...], mission_type: int, timeout: float):
        """The next queued mission message of one of ``kinds`` for ``mission_type``."""
        found = []

        def arrived() -> bool:
            msg = self._vehicle.take_mission_msg(kinds, mission_type)
            if msg is not None:
                found.append(msg)
            return msg is not None

        return found[0] if self._wait(arrived, timeout) else None

    def _send_item(self, seq: int, item: Item, mission_type: int) -> None:
        self._send("mission_item_int_send", seq, item.frame, item.command, 0, 0, item.param1,
                   0, 0, 0, item.lat, item.lon, item.alt, mission_type)

    def upload(self, mission_type: int, items: list[Item]) -> None:
        """Upload ``items`` as the autopilot's ``mission_type`` list."""
        name = type_name(mission_type)
        timeout = self._config.ack_timeout_s
        self._vehicle.clear_mission_inbox()
        for _ in range(max(self._config.command_retries, 1)):
            self._send("mission_count_send", len(items), mission_type)
            msg = self._next_mission_msg(("MISSION_REQUEST", "MISSION_REQUEST_INT",
                                          "MISSION_ACK"), mission_type, timeout)
            if msg is not None:
                break
        else:
            raise CommandFailed(f"{name} upload: no answer to MISSION_COUNT")
        stalls = 0
        while True:
            if msg is None:
                stalls += 1
                if stalls > self._config.command_retries:
                    raise CommandFailed(f"{name} upload: the autopilot stopped asking")
            elif msg.get_type() == "MISSION_ACK":
                if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                    entry = mavlink.enums["MAV_MISSION_RESULT"].get(msg.type)
                    raise CommandFailed(f"{name} upload refused: "
                                        f"{entry.name if entry else msg.type}")
                return
            elif 0 <= msg.seq < len(items):
                stalls = 0
                self._send_item(msg.seq, items[msg.seq], mission_type)
            msg = self._next_mission_msg(("MISSION_REQUEST", "MISSION_REQUEST_INT",
                                          "MISSION_ACK"), mission_type, 4 * timeout)

    def download(self, mission_type: int) -> list[Item]:
        """Read the autopilot's ``mission_type`` list back."""
        name = type_name(mission_type)
        timeout = self._config.ack_timeout_s
        self._vehicle.clear_mission_inbox()
        count = None
        for _ in range(max(self._config.command_retries, 1)):
            self._send("mission_request_list_send", mission_type)
            count = self._next_mission_msg(("MISSION_COUNT",), mission_type, timeout)
            if count is not None:
                break
        if count is None:
            raise CommandFailed(f"{name} read-back: no MISSION_COUNT")
        items = []
        for seq in range(count.count):
            for _ in range(max(self._config.command_retries, 1)):
                self._send("mission_request_int_send", seq, mission_type)
                msg = self._next_mission_msg(("MISSION_ITEM_INT",), mission_type, timeout)
                if msg is not None and msg.seq == seq:
                    break
            else:
                raise CommandFailed(f"{name} read-back: item {seq} never came")
            items.append(Item(msg.command, msg.frame, msg.param1, msg.x, msg.y, msg.z))
        self._send("mission_ack_send", mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return items
