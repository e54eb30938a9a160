# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""SIGINT and SIGTERM as stop requests: the one rule for stopping long work cleanly.

While a :class:`StopRequests` is active, the first Ctrl-C or SIGTERM only records a
request; the work polls :attr:`StopRequests.reason` at points where its state is
consistent, stops there and saves. Further signals are counted and announced, never
raised, so the saving is not cut short, and ignored once the work is over and the process
on its way out. The exit status is ``128 + signal``: 130 for
SIGINT, 143 for SIGTERM (``docs/limits.md``).
"""

from __future__ import annotations

import signal
import sys

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequests:
    """``with StopRequests("train") as stops:`` ... ``if stops.reason: ...``."""

    def __init__(self, what: str):
        self.what = what
        self.signum: int | None = None
        self.count = 0
        self._previous: dict[int, object] = {}

    def __enter__(self) -> "StopRequests":
        for signum in STOP_SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        # Once a stop was requested the process is on its way out: later signals are
        # ignored to the end, so that none turns the clean exit into a traceback.
        for signum, handler in self._previous.items():
            signal.signal(signum, handler if self.signum is None else signal.SIG_IGN)

    def _handle(self, signum, frame) -> None:
        self.count += 1
        name = signal.Signals(signum).name
        if self.signum is None:
            self.signum = signum
            message = f"{self.what}: {name}: stopping at the next consistent point and saving"
        else:
            message = f"{self.what}: {name} again: still saving, the run stays resumable"
        try:
            print(message, file=sys.stderr, flush=True)
        except (OSError, ValueError, RuntimeError):   # stderr closed or re-entered
            pass

    @property
    def reason(self) -> str | None:
        """``"interrupted"`` once a stop was requested, else ``None``."""
        return None if self.signum is None else "interrupted"

    @property
    def exit_code(self) -> int | None:
        """``128 + signal`` of the first stop request (130, 143), or ``None``."""
        return None if self.signum is None else 128 + int(self.signum)
