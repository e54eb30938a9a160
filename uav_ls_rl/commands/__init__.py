# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""One module per ``uav-ls-rl`` subcommand: ``add_arguments(parser)`` and ``run(args)``."""
