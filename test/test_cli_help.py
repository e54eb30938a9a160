# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The command line's help, its docstring and the README name the same commands."""

from __future__ import annotations

import re

from nodes_support import REPO

from uav_ls_rl import cli


def test_every_command_is_in_the_help_the_docstring_and_the_readme(capsys):
    commands = set(cli.COMMANDS)
    assert {"optimal", "plan", "train", "evaluate", "plot", "demo", "adapt", "sweep"} <= commands
    help_text = cli.build_parser().format_help()
    listed = set(re.findall(r"^    ([a-z]+) {2,}", help_text, flags=re.M))
    assert listed == commands
    doc_line = cli.__doc__.splitlines()[0]
    assert {c for c in commands if re.search(rf"\b{c}\b", doc_line)} == commands, doc_line
    readme = (REPO / "README.md").read_text()
    rows = set(re.findall(r"^\| `uav-ls-rl ([a-z]+)[ `]", readme, flags=re.M))
    assert rows == commands
