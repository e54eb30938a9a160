# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The SITL instance claims: a claimed instance or one with a busy port is never handed out."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import autopilot_support
import pytest
from autopilot_support import claim_instance, port_free


@pytest.fixture
def lock_root(tmp_path, monkeypatch):
    monkeypatch.setattr(autopilot_support, "LOCK_ROOT", tmp_path)
    return tmp_path


def test_claims_skip_held_instances_and_busy_ports(lock_root):
    first, fd_first = claim_instance("sim", range(3), lambda n: True)
    second, fd_second = claim_instance("sim", range(3), lambda n: n != 1)   # 1: port busy
    assert (first, second) == (0, 2)
    with pytest.raises(RuntimeError, match=r"no free sim instance \(0..2\)"):
        claim_instance("sim", range(3), lambda n: n != 1)
    os.close(fd_first)   # freed: handed out again
    again, fd_again = claim_instance("sim", range(3), lambda n: True)
    assert again == 0
    for fd in (fd_second, fd_again):
        os.close(fd)


def test_an_instance_held_by_another_process_is_skipped(lock_root):
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, autopilot_support as a; "
         f"a.LOCK_ROOT = __import__('pathlib').Path({str(lock_root)!r}); "
         "n, _ = a.claim_instance('sim', range(3), lambda n: True); print(n, flush=True); "
         "sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        cwd=os.path.dirname(os.path.abspath(__file__)))
    try:
        assert holder.stdout.readline().strip() == "0"
        number, fd = claim_instance("sim", range(3), lambda n: True)
        assert number == 1
        os.close(fd)
    finally:
        holder.stdin.close()
        holder.wait(10)
    number, fd = claim_instance("sim", range(3), lambda n: True)   # its exit freed 0
    assert number == 0
    os.close(fd)


def test_port_free_sees_a_bound_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        assert not port_free(port)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("0.0.0.0", 0))
        port = busy.getsockname()[1]
        assert not port_free(port, socket.SOCK_DGRAM, "0.0.0.0")
