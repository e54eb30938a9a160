# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Checked sections of user files: the one-line refusals scenario, family and sweep files share.

Each refusal names the key (``grid.cell_m: must be positive``), as docs/limits.md promises.
"""

from __future__ import annotations

from typing import Any

from uav_ls_rl.errors import UserError
from uav_ls_rl.limits import quoted


def refusal(key: str, reason: str) -> UserError:
    """The error of a bad value: ``"<key>: <reason>"``."""
    return UserError(f"{key}: {reason}")


def checked_mapping(value: Any, key: str, schema: dict[str, bool], label: str) -> dict:
    """``value`` if it is a mapping with only ``schema``'s keys and all its required ones.

    ``schema`` maps each key to whether it is required; ``key`` is the section's dotted
    name ("" for the top level, then called ``label``).
    """
    if not isinstance(value, dict):
        raise refusal(key or label, f"must be a mapping, got {type(value).__name__}")
    for k in value:
        if k not in schema:
            name = k if isinstance(k, str) and len(k) <= 40 else quoted(k)
            raise refusal(f"{key}.{name}" if key else name, "unknown key")
    for k, required in schema.items():
        if required and k not in value:
            raise refusal(f"{key}.{k}" if key else k, "missing required key")
    return value
