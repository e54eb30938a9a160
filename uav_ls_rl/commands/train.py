# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""``uav-ls-rl train``: placeholder until its issue lands."""

from __future__ import annotations

import argparse

from uav_ls_rl.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand."""
    parser.add_argument("--scenario", default="paper_fig3_snr10")


def run(args: argparse.Namespace) -> int:
    """Not built yet."""
    raise UserError("'train' is not available yet")
