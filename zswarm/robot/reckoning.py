"""Dead reckoning by the commands a robot was given: its pose fix carried forward through the motor lag (pure).

An agent knows exactly which body speeds it commanded and when (after the wheel limit), and the wheels follow
each command through the first-order motor lag (:mod:`zswarm.robot.motor`); the body speeds, linear in the
wheel speeds, follow it with the same time constant. So between a pose fix and now the robot moved along the
arcs (16) of those lagged speeds, and no longer along the fix's own speeds: that is what a robot whose poses
stopped arriving did -- it slowed as its agent's commands did, and it stopped once its agent held it.
Carrying the fix along its own speeds instead put it, in one measured case, 0.3 m ahead of where it was
after 0.2 s without poses, and a robot held after its pose timeout then shared its raw fix, 0.4 m behind,
where a neighbour drove through its real position (ring-16 in the sampled loop, pose gaps of 0.3 s).

Each piece between two changes of command is exact for the lag; the arc uses the piece's mean speeds (exact
for a straight line, second order in the piece's length otherwise, as the swarm model's step).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

from zswarm.robot.kinematics import arc_displacement

Command = tuple[float, float, float]  # (t, v, r): body speeds commanded from mission time t on
Motion = tuple[float, float, float, float, float]  # x, y, theta, v, r


def lag_shares(dt: float, tau: float) -> tuple[float, float]:
    """``(g, mean)`` over ``dt`` through the motor lag of time constant ``tau`` (s; 0: none) under a held command:
    the share of the gap to the command the speeds close (``1 - exp(-dt / tau)``), and the share their mean over
    ``dt`` closes (``1 - tau / dt * g``)."""
    if tau <= 0.0:
        return 1.0, 1.0
    g = 1.0 - math.exp(-dt / tau)
    return g, 1.0 - tau / dt * g


def lagged_arc(x: float, y: float, theta: float, v: float, r: float, v_c: float, r_c: float, dt: float,
               g: float, mean: float) -> Motion:
    """A robot at ``(x, y, theta)`` with body speeds ``(v, r)`` over ``dt`` under the held command ``(v_c, r_c)``
    (``g, mean``: :func:`lag_shares` of ``dt``): exact for the lag, along the arc (16) of the mean speeds (exact
    for a straight line, second order in ``dt`` otherwise). Dead reckoning and the swarm model's step both move a
    robot so."""
    v_m, r_m = v + mean * (v_c - v), r + mean * (r_c - r)
    dx, dy = arc_displacement(theta, v_m, r_m, dt)
    return x + dx, y + dy, theta + r_m * dt, v + g * (v_c - v), r + g * (r_c - r)


def reckon(fix: Motion, t0: float, commands: Sequence[Command], t1: float, tau: float) -> Motion:
    """The robot of pose and speeds ``fix`` at ``t0`` carried to ``t1`` by ``commands`` (ascending times, each
    in force until the next; none in force at ``t0``: the fix's speeds are held until the first) through
    the motor lag of time constant ``tau`` (s). ``t1 <= t0``: the fix."""
    x, y, theta, v, r = fix
    if t1 <= t0:
        return fix
    target: tuple[float, float] | None = None
    for t, vc, rc in commands:  # the command in force at t0
        if t > t0:
            break
        target = (vc, rc)
    t = t0
    pieces = [(tc, (vc, rc)) for tc, vc, rc in commands if t0 < tc < t1] + [(t1, None)]
    for until, following in pieces:
        dt = until - t
        if dt > 0.0:
            if target is None:
                dx, dy = arc_displacement(theta, v, r, dt)
                theta += r * dt
                x, y, t = x + dx, y + dy, until
            else:
                x, y, theta, v, r = lagged_arc(x, y, theta, v, r, *target, dt, *lag_shares(dt, tau))
                t = until
        if following is not None:
            target = following
    return x, y, theta, v, r


class CommandLog:
    """The commands an agent gave its robot, kept as far back as a pose fix in use may reach (``keep`` s, and
    never past the one in force then); a repeated command is not stored again (a robot held for an hour keeps
    one entry)."""

    def __init__(self, keep: float) -> None:
        self.keep = keep
        self.commands: deque[Command] = deque()

    def add(self, t: float, v: float, r: float) -> None:
        """The command given at ``t``; a second one at the same ``t`` replaces the first (the wheels were given
        the last: a tick that failed after its command was replaced by zero), an earlier ``t`` is ignored."""
        c = self.commands
        if c and t < c[-1][0]:
            return  # (a tick's time never goes back)
        if c and t == c[-1][0]:
            c.pop()
        if not (c and c[-1][1] == v and c[-1][2] == r):
            c.append((t, v, r))
        while len(c) > 1 and c[1][0] <= t - self.keep:
            c.popleft()
