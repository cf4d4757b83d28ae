"""Drift-free pacing on absolute deadlines (pure; the clock and sleep are injected for tests).

Step k is due at ``start + k * period``; the loop never accumulates sleep errors. A step that starts
more than one period after its deadline is an overrun; the loop then runs without sleeping until it
has caught up (the mission clock is never slowed down). A step later than ``stall_threshold`` starts a
*stall*, recorded once as (deadline since start, lateness): the loop -- or the whole machine -- was frozen
for that long, which the run reports rather than hides.
"""

from __future__ import annotations

import time
from collections.abc import Callable

STALL_THRESHOLD = 0.1  # s late: a stall
MAX_STALLS = 1000  # stalls a pacer keeps (the first ones; ``stall_count`` counts them all)


class Pacer:
    def __init__(self, period: float, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, stall_threshold: float = STALL_THRESHOLD,
                 first: float = 0.0) -> None:
        """``first``: seconds from now to step 1's deadline, modulo ``period`` (0: one period from now)."""
        self.period, self.clock, self.sleep = period, clock, sleep
        self.stall_threshold = stall_threshold
        self.stalls: list[tuple[float, float]] = []  # (deadline - start, lateness) of the first MAX_STALLS stalls
        self.stall_count = 0
        self.last_stall: tuple[float, float] | None = None
        self.start = clock() + (first % period or period) - period
        self.k = 0
        self.overruns = 0
        self.max_lateness = 0.0

    def deadline(self, k: int | None = None) -> float:
        return self.start + (self.k if k is None else k) * self.period

    def wait(self) -> None:
        """Sleep until the next step's deadline (or count an overrun), then advance."""
        self.k += 1
        due = self.deadline()
        now = self.clock()
        if now < due:
            self.sleep(due - now)
        else:
            late = now - due
            self.max_lateness = max(self.max_lateness, late)
            if late > self.period:
                self.overruns += 1
            since = due - self.start
            if late > self.stall_threshold and (self.last_stall is None or since > sum(self.last_stall)):
                self.last_stall = (since, late)
                self.stall_count += 1
                if len(self.stalls) < MAX_STALLS:
                    self.stalls.append(self.last_stall)

    def elapsed(self) -> float:
        return self.clock() - self.start


def mission_pacer(period: float, scale: float = 1.0, *, grid: tuple[float, Callable[[], float]] | None = None,
                  clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                  stall_threshold: float = STALL_THRESHOLD, first: float = 0.0) -> Pacer:
    """A pacer in mission seconds on a mission clock ``scale`` times slower than the wall clock: every period,
    lateness, stall threshold and stall it reports is in mission seconds (scale 1: the wall clock itself).
    ``clock`` and ``sleep`` are the wall clock's; the rest as :class:`Pacer`'s.

    ``grid=(phase, mission_clock)``: steps due at the mission instants ``k * period + phase``, the clock read here,
    next to the pacer's own first reading (in place of ``first``). (A mission time read by the caller before some
    setup made every step of a run late by that setup's length: an agent's ticks ran ~1 ms after their instants.)"""
    if grid is not None:
        phase, mission_clock = grid
        first = (phase - mission_clock()) % period
    if scale != 1.0:
        wall_clock, wall_sleep = clock, sleep
        clock, sleep = (lambda: wall_clock() / scale), (lambda dt: wall_sleep(dt * scale))
    return Pacer(period, clock=clock, sleep=sleep, stall_threshold=stall_threshold, first=first)
