"""The network's view against the truth over record logs of any length, a chunk of rows at a time (pure numpy).

The same reports as :func:`zswarm.analysis.network.pose_report` and :func:`~zswarm.analysis.network.state_report`
(which define them, over whole arrays, and which the tests hold these to), in memory bounded whatever the run's
length but for one bit per pose the world published and one per state number an agent used: a received pose is
matched to the published one among the truth's rows of its stamp (the world writes its rows in time order), and
the gaps and an agent's starts are followed from one chunk to the next. Rows in another order (not what the world
and the recorder write) are reported by the whole-array functions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from zswarm.analysis.metrics import nondecreasing
from zswarm.analysis.network import pose_report, state_report
from zswarm.protocol.messages import RESTART_DROP

CHUNK = 1 << 16  # rows a chunk
BIT_SPAN = 1 << 27  # state numbers an agent's start is followed over in bits (16 MB at most: 31 days at 50 Hz)
_VALUES = (("t", "stamp"), ("seq", "seq"), ("robot", "robot"), ("x", "x"), ("y", "y"), ("theta", "theta"),
           ("v", "v"), ("r", "r"))


def _chunks(n: int) -> range:
    return range(0, n, CHUNK)


def _match(truth: np.ndarray, t: np.ndarray, received: np.ndarray) -> np.ndarray:
    """For each received pose, the index of the published one with its stamp, robot, number and values, or -1
    (the rows of one instant in turn: as many passes as robots published at one instant)."""
    stamps = received["stamp"]
    at = np.searchsorted(t, stamps, side="left")
    found = np.full(len(received), -1, dtype=np.int64)
    pending = at < len(t)
    k = 0
    while pending.any():
        j = np.minimum(at + k, len(t) - 1)
        pending &= (at + k < len(t)) & (t[j] == stamps)  # (past the instant's rows: nothing left to match)
        same = pending.copy()
        for a, b in _VALUES[1:]:
            same &= truth[a][j] == received[b]
        found[same] = j[same]
        pending &= ~same
        k += 1
    return found


class _Gaps:
    """One robot's published poses, received or not, taken in time order: its counts and its runs of losses."""

    def __init__(self) -> None:
        self.published = self.received = self.gaps = 0
        self.largest: tuple[int, float] | None = None  # (poses, from): the first of the longest run
        self._open: tuple[int, float] | None = None  # the run still going at the last chunk's end

    def add(self, t: np.ndarray, got: np.ndarray) -> None:
        self.published += len(got)
        self.received += int(got.sum())
        missing = ~got
        padded = np.concatenate([[False], missing, [False]]).astype(np.int8)
        edges = np.flatnonzero(np.diff(padded))
        runs = [(int(b - a), float(t[a])) for a, b in zip(edges[::2], edges[1::2], strict=True)]
        if self._open is not None:
            if runs and missing[0]:  # the run goes on from the last chunk
                runs[0] = (self._open[0] + runs[0][0], self._open[1])
            else:
                self._close(self._open)
            self._open = None
        if runs and missing[-1]:
            self._open = runs.pop()
        for run in runs:
            self._close(run)

    def _close(self, run: tuple[int, float]) -> None:
        self.gaps += 1
        if self.largest is None or run[0] > self.largest[0]:
            self.largest = run

    def report(self, period: float) -> dict[str, Any]:
        if self._open is not None:
            self._close(self._open)
            self._open = None
        out: dict[str, Any] = {"published": self.published, "received": self.received,
                               "missing": self.published - self.received, "gaps": self.gaps, "largest_gap": None}
        if self.largest is not None:
            n, first = self.largest
            out["largest_gap"] = {"poses": n, "seconds": round(n * period, 6), "from": first}
        return out


