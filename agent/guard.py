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


def govern(v: float, x: float, y: float, theta: float, others: list[tuple[float, float]], contact: float,
           horizon: float, margin: float) -> float:
    """The speed ``v`` limited so that its half of no gap to ``others`` closes faster than it can be stopped
    (module docstring). ``contact``: the centre distance at which two bodies touch."""
    if v == 0.0 or not others:
        return v
    c, s = math.cos(theta), math.sin(theta)
    limit = abs(v)
    for ox, oy in others:
        dx, dy = ox - x, oy - y
        dist = math.hypot(dx, dy)
        closing = math.copysign(1.0, v) * (c * dx + s * dy) / max(dist, 1e-9)  # per unit |v|
        if closing > 0.0:
            gap = max(dist - contact - margin, 0.0)
            limit = min(limit, 0.5 * gap / horizon / closing)
    return math.copysign(limit, v)
