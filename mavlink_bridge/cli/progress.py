"""The one progress bar of the command line (stderr; no dependency): redrawn in place on a terminal, a line
every quarter otherwise, so that logs of a run stay short."""

from __future__ import annotations

import sys
from typing import TextIO


class ProgressBar:
    """``label [#####---------]  33% (1/3) note``.

    Call it with ``(done, total)`` (and a note, such as the item just finished); ``unit`` (None to leave the
    count out) follows the count, e.g. ``" s simulated"``. ``fraction(f)`` is the same for ``0 <= f <= 1``.
    """

    def __init__(self, label: str, stream: TextIO | None = None, width: int = 30, unit: str | None = "") -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.unit = unit
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1
        self._length = 0

    def __call__(self, done: float, total: float = 1.0, note: str = "") -> None:
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        pct = int(frac * 100)
        step = 1 if self._tty else 25
        if pct // step == self._last // step and pct < 100:
            return
        if pct == 100 and self._last == 100:
            return
        self._last = pct
        filled = int(frac * self.width)
        text = f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] {pct:3d}%"
        if self.unit is not None:
            text += f" ({done:.0f}/{total:.0f}{self.unit})"
        if note:
            text += f" {note}"
        if self._tty:
            self.stream.write("\r" + text.ljust(self._length))
            self._length = len(text)
            if pct == 100:
                self.stream.write("\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def fraction(self, fraction: float) -> None:
        self(fraction, 1.0)

    def finish(self, note: str = "") -> None:
        """End the bar (a line of its own on a terminal) and say how it ended."""
        if self._tty and 0 <= self._last < 100:
            self.stream.write("\n")
        if note:
            self.stream.write(f"{self.label}: {note}\n")
        self.stream.flush()
