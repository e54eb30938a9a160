# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The one exception type that reaches a user as a one-line message and exit code 2."""


class UserError(Exception):
    """Bad user input (a scenario, weights or command-line value); the message is one line."""

    exit_code = 2


class RunFailed(UserError):
    """A run that cannot deliver what it promises (training diverged); one line, exit 1."""

    exit_code = 1
