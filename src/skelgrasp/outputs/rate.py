"""The progress line of a live loop: frames so far, frame rate, detection time."""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from typing import TextIO


class RateLine:
    """Counts frames and prints a rate line to ``stream`` at most every ``period_s``.

    ``name: N frames, R frames/s, detection M ms`` where the rate and the median detection
    time are over the frames since the last line; :meth:`finish` prints the whole run's.

    Parameters
    ----------
    name : str
        What the line counts (its first word).
    stream : text stream, optional
        Where the lines go; standard error by default.
    period_s : float, seconds
        The least time between two lines.
    clock : callable returning seconds
        The time source (monotonic; a test's own clock).
    """

    def __init__(self, name: str, *, stream: TextIO | None = None, period_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.name = name
        self.stream = stream if stream is not None else sys.stderr
        self.period_s = period_s
        self.clock = clock
        self.start = self.since = clock()
        self.frames = 0
        self.window: list[float] = []

    def tick(self, detection_ms: float) -> None:
        """One frame done, its detection having taken ``detection_ms``."""
        self.frames += 1
        self.window.append(detection_ms)
        now = self.clock()
        if now - self.since >= self.period_s:
            self._print(f"{self.frames} frames, {len(self.window) / (now - self.since):.1f} "
                        f"frames/s, detection {statistics.median(self.window):.1f} ms")
            self.since, self.window = now, []

    def rate(self) -> float:
        """Frames per second over the whole run so far."""
        elapsed = self.clock() - self.start
        return self.frames / elapsed if elapsed > 0 else 0.0

    def finish(self, how: str = "done") -> None:
        """The closing line: ``how`` (done, interrupted), frames, time and rate."""
        self._print(f"{how}: {self.frames} frames in {self.clock() - self.start:.1f} s, "
                    f"{self.rate():.1f} frames/s")

    def _print(self, text: str) -> None:
        print(f"{self.name}: {text}", file=self.stream, flush=True)
