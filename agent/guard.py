"""The collision guard: a speed governor every agent runs, and models the others running (pure; ``--guard``).

The law's own avoidance (the collision term of (6)) keeps robots apart when every agent sees the
others where they are. Over a slow link it sees them where they are *predicted* to be. A bound from
the robots' limits is far too blunt (a paper unicycle's wheels reach 5 m/s within ~0.1 s, so
"anywhere within v_max x age" covers the whole formation). The guard is instead a brake on closing
speed: toward each other robot (as this agent sees it), this robot may close its half of the gap
between the bodies, less a ``margin``, no faster than it can stop -- within one tick plus three motor
time constants (``horizon``). Half, because the other robot may be closing the same gap at the same
time under the same rule (measured: with the whole gap each, two robots starting 0.35 m apart could
together close it within the horizon and touch). Speed away from a robot, and turning, are never
limited by it, so a robot can always escape (:func:`blind_limit`, a separate rule off by default, slows the whole
command).

Information has an age. A robot seen through a state ``a`` seconds old may have been closing the gap for
those ``a`` seconds, unseen, and this robot's own position is as old as its pose fix: so the time within
which this robot must be able to have stopped, toward a robot seen ``a_j`` old from a pose ``a_i`` old, is
``horizon + a_j + a_i`` (measured: ring-32 on a saturated machine, states used 60-90 ms old on average
and up to 0.34 s, robots ran into each other while the guard assumed fresh data). An overloaded machine or
a slow link then makes robots slow down near each other instead of colliding; fresh data (a tick's age,
~20 ms) costs ~25 % of the speed allowed at a given gap, only where the gap is already small.

A guard only one agent knows of would make its robot do what the others' predictions do not
expect; so the swarm model of ``--compensation predict`` (:mod:`zswarm.agent.swarm_model`) applies
the same governor to every robot it runs, and a guarded swarm stays predictable.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class GuardSettings:
    margin: float = 0.03  # m kept between the bodies
    # m a robot may cover on what it knows (``blind_limit``): its speed at most blind / (horizon + the age of its
    # graph neighbours' states and its own pose, the largest over the last ``blind_window`` s); 0 (the default):
    # no such limit -- a cap by each robot's own age pulls a swarm apart whose robots' ages differ (blind_limit)
    blind: float = 0.0
    blind_window: float = 1.0  # s

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin) and self.margin >= 0.0):
            raise ValueError(f"guard margin must be a finite number >= 0 m, got {self.margin!r}")
        if not (math.isfinite(self.blind) and self.blind >= 0.0):
            raise ValueError(f"guard blind distance must be a finite number >= 0 m, got {self.blind!r}")
        if not (math.isfinite(self.blind_window) and self.blind_window >= 0.0):
            raise ValueError(f"guard blind window must be a finite number >= 0 s, got {self.blind_window!r}")


def guard_horizon(rate: float, motor_time_constant: float) -> float:
    """The time before a robot can have stopped: its next command, then ~3 motor time constants (95 %)."""
    return 1.0 / rate + 3.0 * motor_time_constant


Other = tuple[float, float] | tuple[float, float, float]  # a robot to keep clear of: x, y (m)[, age (s)]


def govern(v: float, x: float, y: float, theta: float, others: Sequence[Other], contact: float, horizon: float,
           margin: float, own_age: float = 0.0) -> float:
    """The speed ``v`` limited so that its half of no gap to ``others`` closes faster than it can be stopped
    (module docstring). ``contact``: the centre distance at which two bodies touch. Each other is ``(x, y)``
    or ``(x, y, age)``: the age (s) of what this robot knows of it, which, with ``own_age`` (of this robot's
    own position), lengthens the time within which this robot must be able to have stopped."""
    if v == 0.0 or not others:
        return v
    c, s = math.cos(theta), math.sin(theta)
    limit = abs(v)
    sign = math.copysign(1.0, v)
    base = horizon + max(own_age, 0.0)
    for other in others:
        dx, dy = other[0] - x, other[1] - y
        dist = math.hypot(dx, dy)
        closing = sign * (c * dx + s * dy) / max(dist, 1e-9)  # per unit |v|
        if closing > 0.0:
            gap = max(dist - contact - margin, 0.0)
            within = base + max(other[2], 0.0) if len(other) > 2 else base
            limit = min(limit, 0.5 * gap / within / closing)
    return math.copysign(limit, v)


def blind_limit(v: float, r: float, age: float, horizon: float, blind: float) -> float:
    """The factor (<= 1) to scale the law's command ``(v, r)`` by so that a robot covers at most ``blind`` metres
    in the time its information is old (``age``: its graph neighbours' states and its own pose) plus the time it
    takes to stop (``horizon``); ``blind`` 0: 1.

    The formation law turns stale positions into commands as if they were current; at its gains (the speed
    scales with S, which grows with the swarm) a swarm fed data 60-90 ms old on average, up to 0.34 s, diverged
    within 3 s, its robots reaching the wheel limit (measured: ring-32 on a saturated 2-core machine; converged
    runs of the same swarm peak at 1.45 m/s with their states 25-40 ms old). Slowing down as the data ages lowers
    the loop's gain where its delay margin shrinks. The age is the largest of the last ``blind_window`` (a
    link that delivers late now and then is judged by its late deliveries, and the limit does not flicker).

    Both v and r are scaled: the robot slows down along the arc the law asked for (curvature r / v kept).
    Scaling v alone turns it more sharply than asked: paper-unicycle starts faster than the limit, and its
    robots 3 and 4 then came from 0.36 to 0.21 m apart (contact at 0.2 m) where the law keeps them 0.36 m.
    On fresh data (a tick's age and the pose's, ~25 ms, with the 80 ms horizon) the limit at 0.4 m is 0.4 / 0.105 =
    3.8 m/s: above circle-8's and ring-32's peaks (3.2, 2.4 m/s), below paper-unicycle's first second (its
    wheels reach 5 m/s); at 0.3 s it is 1 m/s.

    Off by default (``GuardSettings.blind`` 0). Each robot's cap follows its own information's age, and on a
    saturated machine those differ from robot to robot (some agents get their poses later than others). Capped
    robots drive at their caps whatever the formation terms ask, so robots with different ages move at different
    speeds along u_d; the shape grows, S with it, the law asks for more, and every robot stays at its cap: a
    runaway. Measured: ring-32 launched on a saturated 2-core machine grew from 0.21 to 0.32 m in one second of
    driving, its robots at 1.2-1.6 m/s, their caps, where the law (by the true S) asked 2-2.9 m/s; in the sampled
    loop (states 0.1 s late, each robot's poses 0.06-0.18 s) it came apart under the cap and converged without it
    (``tests/agent/test_core.py``). Judging the cap on the swarm's nominal speed |u_d| S instead of the robot's
    own did not help (from the scenario's start it came apart too). What an old link needs is covered elsewhere:
    :func:`govern` counts the ages toward every robot in view, and a swarm whose links are too slow, or whose
    poses are late, holds as one (:mod:`zswarm.agent.holds`). Launched, ring-32 with the cap and without, one after
    the other with the host at half speed (``experiments/results/bench-swarm-32x5-capped.json``,
    ``bench-swarm-32x5.json``, ``bench-swarm-32x5-b.json``): no contacts either way, the shape error over the last
    10 s 0.19-0.35 m with it and 0.03-0.21 m without (0.25 m at the start); the sets overlap at their edges, and an
    overloaded swarm mostly holds still (``docs/experiments.md``)."""
    if not blind or v == 0.0:
        return 1.0
    top = blind / (horizon + max(age, 0.0))
    return 1.0 if abs(v) <= top else top / abs(v)


class RecentMax:
    """The largest value added over the last ``window`` seconds (a monotonic queue: O(1) amortised)."""

    def __init__(self, window: float) -> None:
        self.window = window
        self._queue: deque[tuple[float, float]] = deque()  # (t, value), values decreasing: the front is the max

    def add(self, t: float, value: float) -> float:
        """Add ``value`` at time ``t``; the largest since ``t - window``."""
        queue = self._queue
        while queue and queue[-1][1] <= value:
            queue.pop()
        queue.append((t, value))
        while queue[0][0] < t - self.window:
            queue.popleft()
        return queue[0][1]


def others_in_view(ids: list[int], positions: list[list[float]], velocities: list[list[float]],
                   ages: dict[int, float], obstacles: list[list[float]], obstacle_ages: list[float],
                   stopped_within: float, carry: bool) -> list[Other]:
    """The robots to keep clear of, with the age of what is known of each: those in view (``carry``: moved along
    their shared velocity over their age, for a law fed the messages as received) and the lost ones' last
    positions, whose age counts up to ``stopped_within`` -- the time within which a robot's wheels have stopped
    once its commands stopped (its watchdog, then the lag); an agent still driving it blind slows it by this
    same rule."""
    if carry:
        out: list[Other] = [(ox + vx * max(ages[rid], 0.0), oy + vy * max(ages[rid], 0.0), ages[rid])
                            for rid, (ox, oy), (vx, vy) in zip(ids, positions, velocities, strict=True)]
    else:
        out = [(ox, oy, ages[rid]) for rid, (ox, oy) in zip(ids, positions, strict=True)]
    out += [(ox, oy, min(a, stopped_within)) for (ox, oy), a in zip(obstacles, obstacle_ages, strict=True)]
    return out
