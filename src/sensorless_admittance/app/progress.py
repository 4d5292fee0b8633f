"""A text progress bar for long simulations."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """A text progress bar on stderr that appears only once a run takes a while.

    Args:
        label: Text before the bar.
        delay: Seconds before the bar first shows [s].
        stream: Where to draw (default ``sys.stderr``).
    """

    def __init__(self, label: str = "simulating", delay: float = 1.5, stream: TextIO | None = None):
        self.label = label
        self.delay = delay
        self.stream = stream if stream is not None else sys.stderr
        self._t0 = time.monotonic()
        self._shown = False
        self._done = False
        self._next_line = 0.25
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, fraction: float) -> None:
        """Update with the fraction done (0 to 1)."""
        if self._done or (not self._shown and time.monotonic() - self._t0 < self.delay):
            return
        if not self._shown and fraction >= 1.0:
            return  # finished before it was worth showing
        self._shown = True
        if self._tty:
            n = int(30 * fraction)
            self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * fraction:5.1f} %")
            if fraction >= 1.0:
                self.stream.write("\n")
        elif fraction >= self._next_line or fraction >= 1.0:  # a log file gets a few lines
            self.stream.write(f"{self.label}: {100 * fraction:.0f} %\n")
            self._next_line = (int(fraction * 4) + 1) / 4
        self._done = fraction >= 1.0
        self.stream.flush()
