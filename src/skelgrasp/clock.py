"""The detector's timings: wall time per step, in :attr:`Detection.timings_ms`."""

from __future__ import annotations

import time

STEPS = ("view", "cloud", "boundary", "contour", "region", "skeleton", "rectangles", "selection")
"""The names of the timed steps in :attr:`Detection.timings_ms` (plus ``"total"``)."""


class Clock:
    """Accumulates wall time per step; steps repeat once per object."""

    def __init__(self) -> None:
        self.ms = dict.fromkeys(STEPS, 0.0)
        self.start = time.perf_counter()

    def step(self, name: str) -> _Step:
        """A ``with`` block timed as ``name``."""
        return _Step(self.ms, name)

    def finish(self) -> dict[str, float]:
        """Milliseconds per step, and ``"total"`` since the clock started."""
        return {**self.ms, "total": (time.perf_counter() - self.start) * 1e3}


class _Step:
    """One timed block of a :class:`Clock` (a class: a generator's context manager costs
    a microsecond more, some forty times a frame)."""

    __slots__ = ("ms", "name", "t0")

    def __init__(self, ms: dict[str, float], name: str) -> None:
        self.ms, self.name = ms, name

    def __enter__(self) -> None:
        self.t0 = time.perf_counter()

    def __exit__(self, *exc: object) -> None:
        self.ms[self.name] += (time.perf_counter() - self.t0) * 1e3
