# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The ``fcu_url`` of the autopilot link: the one parser of what a user may write there.

Every text either parses into an :class:`FcuUrl` whose numbers are in range, or raises a
one-line :class:`~uav_ls_rl.errors.UserError` naming the problem; nothing else escapes.
"""

from __future__ import annotations

import re
import socket
from dataclasses import dataclass

from uav_ls_rl.errors import UserError
from uav_ls_rl.mavlink.wire import mavutil

#: Serial baud rates a UART and pyserial accept (the upper bound of common USB adapters).
BAUD_RANGE = (50, 12_000_000)
MAX_URL_CHARS = 256

_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")
_NET_KINDS = {"tcp": "tcp", "tcpin": "tcpin", "udpin": "udpin", "udpout": "udpout",
              "udp": "udpin"}
_URL_HELP = ("expected tcp:HOST:PORT, tcpin:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT "
             "or a serial device /dev/...[,BAUD]")


@dataclass(frozen=True)
class FcuUrl:
    """A validated ``fcu_url``: ``tcp:``/``tcpin:``/``udpin:``/``udpout:``/``udp:`` or serial."""

    text: str
    kind: str          # tcp, tcpin, udpin, udpout, serial
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def is_tcp_client(self) -> bool:
        """A TCP client connection (the autopilot or SITL listens)."""
        return self.kind == "tcp"

    def open(self, source_system: int, source_component: int):
        """Open the pymavlink connection (one attempt; raises ``OSError`` on failure)."""
        common = dict(source_system=source_system, source_component=source_component)
        if self.kind == "serial":
            return mavutil.mavlink_connection(self.device, baud=self.baud, **common)
        address = f"{self.host}:{self.port}"
        if self.kind == "tcp":
            return mavutil.mavlink_connection("tcp:" + address, retries=0, **common)
        return mavutil.mavlink_connection(f"{self.kind}:{address}", **common)


def _number(text: str, what: str, low: int, high: int, bad) -> int:
    """A decimal whole number in ``[low, high]`` (ASCII digits only, bounded length)."""
    if not (text.isascii() and text.isdigit()) or len(text) > 12:
        raise bad(f"{what} {text[:20]!r} is not a whole number")
    value = int(text)
    if not low <= value <= high:
        raise bad(f"{what} {value} is outside {low}..{high}")
    return value


def _check_host(host: str, port: int, bad) -> None:
    """An IPv4 address, or a host name (RFC 1123) that resolves.

    A name whose last label is a number can only be a dotted-quad address, so text that
    is not a name is refused before any lookup.
    """
    shown = host if len(host) <= 40 else host[:37] + "..."
    labels = host.split(".")
    if labels[-1].isdigit():
        try:
            socket.inet_pton(socket.AF_INET, host)
        except OSError:
            raise bad(f"host {shown!r} is not an IPv4 address") from None
        return
    if len(host) > 253 or not all(_LABEL.match(label) for label in labels):
        raise bad(f"host {shown!r} is not a host name or IPv4 address")
    try:
        socket.getaddrinfo(host, port, socket.AF_INET)
    except (OSError, UnicodeError, ValueError):
        raise bad(f"unknown host {shown!r}") from None


def parse_fcu_url(text: object) -> FcuUrl:
    """Validate an ``fcu_url``; a :class:`UserError` says what is wrong in one line."""
    text = str(text).strip()
    shown = text if len(text) <= 60 else text[:57] + "..."

    def bad(reason: str) -> UserError:
        return UserError(f"fcu_url {shown!r}: {reason}; {_URL_HELP}")

    if not text:
        raise bad("empty")
    if len(text) > MAX_URL_CHARS:
        raise bad(f"longer than {MAX_URL_CHARS} characters")
    if not text.isprintable() or not text.isascii():
        raise bad("has control or non-ASCII characters")
    scheme, sep, rest = text.partition(":")
    if sep and scheme in _NET_KINDS:
        host, sep2, port_text = rest.rpartition(":")
        if not sep2 or not host:
            raise bad("missing HOST:PORT")
        port = _number(port_text, "port", 1, 65535, bad)
        _check_host(host, port, bad)
        return FcuUrl(text, _NET_KINDS[scheme], host=host, port=port)
    if text.startswith("/dev/") or text.upper().startswith("COM"):
        device, comma, baud_text = text.partition(",")
        if device in ("/dev/", "") or device.upper() == "COM" or " " in device:
            raise bad(f"device {device!r} is not a device path")
        baud = _number(baud_text, "baud", *BAUD_RANGE, bad) if comma else 115200
        return FcuUrl(text, "serial", device=device, baud=baud)
    raise bad(f"unknown scheme {scheme!r}" if sep else "not a URL")
