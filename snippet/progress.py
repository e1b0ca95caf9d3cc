"""A small progress display on stderr: a bar redrawn in place on a terminal, a few lines otherwise."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    def __init__(self, total: int, label: str = "", stream=None, width: int = 30):
        self.total = max(total, 1)
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.started = time.perf_counter()
        self.last_decile = -1
        self.last_draw = 0.0

    def update(self, done: int, note: str = "") -> None:
        fraction = min(done / self.total, 1.0)
        if self.tty:
            now = time.perf_counter()
            if now - self.last_draw < 0.05 and done < self.total:
                return
            self.last_draw = now
            filled = int(fraction * self.width)
            bar = "#" * filled + "-" * (self.width - filled)
            self.stream.write(f"\r{self.label} [{bar}] {fraction:4.0%} {note}".ljust(100)[:100])
            self.stream.flush()
        else:
            decile = int(fraction * 10)
            if decile != self.last_decile and (decile % 5 == 0 or done >= self.total):
                self.last_decile = decile
                self.stream.write(f"{self.label} {fraction:4.0%} {note}\n")
                self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
