"""The one text progress bar, for single runs and batches: one line on stderr, redrawn in place."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """``bar(done, total)`` redraws ``label: [####....] 40/100 jobs  12.3 s``, or the percentage
    when there is no ``unit``; a newline when ``done`` reaches ``total``.

    ``show_after_s``: stay silent until the work has taken that long (a short run prints
    nothing). ``restart_at_first``: the call with ``done <= 1`` restarts the clock and draws
    nothing (the first row of a run also compiles or loads the loop, which would make the
    bar's time misleading)."""

    def __init__(
        self,
        label: str,
        stream: TextIO | None = None,
        width: int = 30,
        unit: str | None = "jobs",
        show_after_s: float = 0.0,
        restart_at_first: bool = False,
    ):
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.unit = unit
        self.show_after_s = show_after_s
        self.restart_at_first = restart_at_first
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.restart_at_first and done <= 1:
            self.t0 = now
            return
        elapsed = now - self.t0
        if not self.shown and elapsed < self.show_after_s:
            return
        self.shown = True
        filled = int(self.width * done / max(total, 1))
        count = f"{done}/{total} {self.unit}" if self.unit else f"{100.0 * done / max(total, 1):5.1f}%"
        self.stream.write(f"\r{self.label}: [{'#' * filled}{'.' * (self.width - filled)}] {count}  {elapsed:6.1f} s")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
