"""Seconds per named phase, accumulated (the trainer's and the learners' one timing helper)."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass


@dataclass
class Clock:
    """The wall time of one timed block, in seconds (set when the block ends)."""

    seconds: float = 0.0


class Timings(defaultdict):
    """``{phase: seconds}``: ``with timings.phase("sample") as clock: ...`` adds the block's
    wall time to ``timings["sample"]`` and to ``clock.seconds``."""

    def __init__(self) -> None:
        super().__init__(float)

    @contextmanager
    def phase(self, name: str) -> Iterator[Clock]:
        clock = Clock()
        start = time.perf_counter()
        try:
            yield clock
        finally:
            clock.seconds = time.perf_counter() - start
            self[name] += clock.seconds
