"""A dependency-free text progress bar for long runs (bakes, benchmarks), drawn on stderr.

On a terminal the bar redraws in place; when the stream is not a TTY (a log file, CI, a pipe)
it stays silent and prints one summary line from `finish()`.

    with ProgressBar(total=48, label="frames") as bar:
        for frame in range(48):
            ...
            bar.advance()
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["ProgressBar", "format_duration"]


def format_duration(seconds: float) -> str:
    """Seconds as "m:ss", or "h:mm:ss" from one hour."""
    seconds = max(0, int(round(seconds)))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


class ProgressBar:
    """Items done out of `total`, with elapsed time, ETA and rate (items per second, `rate_unit`).

    stream: where to draw, default sys.stderr at construction. min_interval_s: the fastest redraw
    rate on a TTY. clock: seconds-valued monotonic clock (injectable for tests).
    """

    def __init__(
        self,
        total: int,
        *,
        label: str = "frames",
        rate_unit: str = "fps",
        stream: TextIO | None = None,
        width: int = 30,
        min_interval_s: float = 0.1,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if total < 0:
            raise ValueError(f"total must be >= 0, got {total}")
        self.total = int(total)
        self.done = 0
        self.label = label
        self.rate_unit = rate_unit
        self._stream = sys.stderr if stream is None else stream
        self._interactive = bool(getattr(self._stream, "isatty", lambda: False)())
        self._width = width
        self._min_interval_s = min_interval_s
        self._clock = clock
        self._start = clock()
        self._last_draw = float("-inf")
        self._drawn_length = 0
        self._finished = False

    @property
    def elapsed_s(self) -> float:
        return self._clock() - self._start

    def advance(self, count: int = 1) -> None:
        """Mark `count` more items done and redraw (on a TTY, at most every min_interval_s)."""
        self.update(self.done + count)

    def update(self, done: int) -> None:
        """Set the number of items done and redraw (on a TTY, at most every min_interval_s)."""
        self.done = min(int(done), self.total)
        now = self._clock()
        if self._interactive and (
            now - self._last_draw >= self._min_interval_s or self.done == self.total
        ):
            self._last_draw = now
            self._draw(self.line(), end="")

    def line(self) -> str:
        """The status line, e.g. "frames 12/48 [=======>   ]  25%  0:03 ETA 0:09  4.0 fps"."""
        elapsed = self.elapsed_s
        fraction = self.done / self.total if self.total else 1.0
        filled = int(fraction * self._width)
        bar = (
            "=" * filled + (">" if filled < self._width else "") + " " * (self._width - filled - 1)
        )
        text = f"{self.label} {self.done}/{self.total} [{bar}] {fraction:4.0%}"
        text += f"  {format_duration(elapsed)}"
        if self.done < self.total:
            eta = elapsed / self.done * (self.total - self.done) if self.done else None
            text += f" ETA {format_duration(eta) if eta is not None else '?'}"
        if elapsed > 0 and self.done:
            text += f"  {self.done / elapsed:.1f} {self.rate_unit}"
        return text

    def finish(self, note: str = "") -> None:
        """Print the final line (always, TTY or not), followed by `note` if given. Idempotent."""
        if self._finished:
            return
        self._finished = True
        self._draw(self.line() + (f"  {note}" if note else ""), end="\n")

    def _draw(self, text: str, end: str) -> None:
        if self._interactive:
            padding = " " * max(0, self._drawn_length - len(text))
            self._stream.write("\r" + text + padding + end)
            self._drawn_length = 0 if end == "\n" else len(text)
        else:
            self._stream.write(text + end)
        self._stream.flush()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        self.finish("stopped" if exc_type is not None else "")
