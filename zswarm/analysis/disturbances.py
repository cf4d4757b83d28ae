"""What disturbed a run from outside the law, told apart from how the system reacted.

- ``disturbances`` are *machine evidence* only: a loop that did not run for longer than its stall
  threshold (0.1 s), measured by that process against its own monotonic clock -- the world's physics
  loop, or an agent's control loop. The machine (or the OS) froze it; the law cannot be blamed.
- ``reactions`` are what the system did about something: an agent's fail-safe episodes, an axis
  watchdog expiring. They are reported with their mission times, but they never excuse a window of a
  judgement: an agent bug produces them as well as a frozen machine does.

The formation law is only asked to hold the formation while its real-time assumptions hold. After a
disturbance the law pulls the formation back by itself; ``undisturbed`` marks the samples outside every
disturbance and its recovery time, so a run can be judged there and its recoveries judged separately.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from zswarm.protocol.messages import FLAG_FAILSAFE, FLAG_LATE_POSES, HOLDS_SWARM

RECOVERY_TIME = 1.5  # s after a disturbance ends: the paper-unicycle law settles from rest in about 2.5 s


def _starts_after_zero(items: list[dict[str, Any]]) -> list[dict[str, Any]]:
    # before the mission starts nothing moves: what happens while waiting disturbs nothing
    return sorted((d for d in items if d["to"] >= 0.0), key=lambda d: (d["from"], d["what"]))


CONVERGED = 0.05  # m: a run converged when its shape error stays under this over its judged window, no contact


def collect(world: Sequence[Sequence[float]], agents: Mapping[int, Sequence[Sequence[float]]]) -> list[dict[str, Any]]:
    """Machine evidence: the world's and each agent's loop stalls (``[from, lateness]``), from their own records."""
    out: list[dict[str, Any]] = []
    for start, late in world:
        out.append({"from": start, "to": start + late, "what": f"world frozen for {late:.2f} s"})
    for rid, stalls in agents.items():
        for start, late in stalls:
            out.append({"from": start, "to": start + late, "what": f"agent {rid} frozen for {late:.2f} s"})
    return _starts_after_zero(out)


def failsafe_episodes(states: np.ndarray) -> dict[int, list[list[float]]]:
    """Each agent's fail-safe episodes ``[from, to, why]`` (mission times; why: the flag it held the swarm with
    in the episode, FLAG_SLOW_LINKS or FLAG_LATE_POSES, the last one said, else 0.0) from the states the recorder
    wrote as they came (``network_states.npy``: robot, mission_time, flags, in receive order): an episode is a run
    of its states flagged FAILSAFE, to the latest mission time among them. Read from disk at the end, so the
    launcher holds no list growing with the run."""
    out: dict[int, list[list[float]]] = {}
    for rid in np.unique(states["robot"]):
        mine = states[states["robot"] == rid]
        on = (mine["flags"] & FLAG_FAILSAFE) != 0
        if not on.any():
            continue
        edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
        held = (mine["flags"] & HOLDS_SWARM).astype(float)
        episodes = []
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            said = held[a:b][held[a:b] != 0]
            episodes.append([float(mine["mission_time"][a]), float(mine["mission_time"][a:b].max()),
                             float(said[-1]) if len(said) else 0.0])
        out[int(rid)] = episodes
    return out


def reactions(world: Mapping[str, Any] | None, failsafe: Mapping[int, Sequence[Sequence[float]]],
              watchdog_timeout: float) -> list[dict[str, Any]]:
    """The system's own reactions: axis watchdog expiries (the world's summary) and agents' fail-safe episodes
    (``[from, to]``, or ``[from, to, why]``: why the swarm held with it, the state flag FLAG_SLOW_LINKS or
    FLAG_LATE_POSES it said, 0: neither; 1 in recordings before LATE_POSES: its slow links)."""
    out: list[dict[str, Any]] = []
    for rid, trips in (world or {}).get("watchdog_trips", {}).items():
        for t in trips:  # the last command arrived one timeout before the trip
            out.append({"from": t - watchdog_timeout, "to": t, "what": f"robot {rid}: axis watchdog expired",
                        "kind": "watchdog"})
    for rid, episodes in failsafe.items():
        for a, b, *said in episodes:
            flag = int(said[0]) if said else 0
            why = (": its poses late, the swarm held with it" if flag == FLAG_LATE_POSES else
                   ": its links too slow, the swarm held with it" if flag else "")
            out.append({"from": a, "to": b, "what": f"agent {rid}: fail-safe{why}", "kind": "failsafe"})
    return _starts_after_zero(out)


def undisturbed(t: np.ndarray, disturbances: Sequence[Mapping[str, Any]],
                recovery: float = RECOVERY_TIME) -> np.ndarray:
    """True where ``t`` lies outside every disturbance and the ``recovery`` seconds after it."""
    ok = np.ones(len(t), dtype=bool)
    for d in disturbances:
        ok &= ~((t >= d["from"]) & (t <= d["to"] + recovery))
    return ok


def worst_recovery(t: np.ndarray, e: np.ndarray, disturbances: Sequence[Mapping[str, Any]], bound: float,
                   after: float = -np.inf, before: float = np.inf) -> float:
    """The longest time, after a disturbance ending in [after, before], until ``e`` is back under ``bound``.

    ``inf`` when it never comes back within the run; 0 when no disturbance ends in that interval.
    """
    worst = 0.0
    for d in disturbances:
        end = d["to"]
        if not after <= end <= min(before, t[-1]):
            continue
        back = np.nonzero((t >= end) & (e < bound))[0]
        worst = max(worst, float(t[back[0]] - end) if len(back) else float("inf"))
    return worst


def describe(disturbances: Sequence[Mapping[str, Any]], limit: int = 4) -> str:
    shown = "; ".join(f"t={d['from']:.2f}: {d['what']}" for d in disturbances[:limit])
    more = f"; and {len(disturbances) - limit} more" if len(disturbances) > limit else ""
    return f"{len(disturbances)} disturbance(s): {shown}{more}" if disturbances else "no disturbances"


@dataclass(frozen=True)
class Judgement:
    """How a run held its formation from ``after`` on, judged outside the disturbances."""

    max_error: float  # m, largest formation error at undisturbed samples from ``after`` on
    max_error_time: float
    undisturbed_fraction: float  # of the samples from ``after`` on
    undisturbed_time: float  # s of them
    worst_recovery: float  # s, longest return under the bound after a disturbance (0: none to judge)
    settle_time: float | None  # see :func:`first_settle_time`
    disturbances: str  # ``describe`` of them

    def __str__(self) -> str:
        return (f"max e {self.max_error:.4f} m at t={self.max_error_time:.2f} s outside disturbances, "
                f"{self.undisturbed_time:.2f} s ({self.undisturbed_fraction:.0%}) of the window undisturbed, "
                f"worst recovery {self.worst_recovery:.2f} s, settle {self.settle_time} s; {self.disturbances}")


SETTLE_HOLD = 1.0  # s below the threshold, undisturbed, for a crossing to count as settled


def first_settle_time(t: np.ndarray, e: np.ndarray, disturbances: Sequence[Mapping[str, Any]],
                threshold: float = 1e-2, hold: float = SETTLE_HOLD) -> float | None:
    """When the formation first settled: the first time e went (or was) below ``threshold`` and stayed
    there until the next disturbance began (or the run ended), for at least ``hold`` seconds.

    Without disturbances this is :func:`zswarm.analysis.metrics.settle_time_to_end`. A disturbance later
    in the run does not move it: how the formation recovers is judged separately.
    """
    starts = np.sort(np.array([d["from"] for d in disturbances], dtype=float))
    below = e < threshold
    crossings = np.flatnonzero(below & ~np.concatenate(([False], below[:-1])))
    for k in crossings:
        later = starts[starts > t[k]]
        until = float(later[0]) if len(later) else np.inf
        segment = (t >= t[k]) & (t < until)
        if below[segment].all() and (until == np.inf or until - t[k] >= hold):
            return float(t[k])
    return None


def judge(t: np.ndarray, e: np.ndarray, disturbances: Sequence[Mapping[str, Any]], after: float, bound: float,
          settle_threshold: float = 1e-2, recovery: float = RECOVERY_TIME) -> Judgement:
    ok = undisturbed(t, disturbances, recovery)
    window = t >= after
    judged = ok & window
    idx = np.flatnonzero(judged)
    worst = int(idx[np.argmax(e[idx])]) if len(idx) else None
    settle = first_settle_time(t, e, disturbances, settle_threshold)
    return Judgement(
        max_error=float(e[worst]) if worst is not None else float("nan"),
        max_error_time=float(t[worst]) if worst is not None else float("nan"),
        undisturbed_fraction=float(judged.sum() / max(window.sum(), 1)),
        undisturbed_time=float(judged.sum() * np.median(np.diff(t))) if len(t) > 1 else 0.0,
        worst_recovery=worst_recovery(t, e, disturbances, bound, after=after - recovery, before=t[-1] - recovery),
        settle_time=settle,
        disturbances=describe(disturbances),
    )
