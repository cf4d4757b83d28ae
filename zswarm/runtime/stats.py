"""Statistics of a run in constant space, whatever its length (pure).

A long-running process (an agent run as a service for days) must not keep a sample per tick for its exit
summary: :class:`LogHistogram` keeps counts in fixed, logarithmically spaced bins instead, with the exact count,
sum, smallest and largest beside them. A percentile is read off the bins to a stated relative resolution: with
bins ``resolution`` = 1 % wide, the value returned lies within 0.5 % of a sample of the exact rank (the bin's
geometric middle, clamped to the exact extremes), the largest and smallest are exact. :class:`Events` keeps a
run's events (contacts, watchdog trips) the same way: the first ones, a count, and those not yet written.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Generic, TypeVar

T = TypeVar("T")

DEFAULT_LO, DEFAULT_HI, DEFAULT_RESOLUTION = 1e-6, 1e3, 0.01  # s: a microsecond to 17 minutes, 1 % bins


class LogHistogram:
    """Counts of samples in bins ``[lo (1 + r)^k, lo (1 + r)^(k + 1))`` of their magnitude, positive and negative
    apart (a latency across two hosts' clocks can come out negative), those within ``lo`` of zero in a bin of
    their own, those at or past ``hi`` in the last bins (the exact extremes are kept apart). A quantile is good
    to ``r / 2`` relative, or ``lo`` absolute near zero. Its size is fixed at construction (about
    ``2 ln(hi / lo) / r`` bins: 4,160 for the defaults)."""

    def __init__(self, lo: float = DEFAULT_LO, hi: float = DEFAULT_HI, resolution: float = DEFAULT_RESOLUTION) -> None:
        if not (0.0 < lo < hi and math.isfinite(hi)):
            raise ValueError(f"histogram range [{lo!r}, {hi!r}]: needs 0 < lo < hi, both finite")
        if not 0.0 < resolution <= 1.0:
            raise ValueError(f"histogram resolution {resolution!r}: a relative bin width in (0, 1]")
        self.lo, self.hi, self.resolution = lo, hi, resolution
        self._log_lo, self._log_step = math.log(lo), math.log1p(resolution)
        bins = math.ceil((math.log(hi) - self._log_lo) / self._log_step) + 1
        self.counts, self.negative, self.near_zero = [0] * bins, [0] * bins, 0
        self.n, self.total = 0, 0.0
        self.min, self.max = math.inf, -math.inf

    def add(self, x: float) -> None:
        """One sample (NaN is refused: a statistic of a run must not silently absorb a broken reading)."""
        if x != x:
            raise ValueError("a NaN sample")
        self.n += 1
        self.total += x
        if x < self.min:
            self.min = x
        if x > self.max:
            self.max = x
        size = abs(x)
        if size <= self.lo:
            self.near_zero += 1
            return
        k = min(int((math.log(size) - self._log_lo) / self._log_step), len(self.counts) - 1)
        (self.counts if x > 0 else self.negative)[k] += 1

    def _middle(self, k: int) -> float:
        return math.exp(self._log_lo + (k + 0.5) * self._log_step)

    def quantile(self, q: float) -> float:
        """The sample of rank ``min(n - 1, floor(q n))`` (0-based, in sorted order) to the bins' resolution."""
        if not self.n:
            raise ValueError("no samples")
        if not 0.0 <= q <= 1.0:
            raise ValueError(f"quantile {q!r}: in [0, 1]")
        rank = min(self.n - 1, int(q * self.n))
        if rank in (0, self.n - 1):  # the extremes are kept exactly
            return self.min if rank == 0 else self.max
        bins = [(-self._middle(k), c) for k, c in reversed(list(enumerate(self.negative)))]
        bins.append((0.0, self.near_zero))
        bins += [(self._middle(k), c) for k, c in enumerate(self.counts)]
        seen = 0
        for value, c in bins:
            seen += c
            if seen > rank:
                return min(self.max, max(self.min, value))
        return self.max  # (not reached: the counts sum to n)

    @property
    def mean(self) -> float:
        return self.total / self.n if self.n else math.nan

    def summary(self) -> dict[str, float] | None:
        """How many, p50, p99, the largest, the mean and the bins' relative resolution (None: no samples): an exit
        summary's latency figures."""
        if not self.n:
            return None
        return {"n": self.n, "p50": self.quantile(0.5), "p99": self.quantile(0.99), "max": self.max,
                "mean": self.mean, "resolution": self.resolution}


class Events(Generic[T]):
    """Events of a run (contacts, watchdog trips) in bounded space: the first ``keep`` for a summary (``first``),
    how many in all (``count``, also ``len()``), the last ``recent`` ones, and those a writer has not yet taken
    (:meth:`take`; at most ``keep`` wait: a writer that never takes them loses the oldest, counted in ``lost``)."""

    def __init__(self, keep: int = 1000, recent: int = 16) -> None:
        self.keep = keep
        self.first: list[T] = []
        self.count = 0
        self.recent: deque[T] = deque(maxlen=recent)
        self._fresh: deque[T] = deque(maxlen=keep)
        self.lost = 0  # waited for a writer that did not take them in time: gone from what it writes (counted)

    def add(self, event: T) -> None:
        self.count += 1
        if len(self._fresh) == self.keep:
            self.lost += 1
        if len(self.first) < self.keep:
            self.first.append(event)
        self.recent.append(event)
        self._fresh.append(event)

    def take(self) -> list[T]:
        """The events added since the last call, oldest first."""
        out = list(self._fresh)
        self._fresh.clear()
        return out

    def __len__(self) -> int:
        return self.count
