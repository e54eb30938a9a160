# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Domain claims: a domain one process holds is never handed to another."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from uav_ls_rl.domains import LOCK_DIR, QUIET_S, claim_domain, try_claim
from uav_ls_rl.errors import UserError

DOMAIN = 230   # outside every range the suite and the demo draw from


def test_a_held_domain_is_not_handed_out_until_released():
    first = try_claim(DOMAIN)
    assert first is not None
    try:
        assert try_claim(DOMAIN) is None
        with pytest.raises(UserError, match="230..230 is in use"):
            claim_domain(range(DOMAIN, DOMAIN + 1))
        other = claim_domain(range(DOMAIN, DOMAIN + 2))
        assert other.domain_id == DOMAIN + 1
        other.release()
    finally:
        first.release()
    with claim_domain(range(DOMAIN, DOMAIN + 1)) as again:
        assert again.domain_id == DOMAIN


def test_a_killed_holder_frees_its_domain():
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from uav_ls_rl.domains import try_claim; "
         f"c = try_claim({DOMAIN}); print(c is not None, flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "True"
        assert try_claim(DOMAIN) is None
    finally:
        holder.kill()
        holder.wait()
    claim = try_claim(DOMAIN)
    assert claim is not None
    claim.release()


def test_a_just_released_domain_is_handed_out_last():
    for domain_id in (DOMAIN, DOMAIN + 1):
        try_claim(domain_id).release()
    long_ago = time.time() - 2 * QUIET_S
    os.utime(LOCK_DIR / f"{DOMAIN + 1}.lock", (long_ago, long_ago))
    for _ in range(5):   # the random order never puts the resting domain first
        with claim_domain(range(DOMAIN, DOMAIN + 2)) as claim:
            assert claim.domain_id == DOMAIN + 1
        os.utime(LOCK_DIR / f"{DOMAIN + 1}.lock", (long_ago, long_ago))
