"""A launched run's ground truth taken a chunk of samples at a time, so that computing its results needs memory
bounded whatever the run's length: the poses resampled per chunk (:class:`Resampler`), the summary's figures
accumulated exactly (:class:`RunMetrics`: what :func:`zswarm.analysis.metrics.summarise` gives over the whole
arrays), and what the figures draw kept at most :data:`FIGURE_SAMPLES` samples long (:class:`FigureSamples`).

(Held whole, the arrays of an hour of paper-unicycle, their reference and their temporaries took the launcher to
760 MB at the end of the run, growing with its length.)
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from zswarm.agent.law.control import wrap
from zswarm.analysis.metrics import SETTLE_THRESHOLD, closest_approach, nondecreasing, theta_d_of
from zswarm.scenarios.model import Scenario

CHUNK = 6000  # samples a chunk (60 s at the reference's 0.01 s)
FIGURE_SAMPLES = 20_000  # at most this many samples a figure draws: every k-th of a longer run


class Resampler:
    """One robot's poses (rows t, x, y, theta, v, r; sorted by t, as the world writes them) on the sample times of
    one chunk after another, increasing: the values ``np.interp`` gives over the whole rows (the heading unwrapped
    over them), from the few rows around the chunk."""

    def __init__(self, rows: np.ndarray) -> None:
        a = np.asarray(rows, dtype=float).reshape(-1, 6)  # (a mapped file's rows stay mapped)
        if not nondecreasing(a[:, 0], CHUNK):
            a = a[np.argsort(a[:, 0], kind="stable")]  # (not the world's order: sorted, a copy)
        self.rows = a
        self._start, self._win = 0, a[:1, 3].copy()  # the headings unwrapped, rows _start.. of the last window

    def _headings(self, lo: int, hi: int) -> np.ndarray:
        """The unwrapped headings of rows lo..hi (lo at or after the last window's), carried on from the last
        window as the unwrap over every row from the first carries them."""
        start, win = self._start, self._win
        end = start + len(win) - 1
        new = np.unwrap(self.rows[end:hi + 1, 3])
        new += win[-1] - new[0]
        full = np.concatenate([win[lo - start:], new[1:]]) if lo <= end else new[lo - end:]
        self._start, self._win = lo, full
        return full

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(inside, q (k, 2), theta (k,), vr (k, 2)) on the times ``t`` it covers (``inside``: which)."""
        a = self.rows
        if len(a) < 2:
            return np.zeros(len(t), dtype=bool), np.empty((0, 2)), np.empty(0), np.empty((0, 2))
        stamps = a[:, 0]
        inside = (t >= stamps[0]) & (t <= stamps[-1])
        x = t[inside]
        if not len(x):
            return inside, np.empty((0, 2)), np.empty(0), np.empty((0, 2))
        lo = max(int(np.searchsorted(stamps, x[0], side="right")) - 1, 0)
        hi = min(int(np.searchsorted(stamps, x[-1], side="right")), len(a) - 1)
        s = stamps[lo:hi + 1]
        win = a[lo:hi + 1]
        q = np.column_stack([np.interp(x, s, win[:, 1]), np.interp(x, s, win[:, 2])])
        theta = np.interp(x, s, self._headings(lo, hi))
        vr = np.column_stack([np.interp(x, s, win[:, 4]), np.interp(x, s, win[:, 5])])
        return inside, q, theta, vr


def resample_chunk(robots: list[Resampler], t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every robot on ``t``: (q (T, N, 2), theta (T, N), vr (T, N, 2)), NaN where a robot's poses do not cover."""
    n = len(robots)
    q, th, vr = np.full((len(t), n, 2), np.nan), np.full((len(t), n), np.nan), np.full((len(t), n, 2), np.nan)
    for i, robot in enumerate(robots):
        inside, qi, thi, vri = robot.at(t)
        q[inside, i], th[inside, i], vr[inside, i] = qi, thi, vri
    return q, th, vr


class RunMetrics:
    """:func:`~zswarm.analysis.metrics.summarise` of a run fed a chunk of samples at a time, exactly."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.samples = 0
        self.first_t = self.last_t = math.nan
        self.closest = (0, 0, 0, math.inf)  # (sample, i, j, distance): the first sample of the smallest
        self.closest_time = math.nan
        self.settle: float | None = None  # the time just after the last sample at or above the threshold
        self.above_last = False  # the last sample so far is at or above it (its successor is still to come)
        self.ever_above = False
        self.saturated_time = 0.0
        self._last_saturated = False
        self.last_e = math.nan
        self.last_eta: np.ndarray | None = None
        self.last_theta: np.ndarray | None = None

    def add(self, t: np.ndarray, q: np.ndarray, eta: np.ndarray, theta: np.ndarray | None, saturated: np.ndarray,
            e: np.ndarray) -> None:
        if not len(t):
            return
        k, i, j, d = closest_approach(q)
        if d < self.closest[3]:  # (strictly: the first sample of the smallest, as over the whole run)
            self.closest, self.closest_time = (self.samples + k, i, j, d), float(t[k])
        above = np.flatnonzero(e >= SETTLE_THRESHOLD)
        if self.above_last:  # the last chunk ended above: this chunk's first sample is just after it
            self.settle = float(t[0])
        if len(above):
            self.ever_above = True
            self.above_last = bool(above[-1] == len(e) - 1)
            self.settle = None if self.above_last else float(t[above[-1] + 1])
        else:
            self.above_last = False
        sat = np.any(saturated, axis=1)
        if self._last_saturated:  # the last sample's interval reaches this chunk's first
            self.saturated_time += float(t[0] - self.last_t)
        dt = np.diff(t)
        self.saturated_time += float(np.sum(dt[sat[:-1]]))
        self._last_saturated = bool(sat[-1])
        if not self.samples:
            self.first_t = float(t[0])
        self.samples += len(t)
        self.last_t, self.last_e = float(t[-1]), float(e[-1])
        self.last_eta, self.last_theta = eta[-1].copy(), None if theta is None else theta[-1].copy()

    def summary(self) -> dict[str, Any]:
        s = self.scenario
        _, i, j, closest = self.closest
        settle = self.first_t if not self.ever_above else self.settle
        assert self.last_eta is not None, "no samples"
        summary: dict[str, Any] = {
            "scenario": s.name, "model": s.model, "n_robots": s.n_robots, "duration": self.last_t,
            "min_distance": closest, "min_distance_time": self.closest_time,
            "min_distance_pair": [i + 1, j + 1], "body_clearance": closest - 2 * s.robot.body_radius,
            "final_formation_error": self.last_e, "settle_time": settle, "settle_threshold": SETTLE_THRESHOLD,
            "eta_final": self.last_eta.tolist(), "eta_f_final": s.schedule.at(self.last_t).tolist(),
            "saturated_time": self.saturated_time,
        }
        if self.last_theta is not None:
            heading = wrap(self.last_theta - theta_d_of(s, np.array([self.last_t]))[0])
            summary["final_heading_error_max"] = float(np.max(np.abs(heading)))
        return summary


class FigureSamples:
    """Every ``stride``-th sample of a run (the figures' curves: at most :data:`FIGURE_SAMPLES`), plus its last."""

    def __init__(self, total: int) -> None:
        self.stride = max(1, math.ceil(total / FIGURE_SAMPLES))
        self.parts: dict[str, list[np.ndarray]] = {}
        self._next = 0  # the index of the next sample kept
        self._seen = 0
        self._last: dict[str, np.ndarray] = {}

    def add(self, **arrays: np.ndarray) -> None:
        n = len(next(iter(arrays.values())))
        take = np.arange(self._next - self._seen, n, self.stride)
        for name, a in arrays.items():
            self.parts.setdefault(name, []).append(a[take].copy())
            self._last[name] = a[-1:].copy()
        if len(take):
            self._next = self._seen + int(take[-1]) + self.stride
        self._seen += n

    def get(self, name: str) -> np.ndarray:
        parts = self.parts[name]
        kept = (self._next - self.stride) if parts else -1
        if kept != self._seen - 1:  # the last sample too, so that a curve reaches the run's end
            parts = [*parts, self._last[name]]
        return np.concatenate(parts)


POSE_COLUMNS = ("t", "x", "y", "theta", "v", "r")


@contextmanager
def poses_on_disk(rows: np.ndarray, folder: Path) -> Iterator[dict[int, np.ndarray]]:
    """Per robot, an array (T, 6) of (t, x, y, theta, v, r) in time order from the truth's ``rows`` (by time, then
    robot), as :meth:`zswarm.sim_bridge.truth.Truth.poses` gives them, but each in a file in ``folder`` mapped, and
    unlinked at once: the copy of a run's truth takes no anonymous memory (an hour of ring-32 is half a gigabyte),
    only that much room on the folder's disk while the results are computed."""
    counts: dict[int, int] = {}
    for s in range(0, len(rows), CHUNK):
        ids, n = np.unique(rows["robot"][s:s + CHUNK], return_counts=True)
        for rid, k in zip(ids.tolist(), n.tolist(), strict=True):
            counts[rid] = counts.get(rid, 0) + k
    out: dict[int, np.ndarray] = {}
    try:
        for rid in sorted(counts):
            out[rid] = scratch(folder, (counts[rid], 6))
        filled = dict.fromkeys(counts, 0)
        for s in range(0, len(rows), CHUNK):
            chunk = rows[s:s + CHUNK]
            for rid in np.unique(chunk["robot"]).tolist():
                mine = chunk[chunk["robot"] == rid]
                dst = out[rid][filled[rid]:filled[rid] + len(mine)]
                for c, name in enumerate(POSE_COLUMNS):
                    dst[:, c] = mine[name]
                filled[rid] += len(mine)
        yield out
    finally:
        out.clear()


def scratch(folder: Path, shape: tuple[int, ...]) -> np.ndarray:
    """A float array in a file mapped and unlinked at once (nothing is left behind, whatever ends the process): in
    ``folder``, or where it cannot be mapped for writing (a 9p share, such as the HIL VM's view of the host), in
    the system's temporary folder (``TMPDIR``); where neither can, in memory."""
    for place in (folder, Path(tempfile.gettempdir())):
        try:
            fd, name = tempfile.mkstemp(prefix=".zswarm-scratch-", suffix=".npy.tmp", dir=place)
        except OSError:
            continue
        os.close(fd)
        try:
            return np.lib.format.open_memmap(name, mode="w+", dtype=float, shape=shape)
        except OSError:
            continue
        finally:
            os.unlink(name)
    return np.zeros(shape)
