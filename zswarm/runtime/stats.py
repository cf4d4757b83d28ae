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
    """Counts of non-negative samples in bins ``[lo (1 + r)^k, lo (1 + r)^(k + 1))``; samples at or below ``lo``
    count in the first bin, at or above ``hi`` in the last (the exact extremes are kept apart). Its size is fixed
    at construction (about ``ln(hi / lo) / r`` bins: 2,080 for the defaults)."""

    def __init__(self, lo: float = DEFAULT_LO, hi: float = DEFAULT_HI, resolution: float = DEFAULT_RESOLUTION) -> None:
        if not (0.0 < lo < hi and math.isfinite(hi)):
            raise ValueError(f"histogram range [{lo!r}, {hi!r}]: needs 0 < lo < hi, both finite")
        if not 0.0 < resolution <= 1.0:
            raise ValueError(f"histogram resolution {resolution!r}: a relative bin width in (0, 1]")
        self.lo, self.hi, self.resolution = lo, hi, resolution
        self._log_lo, self._log_step = math.log(lo), math.log1p(resolution)
        self.counts = [0] * (math.ceil((math.log(hi) - self._log_lo) / self._log_step) + 1)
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
        k = 0 if x <= self.lo else int((math.log(x) - self._log_lo) / self._log_step)
        self.counts[min(k, len(self.counts) - 1)] += 1

    def quantile(self, q: float) -> float:
        """The sample of rank ``min(n - 1, floor(q n))`` (0-based, in sorted order) to the bins' resolution."""
        if not self.n:
            raise ValueError("no samples")
        if not 0.0 <= q <= 1.0:
            raise ValueError(f"quantile {q!r}: in [0, 1]")
        rank = min(self.n - 1, int(q * self.n))
        seen = 0
        for k, c in enumerate(self.counts):
            seen += c
            if seen > rank:
                middle = math.exp(self._log_lo + (k + 0.5) * self._log_step)
                return min(self.max, max(self.min, middle))
        return self.max  # (not reached: the counts sum to n)

    @property
    def mean(self) -> float:
        return self.total / self.n if self.n else math.nan

    def summary(self) -> dict[str, float] | None:
        """How many, p50, p99 and the largest (None: no samples): an exit summary's latency figures."""
        if not self.n:
            return None
        return {"n": self.n, "p50": self.quantile(0.5), "p99": self.quantile(0.99), "max": self.max,
                "mean": self.mean, "resolution": self.resolution}


class Events(Generic[T]):
    """Events of a run (contacts, watchdog trips) in bounded space: the first ``keep`` for a summary (``first``),
    how many in all (``count``, also ``len()``), the last ``recent`` ones, and those a writer has not yet taken
    (:meth:`take`; at most ``keep`` wait: a writer that never takes them loses the oldest, still counted)."""

    def __init__(self, keep: int = 1000, recent: int = 16) -> None:
        self.keep = keep
        self.first: list[T] = []
        self.count = 0
        self.recent: deque[T] = deque(maxlen=recent)
        self._fresh: deque[T] = deque(maxlen=keep)

    def add(self, event: T) -> None:
        self.count += 1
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
