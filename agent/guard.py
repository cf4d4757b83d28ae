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
limited, so a robot can always escape.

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
from dataclasses import dataclass


@dataclass(frozen=True)
class GuardSettings:
    margin: float = 0.03  # m kept between the bodies

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin) and self.margin >= 0.0):
            raise ValueError(f"guard margin must be a finite number >= 0 m, got {self.margin!r}")


def guard_horizon(rate: float, motor_time_constant: float) -> float:
    """The time before a robot can have stopped: its next command, then ~3 motor time constants (95 %)."""
    return 1.0 / rate + 3.0 * motor_time_constant


Other = tuple[float, float] | tuple[float, float, float]  # a robot to keep clear of: x, y (m)[, age (s)]


def govern(v: float, x: float, y: float, theta: float, others: list[Other], contact: float, horizon: float,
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
