# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""ROS_DOMAIN_ID claims: one advisory lock per domain, shared by every process here.

Two demos, benches or test runs on one machine that drew the same domain would hear each
other's topics and tally each other's rates. Each claims its domain first: a claim is an
exclusive ``flock`` on a file named after the domain in the temporary folder, held while
the claim is open and dropped by the kernel when its process ends, however it ends.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
import time
from pathlib import Path

from uav_ls_rl.errors import UserError

#: ROS_DOMAIN_IDs the demo and the benches draw from (the test suite uses 40 and up).
DEMO_DOMAINS = range(1, 40)
#: Where the lock files live: one folder per machine user, beside other temporary files.
LOCK_DIR = Path(tempfile.gettempdir()) / "uav_ls_rl-domains"
#: Seconds a released domain rests before it is handed out first again: a node killed on
#: it stays on the DDS graph until its lease runs out (about 20 s with Fast DDS).
QUIET_S = 30.0


class DomainClaim:
    """An open claim on one ROS_DOMAIN_ID; :meth:`release` (or process exit) frees it."""

    def __init__(self, domain_id: int, fd: int):
        self.domain_id = domain_id
        self._fd: int | None = fd

    def release(self) -> None:
        """Free the domain; its lock file's time says when, for :data:`QUIET_S`."""
        if self._fd is not None:
            os.utime(self._fd)
            os.close(self._fd)   # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> DomainClaim:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def try_claim(domain_id: int) -> DomainClaim | None:
    """Claim ``domain_id`` if no other process holds it; None if one does."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    fd = os.open(LOCK_DIR / f"{domain_id}.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return DomainClaim(domain_id, fd)


def _released_at(domain_id: int) -> float:
    try:
        return (LOCK_DIR / f"{domain_id}.lock").stat().st_mtime
    except OSError:
        return 0.0


def claim_domain(domains: range, rng: random.Random | None = None) -> DomainClaim:
    """Claim a free domain of ``domains``; UserError if all are held.

    Domains are tried in random order, those released in the last :data:`QUIET_S` seconds
    last, so that a test rarely meets the nodes another one left on the graph.
    """
    order = list(domains)
    (rng or random).shuffle(order)
    now = time.time()
    order.sort(key=lambda d: now - _released_at(d) < QUIET_S)
    for domain_id in order:
        claim = try_claim(domain_id)
        if claim is not None:
            return claim
    raise UserError(f"every ROS_DOMAIN_ID in {domains.start}..{domains.stop - 1} is in use "
                    "by another mission on this machine; pass --domain-id")
