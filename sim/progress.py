"""A small progress bar on stderr (no dependency): redrawn in place on a terminal, a few lines otherwise."""

from __future__ import annotations

import sys
from typing import TextIO


class ProgressBar:
    def __init__(self, label: str, stream: TextIO | None = None, width: int = 30) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1

    def __call__(self, done: float, total: float) -> None:
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        pct = int(frac * 100)
        step = 1 if self._tty else 25
        if pct // step == self._last // step and pct < 100:
            return
        self._last = pct
        filled = int(frac * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        text = f"{self.label} [{bar}] {pct:3d}% ({done:.0f}/{total:.0f} s simulated)"
        if self._tty:
            self.stream.write("\r" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def finish(self, note: str = "") -> None:
        if self._last < 100:
            self._last = 99
        if self._tty:
            self.stream.write("\r" + " " * (len(self.label) + self.width + 40) + "\r")
        if note:
            self.stream.write(f"{self.label}: {note}\n")
        self.stream.flush()
