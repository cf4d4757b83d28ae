"""Where this agent's own robot is at a tick: its last pose fix carried forward (pure).

By the wheels' odometry while ``predict`` runs it (:mod:`zswarm.agent.odometry`, the encoder estimates on the
robot's own bus), otherwise by the commands the agent gave since the fix, through the motor lag
(:mod:`zswarm.robot.reckoning`); ``none`` takes the fix as it is for the law. Either way the estimate of one
tick carries on at the next while the fix is the same, so a fix older than the commands kept (a robot held for
seconds without poses) still ends where the robot stopped.
"""

from __future__ import annotations

import math

from zswarm.agent.odometry import Odometry
from zswarm.protocol.messages import RobotPose
from zswarm.robot.reckoning import CommandLog, Motion, reckon

COMMANDS_KEPT = 2.0  # s of the commands given kept, to carry a pose fix by them
Estimate = tuple[tuple[float, float], float, tuple[float, float]]  # (x, y), theta, (vx, vy)


class OwnPose:
    """The own robot's estimated pose at a tick (module docstring); ``vr``: its (v, r) by the last estimate."""

    def __init__(self, odometry: Odometry | None, raw: bool, tau: float) -> None:
        self.odometry, self.raw, self.tau = odometry, raw, tau  # raw: the law takes the fix as it is (``none``)
        self.commands = CommandLog(COMMANDS_KEPT)  # the body speeds given the wheels (after their limit)
        self._last: tuple[float, float, Motion] | None = None  # (fix stamp, t, the fix carried to t)
        self.vr = (0.0, 0.0)

    def commanded(self, t: float, v: float, r: float) -> None:
        """The wheels were given the body speeds ``(v, r)`` at mission time ``t`` (the last word at one ``t``)."""
        self.commands.add(t, v, r)

    def for_law(self, p: RobotPose, now: float) -> Estimate:
        """Where the law takes the robot to be at ``now``: by odometry if it covers the fix, the fix itself with
        ``raw``, otherwise :meth:`carried`."""
        if self.odometry is not None and self.odometry.covers(p.stamp) and now > p.stamp:
            x, y, theta, v, r = self.odometry.advance(p.x, p.y, p.theta, p.stamp, now)  # the fix carried forward
            self._last = (p.stamp, now, (x, y, theta, v, r))  # (the commands carry on from here if it stops)
            self.vr = (v, r)
            return (x, y), theta, (v * math.cos(theta), v * math.sin(theta))
        if self.raw:
            self.vr = (p.v, p.r)
            return (p.x, p.y), p.theta, (p.v * math.cos(p.theta), p.v * math.sin(p.theta))
        return self.carried(p, now)

    def best(self, p: RobotPose, now: float) -> Estimate:
        """The best estimate whatever the law takes: odometry if it covers the fix, else :meth:`carried`."""
        if self.odometry is not None and self.odometry.covers(p.stamp) and now > p.stamp:
            return self.for_law(p, now)
        return self.carried(p, now)

    def carried(self, p: RobotPose, now: float) -> Estimate:
        """The fix carried to ``now`` by the commands given since (incremental from the last estimate while the
        fix is the same; floats: it runs every tick)."""
        last = self._last
        if last is not None and last[0] == p.stamp and last[1] <= now:
            start, t0 = last[2], last[1]
        else:
            start, t0 = (p.x, p.y, p.theta, p.v, p.r), p.stamp
        x, y, theta, v, r = m = reckon(start, t0, self.commands.commands, now, self.tau)
        if now > p.stamp:
            self._last = (p.stamp, now, m)
        self.vr = (v, r)
        return (x, y), theta, (v * math.cos(theta), v * math.sin(theta))
