# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The ``uav-ls-rl`` command: optimal, plan, train, evaluate, plot, demo, adapt and sweep.

Each subcommand lives in ``uav_ls_rl.commands.<name>`` with ``add_arguments(parser)`` and
``run(args) -> int``; heavy imports (torch, matplotlib, rclpy) happen inside ``run``.
Bad input of any kind ends with one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from uav_ls_rl import __version__
from uav_ls_rl.errors import UserError

COMMANDS = {
    "optimal": "the exact dynamic-programming optimum of a scenario",
    "plan": "a fleet's planned mission, its upper bound and gap (and the optimum where it fits)",
    "train": "train a Q-network policy for a scenario",
    "evaluate": "fly the greedy policy of trained weights and compare with the optimum",
    "plot": "draw a scenario and its optimal (or a policy's) trajectory",
    "demo": "fly one mission with the ROS 2 nodes as separate processes",
    "adapt": "fly missions in a true world, adapting the policy from measured sum rates",
    "sweep": "run a Monte Carlo study over scenario families on Ray, scored against the optimum",
}


#: Longest argparse error message shown (a value it quotes may be of any length).
MAX_ERROR_CHARS = 300


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr, exit code 2 (no usage)."""

    def error(self, message: str):
        """Print ``PROG: error: MESSAGE`` in one line, cut to MAX_ERROR_CHARS, and exit 2."""
        text = " ".join(message.split())
        if len(text) > MAX_ERROR_CHARS:
            text = text[:MAX_ERROR_CHARS - 60] + " ... " + text[-55:]
        self.exit(2, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every subcommand (their parsers are one-line too)."""
    parser = OneLineParser(prog="uav-ls-rl", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        module = importlib.import_module(f"uav_ls_rl.commands.{name}")
        command = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(command)
        command.set_defaults(run=module.run, parser=command)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``uav-ls-rl`` console script."""
    args, unknown = build_parser().parse_known_args(argv)
    if unknown:   # named by the subcommand they were given to
        args.parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        return int(args.run(args) or 0)
    except UserError as exc:
        print(f"uav-ls-rl {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"uav-ls-rl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
