# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""Monte Carlo studies over scenario families on Ray, scored against the exact optimum.

:mod:`.spec` reads the sweep file, :mod:`.runs` runs one task (plain Python; the methods
``adapt`` in :mod:`.adapting`, with true worlds from :mod:`.worlds`, and ``sb3`` in
:mod:`.sb3`), :mod:`.engine` plans and runs the tasks on Ray, :mod:`.table` writes the
results (CSV and Parquet), :mod:`.plots` draws them. Only :mod:`.engine` imports Ray, and
only when a sweep runs: without Ray the rest of the package works.
"""
