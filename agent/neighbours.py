"""What an agent knows about the others: their latest shared states, ages and liveness (pure).

Policy for a neighbour's state of age ``a`` (mission time now minus the state's own stamp):

- ``a <= stale_after`` (default 0.1 s): **fresh**, used as received, its position predicted forward by
  its own shared velocity over ``a`` and its |O_j|^2 by its shared rate d|O_j|^2/dt (this compensates the
  network delay, and the lower rate at which robots that are not graph neighbours share, see
  :class:`~zswarm.agent.core.AgentSettings` ``share_rate``);
- ``stale_after < a <= horizon`` (default 0.5 s): **stale**, still used, predicted forward the same way;
- ``a > horizon``, its liveliness token disappeared, or it says it is in fail-safe: **lost** -- left
  out of the formation terms and of S, but its last known position stays an obstacle (the collision term of (6), see
  :func:`zswarm.agent.law.potential.obstacle_gradient`): its robot is still a body in the world;
- never heard: **unknown**, neither used nor avoided (nothing is known of it).

A lost neighbour rejoins as soon as a fresh state arrives while its token is present.

A state is kept only if it is newer than the one held (by its stamp: an equal stamp is a duplicate)
and, given :class:`~zswarm.agent.plausibility.Limits`, plausible after it; each sender's smallest
observed age is kept for diagnostics (negative: its clock runs ahead of ours).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from zswarm.agent.law.control import wrap
from zswarm.agent.plausibility import Limits
from zswarm.protocol.messages import FLAG_FAILSAFE, HOLDS_SWARM, AgentState
from zswarm.robot.kinematics import arc_displacement


class LatencyFloor:
    """A link's latency: each message's age at the first tick that held it, over the last ``window`` seconds
    of arrivals. ``value``, the floor, is their minimum (a windowed minimum, so one early message that came
    fast -- before an impairment or a route change -- does not pin it for the whole run): what the link
    always costs, which timeouts are counted beyond. ``typical`` is their mean: how old what the link
    delivers usually is, jitter included (a jittered link's minimum is far below it); with the mean gap
    between new messages (which loss lengthens) it gives ``staleness``, which decides whether the link is
    too slow to drive on. While the link is silent nothing arrives and both stay where
    they were, so a timeout counted beyond the floor still fires."""

    def __init__(self, window: float = 2.0) -> None:
        self.window = window
        self._queue: deque[tuple[float, float]] = deque()  # (t, age), ages increasing: the front is the minimum
        self._all: deque[tuple[float, float]] = deque()  # every (t, age) in the window, for the mean
        self._sum = 0.0
        self.value = math.inf
        self.typical = math.inf
        self.gap = 0.0

    def add(self, t: float, age: float) -> None:
        queue = self._queue
        while queue and queue[-1][1] >= age:
            queue.pop()
        queue.append((t, age))
        while queue[0][0] < t - self.window:
            queue.popleft()
        self.value = queue[0][1]
        every = self._all
        every.append((t, age))
        self._sum += age
        while every[0][0] < t - self.window:
            self._sum -= every.popleft()[1]
        self.typical = self._sum / len(every)
        if len(every) > 1:  # the mean time between new messages: each serves that long, on average
            self.gap = (every[-1][0] - every[0][0]) / (len(every) - 1)

    @property
    def staleness(self) -> float:
        """How old, on average, what the link delivers is when used: its typical age plus half the mean gap
        between new messages (loss lengthens the gaps; jitter raises the typical age)."""
        return self.typical + 0.5 * self.gap


class Standing(Enum):
    FRESH = "fresh"
    STALE = "stale"
    LOST = "lost"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class NeighbourPolicy:
    stale_after: float = 0.1  # s
    horizon: float = 0.5  # s
    predict: bool = True  # states forward over their age (False: used as received; --compensation none)
    arcs: bool = False  # along the sender's arc (its turn rate from its successive states), not a straight line
    adaptive: bool = False  # horizon and stale_after counted beyond each sender's latency floor (LatencyFloor)


@dataclass
class Entry:
    state: AgentState | None = None
    alive: bool = True  # until a liveliness DELETE says otherwise
    token_seen: bool = False
    min_age: float = math.inf  # smallest age observed (s), ever (diagnostics: negative, its clock runs ahead)
    floor: LatencyFloor = field(default_factory=LatencyFloor)  # the link's latency, recently
    floor_stamp: float = -math.inf  # the stamp of the last state the floor took
    turn: float = 0.0  # rad/s, from the last two states' headings (policy.arcs)


@dataclass
class View:
    """The others as one tick sees them (arrays over the robots used)."""

    ids: list[int]  # 1-based robot ids in formation use (fresh or stale)
    positions: np.ndarray  # (M, 2), predicted to now
    velocities: np.ndarray  # (M, 2)
    s_terms: np.ndarray  # (M,)
    s_rates: np.ndarray  # (M,)
    obstacles: np.ndarray  # (K, 2) last known positions of lost robots
    ages: dict[int, float] = field(default_factory=dict)  # every robot ever heard: age in s (negative: ahead)
    min_ages: dict[int, float] = field(default_factory=dict)  # every robot ever heard: smallest age seen
    standing: dict[int, Standing] = field(default_factory=dict)
    obstacle_ages: list[float] = field(default_factory=list)  # (K,) s: how old each obstacle's position is


class NeighbourTable:
    def __init__(self, own_id: int, n_robots: int, policy: NeighbourPolicy, limits: Limits | None = None,
                 floored: frozenset[int] | None = None) -> None:
        """``floored``: the robots whose :class:`LatencyFloor` is kept (None: every robot; adaptive timeouts
        judge every robot beyond its floor, so they always keep all)."""
        self.own_id, self.n, self.policy, self.limits = own_id, n_robots, policy, limits
        self.entries = {i: Entry() for i in range(1, n_robots + 1) if i != own_id}
        self.floored = None if policy.adaptive else floored
        # robots whose newest state holds the swarm (SLOW_LINKS or LATE_POSES): its stamp and that flag
        self.holding: dict[int, tuple[float, int]] = {}

    def update(self, state: AgentState, now: float | None = None) -> str | None:
        """Keep the newest plausible state per robot; why it was refused (None: kept, or older than the held one).

        ``now`` (mission time) lets a state stamped in the future be refused; None trusts the stamp.
        """
        entry = self.entries.get(state.robot_id)
        if entry is None:
            return f"robot {state.robot_id} is not a neighbour of robot {self.own_id} in the scenario"
        held = entry.state
        if held is not None and state.mission_time <= held.mission_time:
            return None  # older or a duplicate: the newer one stays
        if self.limits is not None:
            reason = self.limits.check_state(state, held, now)
            if reason is not None:
                return f"robot {state.robot_id}'s state: {reason}"
        if held is not None and self.policy.arcs:
            dt = state.mission_time - held.mission_time
            if 0.0 < dt <= self.policy.horizon:
                entry.turn = wrap(state.theta - held.theta) / dt
        entry.state = state
        if state.flags & HOLDS_SWARM:
            self.holding[state.robot_id] = (state.mission_time, state.flags & HOLDS_SWARM)
        elif self.holding:
            self.holding.pop(state.robot_id, None)
        return None

    def set_alive(self, robot_id: int, alive: bool) -> None:
        entry = self.entries.get(robot_id)
        if entry is not None:
            entry.alive = alive
            entry.token_seen = entry.token_seen or alive

    def standing(self, robot_id: int, now: float) -> Standing:
        entry = self.entries[robot_id]
        if entry.state is None:
            return Standing.UNKNOWN
        return _standing(entry, entry.state, now - entry.state.mission_time, self.policy)

    def view(self, now: float) -> View:
        """Everything one tick needs: every robot heard, to avoid (the tick takes the graph neighbours among them
        for the formation terms); the lost ones, graph neighbours or not, as obstacles.

        One pass over the table in plain floats (it runs every tick over every robot of the swarm)."""
        ids: list[int] = []
        pos: list[tuple[float, float]] = []
        vel: list[tuple[float, float]] = []
        obstacles: list[tuple[float, float]] = []
        obstacle_ages: list[float] = []
        terms: list[float] = []
        rates: list[float] = []
        ages: dict[int, float] = {}
        min_ages: dict[int, float] = {}
        standing: dict[int, Standing] = {}
        policy = self.policy
        adaptive, horizon, stale_after = policy.adaptive, policy.horizon, policy.stale_after
        predict, arcs, floored = policy.predict, policy.arcs, self.floored
        fresh, stale, lost, unknown = Standing.FRESH, Standing.STALE, Standing.LOST, Standing.UNKNOWN
        for rid, entry in self.entries.items():
            s = entry.state
            if s is None:
                standing[rid] = unknown
                continue
            stamp = s.mission_time
            raw = now - stamp
            floor = entry.floor
            if stamp != entry.floor_stamp:  # a state new since the last tick: its age at its first tick, its
                entry.floor_stamp = stamp  # smallest (a held state only ages)
                if raw < entry.min_age:
                    entry.min_age = raw
                if floored is None or rid in floored:
                    floor.add(now, raw)
            ages[rid], min_ages[rid] = raw, entry.min_age
            # the standing (_standing, inlined: this loop runs every tick over every robot of the swarm)
            judged = raw - max(floor.value, 0.0) if adaptive and floor.value != math.inf else raw
            if not entry.alive or judged > horizon or s.flags & FLAG_FAILSAFE:
                standing[rid] = lost  # an obstacle, graph neighbour or not: a robot held still or gone is still
                obstacles.append((s.x, s.y))  # there (only graph neighbours' obstacles once: a held robot
                obstacle_ages.append(raw)  # off the graph vanished from the law and the guard, and was run into)
                continue
            standing[rid] = fresh if judged <= stale_after else stale
            age = raw if raw > 0.0 and predict else 0.0  # (a stamp ahead is not predicted backwards)
            ids.append(rid)
            if arcs and entry.turn and age:
                p, v = _along_arc(s, entry.turn, age)
                pos.append(p)
                vel.append(v)
            else:
                vx, vy = s.vx, s.vy
                pos.append((s.x + vx * age, s.y + vy * age))
                vel.append((vx, vy))
            term = s.s_term + s.s_rate * age
            terms.append(term if term > 0.0 else 0.0)
            rates.append(s.s_rate)
        m = len(ids)
        return View(ids, np.array(pos, float).reshape(m, 2), np.array(vel, float).reshape(m, 2),
                    np.array(terms, float), np.array(rates, float),
                    np.array(obstacles, float).reshape(len(obstacles), 2),
                    ages=ages, min_ages=min_ages, standing=standing, obstacle_ages=obstacle_ages)


def _standing(entry: Entry, state: AgentState, age: float, policy: NeighbourPolicy) -> Standing:
    """The standing of a robot heard, from its held state's age (module policy above); ``adaptive``: the
    ages counted beyond the sender's latency floor (:class:`LatencyFloor`), the latency its link always has.
    (:meth:`NeighbourTable.view` has the same rule inlined.)"""
    if policy.adaptive and entry.floor.value != math.inf:  # (the same test as the inlined one in the view)
        age -= max(entry.floor.value, 0.0)
    if not entry.alive or age > policy.horizon or state.flags & FLAG_FAILSAFE:
        return Standing.LOST
    return Standing.FRESH if age <= policy.stale_after else Standing.STALE


def _along_arc(s: AgentState, turn: float, age: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """A neighbour's position and velocity ``age`` after its state, along the arc of its speed and turn rate."""
    speed, heading = math.hypot(s.vx, s.vy), math.atan2(s.vy, s.vx)
    dx, dy = arc_displacement(heading, speed, turn, age)
    h = heading + turn * age
    return (s.x + dx, s.y + dy), (speed * math.cos(h), speed * math.sin(h))
