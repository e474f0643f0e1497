"""How many rectangles one frame's search may judge (``config.max_judged``).

Every search of a frame, shadow passes included, shares one :class:`Budget`: with
``max_judged`` set, once that many rectangles are judged no further try, object or pass is
begun, so that a frame in which nothing holds (a full bin's every object tried every way)
takes a bounded time.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Budget:
    """The rectangles one frame's searches may judge (``limit``, 0: any number) and those
    judged so far; shared by the frame's shadow passes."""

    limit: int
    judged: int = 0

    @property
    def spent(self) -> bool:
        """Whether no further try may begin."""
        return 0 < self.limit <= self.judged

    def stopped(self, reason: str) -> str:
        """``reason``, saying that the search stopped short where it did."""
        if not self.spent:
            return reason
        return f"{reason}; the search stopped after {self.judged} rectangles (max_judged)"
