"""A run's statistics in constant space: a million ticks through them, their size constant, their percentiles
within 1 % of the exact ones."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zswarm.runtime.stats import LogHistogram


def _exact(samples: np.ndarray, q: float) -> float:
    ordered = np.sort(samples)
    return float(ordered[min(len(ordered) - 1, int(q * len(ordered)))])


def test_a_million_ticks_keep_the_size_and_give_the_whole_runs_percentiles() -> None:
    rng = np.random.default_rng(7)
    # a loop latency of a long run: 4 ms typical, a lognormal spread, a tail of 30-80 ms stalls
    samples = np.concatenate([rng.lognormal(math.log(4e-3), 0.3, 990_000), rng.uniform(0.03, 0.08, 10_000)])
    rng.shuffle(samples)
    h = LogHistogram()
    bins = len(h.counts)
    tracemalloc.start()
    try:
        for x in samples[:10_000].tolist():
            h.add(x)
        early = tracemalloc.get_traced_memory()[0]
        for x in samples[10_000:].tolist():
            h.add(x)
        late = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    assert len(h.counts) == bins and h.n == 1_000_000 and sum(h.counts) + sum(h.negative) + h.near_zero == h.n
    assert late - early < 64 * 1024, f"{late - early} B more after 990,000 more samples"
    for q in (0.0, 0.01, 0.5, 0.9, 0.99, 0.999, 1.0):
        assert h.quantile(q) == pytest.approx(_exact(samples, q), rel=0.01), q
    summary = h.summary()
    assert summary is not None
    assert summary["max"] == samples.max() and summary["n"] == 1_000_000
    assert summary["mean"] == pytest.approx(samples.mean(), rel=1e-9)


@given(st.lists(st.floats(-500.0, 500.0), min_size=1, max_size=300), st.floats(0.0, 1.0))
def test_any_quantile_lies_within_the_resolution_of_the_exact_one(values: list[float], q: float) -> None:
    h = LogHistogram()
    for v in values:
        h.add(v)
    exact = _exact(np.array(values), q)
    got = h.quantile(q)
    if abs(exact) <= h.lo:  # (within lo of zero: its own bin, good to lo)
        assert abs(got - exact) <= h.lo
    else:
        assert got == pytest.approx(exact, rel=h.resolution / 2 + 1e-12)


def test_negative_samples_keep_their_sign() -> None:
    h = LogHistogram()
    for x in (-0.003, -0.002, 0.0, 0.004, 0.005):  # a state stamped ahead of a skewed clock, say
        h.add(x)
    assert h.quantile(0.0) == -0.003 and h.quantile(0.2) == pytest.approx(-0.002, rel=0.005)
    assert h.quantile(0.4) == 0.0 and h.quantile(0.99) == 0.005


def test_bad_input_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="NaN"):
        LogHistogram().add(float("nan"))
    with pytest.raises(ValueError, match="no samples"):
        LogHistogram().quantile(0.5)
    with pytest.raises(ValueError, match="resolution"):
        LogHistogram(resolution=0.0)
    with pytest.raises(ValueError, match="range"):
        LogHistogram(lo=1.0, hi=0.5)
    assert LogHistogram().summary() is None


def test_events_keep_the_first_ones_a_count_and_what_the_writer_has_not_taken() -> None:
    from zswarm.runtime.stats import Events

    events: Events[int] = Events(keep=100, recent=4)
    written: list[int] = []
    for k in range(100_000):
        events.add(k)
        if k % 50 == 49:  # the writer takes them every 50 (the truth record: every 0.5 s)
            written += events.take()
    assert written == list(range(100_000))  # every one written, in order
    assert events.first == list(range(100)) and events.count == len(events) == 100_000
    assert list(events.recent) == [99_996, 99_997, 99_998, 99_999]
    for k in range(1000):  # a writer that stops taking: the oldest waiting go, still counted
        events.add(k)
    assert events.take() == list(range(900, 1000)) and events.count == 101_000 and events.lost == 900
