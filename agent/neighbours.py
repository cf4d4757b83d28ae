"""What an agent knows about the others: their latest shared states, ages and liveness (pure).

Policy for a neighbour's state of age ``a`` (mission time now minus the state's own stamp):

- ``a <= stale_after`` (default 0.1 s): **fresh**, used as received, its position predicted forward by
  its own shared velocity over ``a`` (this compensates the network delay);
- ``stale_after < a <= horizon`` (default 0.5 s): **stale**, still used, predicted forward the same way;
- ``a > horizon``, its liveliness token disappeared, or it says it is in fail-safe: **lost** -- left
  out of the formation terms and of S, but its last known position stays an obstacle (the collision term of (6), see
  :func:`zswarm.agent.law.potential.obstacle_gradient`): its robot is still a body in the world;
- never heard: **unknown**, neither used nor avoided (nothing is known of it).

A lost neighbour rejoins as soon as a fresh state arrives while its token is present.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from zswarm.protocol.messages import FLAG_FAILSAFE, AgentState


class Standing(Enum):
    FRESH = "fresh"
    STALE = "stale"
    LOST = "lost"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class NeighbourPolicy:
    stale_after: float = 0.1  # s
    horizon: float = 0.5  # s


@dataclass
class Entry:
    state: AgentState | None = None
    alive: bool = True  # until a liveliness DELETE says otherwise
    token_seen: bool = False


@dataclass
class View:
    """The others as one tick sees them (arrays over the robots used)."""

    ids: list[int]  # 1-based robot ids in formation use (fresh or stale)
    positions: np.ndarray  # (M, 2), predicted to now
    velocities: np.ndarray  # (M, 2)
    s_terms: np.ndarray  # (M,)
    s_rates: np.ndarray  # (M,)
    obstacles: np.ndarray  # (K, 2) last known positions of lost robots
    ages: dict[int, float] = field(default_factory=dict)  # every robot ever heard: age in s
    standing: dict[int, Standing] = field(default_factory=dict)


class NeighbourTable:
    def __init__(self, own_id: int, n_robots: int, policy: NeighbourPolicy) -> None:
        self.own_id, self.n, self.policy = own_id, n_robots, policy
        self.entries = {i: Entry() for i in range(1, n_robots + 1) if i != own_id}

    def update(self, state: AgentState) -> bool:
        """Keep the newest state per robot (by its stamp). False for our own id or an unknown robot."""
        entry = self.entries.get(state.robot_id)
        if entry is None:
            return False
        if entry.state is None or state.mission_time >= entry.state.mission_time:
            entry.state = state
        return True

    def set_alive(self, robot_id: int, alive: bool) -> None:
        entry = self.entries.get(robot_id)
        if entry is not None:
            entry.alive = alive
            entry.token_seen = entry.token_seen or alive

    def standing(self, robot_id: int, now: float) -> Standing:
        entry = self.entries[robot_id]
        if entry.state is None:
            return Standing.UNKNOWN
        age = now - entry.state.mission_time
        if not entry.alive or age > self.policy.horizon or entry.state.flags & FLAG_FAILSAFE:
            return Standing.LOST
        return Standing.FRESH if age <= self.policy.stale_after else Standing.STALE

    def view(self, now: float, formation_ids: set[int] | None = None) -> View:
        """Everything one tick needs. ``formation_ids``: the graph neighbours (others only feed S)."""
        ids, pos, vel, terms, rates, obstacles = [], [], [], [], [], []
        ages, standing = {}, {}
        for rid, entry in self.entries.items():
            st = self.standing(rid, now)
            standing[rid] = st
            if entry.state is None:
                continue
            s = entry.state
            age = max(0.0, now - s.mission_time)
            ages[rid] = age
            if st is Standing.LOST:
                if formation_ids is None or rid in formation_ids:
                    obstacles.append((s.x, s.y))
                continue
            ids.append(rid)
            pos.append((s.x + s.vx * age, s.y + s.vy * age))
            vel.append((s.vx, s.vy))
            terms.append(s.s_term)
            rates.append(s.s_rate)
        return View(ids, np.array(pos, float).reshape(-1, 2), np.array(vel, float).reshape(-1, 2),
                    np.array(terms, float), np.array(rates, float), np.array(obstacles, float).reshape(-1, 2),
                    ages, standing)


def oldest_age(view: View) -> float:
    return max(view.ages.values(), default=math.nan)
