"""How the network's view of a run differs from its truth: lost, duplicated and foreign messages (pure numpy).

Poses: the world's ground truth lists every pose it published, by (robot, sequence number), with its exact
values; a pose the recorder received is the world's when one published pose has that key *and* those
values. Every other pose received on ``robot/<id>/pose`` is foreign traffic (a forger, a replay with
altered values, another world on the same swarm name): counted, dated, never used. Published poses the
recorder never received are lost, in runs of consecutive sequence numbers (gaps).

States: an agent numbers its states 1, 2, 3 ... from each start, so the numbers received say how many
it sent up to the last one seen; its own exit summary (``states_sent``) says how many it sent in all
(its last start). A start shows in the stream as the numbers falling back by more than ``RESTART_DROP``
(:mod:`zswarm.protocol.messages`: the agents' plausibility check takes the same rule).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from zswarm.protocol.messages import RESTART_DROP


def _keys(robot: np.ndarray, seq: np.ndarray) -> np.ndarray:
    return (robot.astype(np.int64) << 32) | seq.astype(np.int64)


def _genuine(truth: np.ndarray, received: np.ndarray) -> np.ndarray:
    """For each received pose, the index of the identical published one, or -1."""
    if not len(truth) or not len(received):
        return np.full(len(received), -1)
    pub = _keys(truth["robot"], truth["seq"])
    order = np.argsort(pub, kind="stable")
    rec = _keys(received["robot"], received["seq"])
    at = np.clip(np.searchsorted(pub[order], rec), 0, len(pub) - 1)
    idx = order[at]
    same = pub[idx] == rec
    for a, b in (("t", "stamp"), ("x", "x"), ("y", "y"), ("theta", "theta"), ("v", "v"), ("r", "r")):
        same &= truth[a][idx] == received[b]
    return np.where(same, idx, -1)


def _runs(missing: np.ndarray) -> list[tuple[int, int]]:
    """(first index, length) of every run of True."""
    padded = np.concatenate([[False], missing, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b - a)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _robot_gaps(t: np.ndarray, got: np.ndarray, period: float) -> dict[str, Any]:
    runs = _runs(~got)
    largest = max(runs, key=lambda r: r[1], default=None)
    out: dict[str, Any] = {"published": len(got), "received": int(got.sum()), "missing": int((~got).sum()),
                           "gaps": len(runs), "largest_gap": None}
    if largest is not None:
        first, n = largest
        out["largest_gap"] = {"poses": n, "seconds": round(n * period, 6), "from": float(t[first])}
    return out


def pose_report(truth: np.ndarray, received: np.ndarray, start_epoch: float, until: float,
                pose_rate: float) -> dict[str, Any]:
    """Published (``truth`` rows up to mission time ``until``) against received (``network_poses`` rows)."""
    match = _genuine(truth, received)
    genuine = match >= 0
    window = truth["t"] <= until
    seen = np.zeros(len(truth), dtype=bool)
    seen[match[genuine]] = True
    per_robot: dict[str, Any] = {}
    for rid in np.unique(truth["robot"]):
        mine = window & (truth["robot"] == rid)
        per_robot[str(int(rid))] = _robot_gaps(truth["t"][mine], seen[mine], 1.0 / pose_rate)
    gaps = [g for g in per_robot.values() if g["largest_gap"] is not None]
    worst = max(gaps, key=lambda g: g["largest_gap"]["poses"], default=None)
    foreign = received[~genuine]
    return {
        "poses": {
            "published": int(window.sum()), "received": int(seen[window].sum()),
            "missing": int(window.sum() - seen[window].sum()),
            "duplicates": int(genuine.sum() - len(np.unique(match[genuine]))),
            "gaps": sum(g["gaps"] for g in per_robot.values()),
            "largest_gap": None if worst is None else
            {"robot": int(next(k for k, g in per_robot.items() if g is worst)), **worst["largest_gap"]},
            "per_robot": per_robot,
        },
        "foreign_poses": {
            "count": len(foreign),
            "first_time": None if not len(foreign) else float(foreign["rx"].min() - start_epoch),
            "per_robot": {str(int(r)): int((foreign["robot"] == r).sum()) for r in np.unique(foreign["robot"])},
            "note": "received on robot/<id>/pose but not published by the world; never used in results",
        },
    }


def _incarnations(seq: np.ndarray) -> list[np.ndarray]:
    """An agent's state numbers in order of receipt, split where it started again."""
    parts: list[list[int]] = []
    top = -1
    for number in seq.tolist():
        if not parts or number < top - RESTART_DROP:
            parts.append([])
            top = -1
        parts[-1].append(number)
        top = max(top, number)
    return [np.array(p, dtype=np.int64) for p in parts]


def state_report(states: np.ndarray, sent: dict[int, int | None], robots: list[int]) -> dict[str, Any]:
    """Per agent: states sent (its own count of its last start, else the highest number received) against
    states received (distinct numbers per start), lost, duplicated."""
    out: dict[str, Any] = {}
    for rid in robots:
        mine = states[states["robot"] == rid]
        parts = _incarnations(mine["seq"][np.argsort(mine["rx"], kind="stable")])
        distinct = [len(np.unique(p)) for p in parts]
        highest = [int(p.max()) for p in parts]
        own = sent.get(rid)
        total = sum(highest[:-1]) + (own if own is not None else (highest[-1] if highest else 0))
        received = sum(distinct)
        out[str(rid)] = {"sent": total, "sent_source": "exit summary" if own is not None else
                         ("highest number received" if parts else "none received"),
                         "received": received, "lost": max(0, total - received), "starts": len(parts),
                         "duplicates": int(len(mine) - received)}
    return out
