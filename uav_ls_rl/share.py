# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The one home of the share-folder lookup: ``config/``, scenarios, the DDS profile.

A file the package ships lies in the source checkout (``<repo>/config/...``) or, once
installed by pip or colcon, in ``<prefix>/share/uav_ls_rl/config/...``, where
``<prefix>`` is this Python's ``sys.prefix`` or a prefix of ``AMENT_PREFIX_PATH``. The
same prefixes hold the ``share/<package>`` folders of other packages (message
definitions). No ROS import: the core uses it too.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from uav_ls_rl.errors import UserError

PACKAGE = "uav_ls_rl"
SOURCE_ROOT = Path(__file__).resolve().parent.parent


def share_dirs(package: str = PACKAGE) -> list[Path]:
    """Candidate share folders of ``package``, first match wins.

    For this package the source checkout comes first, so that an editable install and
    a checkout read their own files rather than an older installed copy.
    """
    dirs = [SOURCE_ROOT] if package == PACKAGE else []
    prefixes = [sys.prefix] + os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    dirs += [Path(prefix) / "share" / package for prefix in prefixes if prefix]
    return dirs


def share_paths(relative: str, package: str = PACKAGE) -> list[Path]:
    """``relative`` (e.g. ``config/scenarios``) under each candidate share folder."""
    return [folder / relative for folder in share_dirs(package)]


def shipped_yaml_files(relative: str) -> dict[str, Path]:
    """The ``*.yaml`` files of ``relative`` by name (the stem); the first share folder wins."""
    found: dict[str, Path] = {}
    for folder in reversed(share_paths(relative)):
        if folder.is_dir():
            found.update({p.stem: p for p in sorted(folder.glob("*.yaml"))})
    return found


def find_share_file(relative: str, package: str = PACKAGE) -> Path:
    """The first existing file ``relative`` of the share folders; a UserError if none."""
    for path in share_paths(relative, package):
        if path.is_file():
            return path
    raise UserError(f"{relative} of {package} not found (neither in the source tree nor "
                    f"installed under {sys.prefix} or AMENT_PREFIX_PATH)")