def pose_report_chunked(truth: np.ndarray, received: np.ndarray, start_epoch: float, until: float,
                        pose_rate: float) -> dict[str, Any]:
    """:func:`~zswarm.analysis.network.pose_report`, a chunk at a time (module docstring)."""
    t = truth["t"]
    if not nondecreasing(t, CHUNK):
        return pose_report(truth, received, start_epoch, until, pose_rate)
    seen = np.zeros((len(truth) + 7) // 8, dtype=np.uint8)  # a bit per published pose: received
    duplicates = foreign = 0
    foreign_first, foreign_robots = math.inf, dict[int, int]()
    for s in _chunks(len(received)):
        chunk = received[s:s + CHUNK]
        idx = _match(truth, t, chunk)
        mine = np.unique(idx[idx >= 0], return_counts=True)
        byte, bit = mine[0] >> 3, (1 << (mine[0] & 7)).astype(np.uint8)
        duplicates += int((mine[1] - 1).sum()) + int(((seen[byte] & bit) != 0).sum())
        np.bitwise_or.at(seen, byte, bit)
        other = chunk[idx < 0]
        if len(other):
            foreign += len(other)
            foreign_first = min(foreign_first, float(other["rx"].min()))
            for rid, n in zip(*np.unique(other["robot"], return_counts=True), strict=True):
                foreign_robots[int(rid)] = foreign_robots.get(int(rid), 0) + int(n)
    published = int(np.searchsorted(t, until, side="right"))  # the rows up to the run's end
    gaps: dict[int, _Gaps] = {}
    for s in _chunks(len(truth)):
        rows = truth[s:s + CHUNK]
        got = np.unpackbits(seen[s // 8:(s + len(rows)) // 8 + 1], bitorder="little")[s % 8:s % 8 + len(rows)]
        keep = np.arange(s, s + len(rows)) < published
        for rid in np.unique(rows["robot"]).tolist():
            here = rows["robot"] == rid
            gaps.setdefault(rid, _Gaps())
            if (here & keep).any():
                gaps[rid].add(rows["t"][here & keep], got[here & keep].astype(bool))
    per_robot = {str(rid): gaps[rid].report(1.0 / pose_rate) for rid in sorted(gaps)}
    worst_id = max((k for k, g in per_robot.items() if g["largest_gap"] is not None),
                   key=lambda k: per_robot[k]["largest_gap"]["poses"], default=None)
    received_n = sum(g["received"] for g in per_robot.values())
    return {
        "poses": {"published": published, "received": received_n, "missing": published - received_n,
                  "duplicates": duplicates, "gaps": sum(g["gaps"] for g in per_robot.values()),
                  "largest_gap": None if worst_id is None else
                  {"robot": int(worst_id), **per_robot[worst_id]["largest_gap"]},
                  "per_robot": per_robot},
        "foreign_poses": {"count": foreign, "first_time": None if not foreign else foreign_first - start_epoch,
                          "per_robot": {str(r): n for r, n in sorted(foreign_robots.items())},
                          "note": "received on robot/<id>/pose but not published by the world; never used in "
                                  "results"},
    }


class _Starts:
    """One agent's state numbers in order of receipt, followed a chunk at a time: its starts (a number falling back
    by more than ``RESTART_DROP`` from the highest so far), each one's distinct numbers (a bit per number) and
    highest."""

    def __init__(self) -> None:
        self.done: list[tuple[int, int]] = []  # (distinct, highest) of each start before the current one
        self.rows = 0
        self._top = -1
        self._bits = np.zeros(0, dtype=np.uint8)  # a bit per number from _base, as far as numbers came
        self._base: int | None = None
        self._far: set[int] = set()  # numbers outside the bits' span
        self._distinct = 0
        self._started = False

    def add(self, seq: np.ndarray) -> None:
        self.rows += len(seq)
        while len(seq):
            if not self._started:
                self._started, self._top = True, -1
            top = np.maximum.accumulate(np.concatenate([[self._top], seq.astype(np.int64)]))[:-1]
            drop = np.flatnonzero(seq < top - RESTART_DROP)
            part, seq = (seq, seq[:0]) if not len(drop) else (seq[:drop[0]], seq[drop[0]:])
            self._take(part)
            if len(drop):
                self._end()
                self._started, self._top = True, -1

    def _take(self, part: np.ndarray) -> None:
        if not len(part):
            return
        numbers = np.unique(part.astype(np.int64))
        if self._base is None:
            self._base = max(int(numbers[0]) - BIT_SPAN // 2, 0)  # the bits cover BIT_SPAN numbers from here
        inside = (numbers >= self._base) & (numbers < self._base + BIT_SPAN)
        for number in numbers[~inside].tolist():  # (far from the rest: a forged or corrupt number, kept apart)
            if number not in self._far:
                self._far.add(number)
                self._distinct += 1
        k = numbers[inside] - self._base
        if len(k) and int(k[-1]) >> 3 >= len(self._bits):
            self._bits = np.concatenate([self._bits, np.zeros((int(k[-1]) >> 3) + 1 - len(self._bits),
                                                              dtype=np.uint8)])
        byte, bit = k >> 3, (1 << (k & 7)).astype(np.uint8)
        self._distinct += int(((self._bits[byte] & bit) == 0).sum())
        np.bitwise_or.at(self._bits, byte, bit)
        self._top = max(self._top, int(numbers[-1]))

    def _end(self) -> None:
        self.done.append((self._distinct, self._top))
        self._bits, self._distinct, self._base, self._far = np.zeros(0, dtype=np.uint8), 0, None, set()

    def parts(self) -> list[tuple[int, int]]:
        return self.done + ([(self._distinct, self._top)] if self._started else [])


def state_report_chunked(states: np.ndarray, sent: dict[int, int | None], robots: list[int]) -> dict[str, Any]:
    """:func:`~zswarm.analysis.network.state_report`, a chunk at a time (module docstring)."""
    if not nondecreasing(states["rx"], CHUNK):
        return state_report(states, sent, robots)
    starts = {rid: _Starts() for rid in robots}
    for s in _chunks(len(states)):
        chunk = states[s:s + CHUNK]
        for rid in robots:
            mine = chunk["seq"][chunk["robot"] == rid]
            if len(mine):
                starts[rid].add(mine)
    out: dict[str, Any] = {}
    for rid in robots:
        parts = starts[rid].parts()
        own = sent.get(rid)
        total = sum(h for _, h in parts[:-1]) + (own if own is not None else (parts[-1][1] if parts else 0))
        received = sum(d for d, _ in parts)
        out[str(rid)] = {"sent": total, "sent_source": "exit summary" if own is not None else
                         ("highest number received" if parts else "none received"),
                         "received": received, "lost": max(0, total - received), "starts": len(parts),
                         "duplicates": starts[rid].rows - received}
    return out
