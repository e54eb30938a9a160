# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The share-folder lookup: the source checkout first, then installed ``share/`` folders."""

from __future__ import annotations

import pytest

from nodes_support import REPO
from uav_ls_rl.errors import UserError
from uav_ls_rl.scenario import scenario_dirs
from uav_ls_rl.share import find_share_file, share_paths


def test_source_checkout_comes_first():
    """In a checkout, config/ of the checkout; scenarios use the same lookup."""
    assert find_share_file("config/params.yaml") == REPO / "config" / "params.yaml"
    assert scenario_dirs() == share_paths("config/scenarios")
    assert scenario_dirs()[0] == REPO / "config" / "scenarios"


def test_installed_share_folders_of_ament_prefixes(tmp_path, monkeypatch):
    """A file only an installed prefix has, for this package and for another one."""
    ours = tmp_path / "ws" / "share" / "uav_ls_rl" / "config" / "extra.yaml"
    theirs = tmp_path / "ros" / "share" / "std_msgs" / "msg" / "Fake.msg"
    for path in (ours, theirs):
        path.parent.mkdir(parents=True)
        path.write_text("x")
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'ws'}:{tmp_path / 'ros'}")
    assert find_share_file("config/extra.yaml") == ours
    assert find_share_file("msg/Fake.msg", "std_msgs") == theirs


def test_a_missing_file_is_one_clear_error(monkeypatch):
    """Neither in the checkout nor installed: a UserError naming the file."""
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    with pytest.raises(UserError, match="config/nothing.yaml of uav_ls_rl not found"):
        find_share_file("config/nothing.yaml")
