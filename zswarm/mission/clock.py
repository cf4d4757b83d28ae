"""The mission clock: mission time from the wall clock, one definition for every process (pure).

A mission starts at a Unix time, its *start epoch*, and runs ``time_scale`` times slower than the wall clock
(a scenario's ``time_scale``: wall seconds per mission second, 1 in real time). Mission time is then
``t = (unix - epoch) / time_scale``. Every process that acts on mission time -- the agents' ticks, the world's
steps, the launcher's supervision, the container run's timeline -- reads it from here.

An agent may start before it knows its mission: :class:`AwaitedClock` is its clock until the mission arrives
(``None`` before, mission time after).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from zswarm.errors import ScenarioError


@dataclass(frozen=True)
class MissionClock:
    """Mission time of a mission that starts at Unix time ``epoch``, ``time_scale`` wall seconds per mission second."""

    epoch: float
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.epoch):
            raise ScenarioError(f"a mission's start epoch must be a finite Unix time, not {self.epoch!r}")
        if not (math.isfinite(self.time_scale) and self.time_scale > 0):
            raise ScenarioError(f"a mission's time_scale must be a positive number, not {self.time_scale!r}")

    def at(self, unix: float) -> float:
        """Mission time at Unix time ``unix``."""
        return (unix - self.epoch) / self.time_scale

    def now(self) -> float:
        """Mission time now."""
        return (time.time() - self.epoch) / self.time_scale

    def unix(self, t: float) -> float:
        """The Unix time of mission time ``t``."""
        return self.epoch + t * self.time_scale

    def wall(self, seconds: float) -> float:
        """``seconds`` of mission time in wall seconds."""
        return seconds * self.time_scale


class AwaitedClock:
    """The clock of a process that learns its mission under way: ``None`` until :meth:`start`, then mission time.

    Called as ``clock()`` (now) or ``clock(unix)`` (at a Unix time), the form the impaired links take.
    """

    def __init__(self, known: MissionClock | None = None) -> None:
        self.known = known

    def start(self, clock: MissionClock) -> None:
        self.known = clock

    def __call__(self, unix: float | None = None) -> float | None:
        known = self.known
        if known is None:
            return None
        return known.now() if unix is None else known.at(unix)
