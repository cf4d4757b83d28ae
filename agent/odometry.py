"""Wheel odometry: the robot's own motion from its axes' encoder estimates, to carry a delayed pose fix forward (pure).

A robot localised from outside (the world's poses here, motion capture on a real one) gets its fix late
when the link is slow, but its own wheels report their speeds on its local CAN bus at 100 Hz with no
such delay. :class:`Odometry` keeps the recent body speeds (v, r) those estimates give through (14), and
:meth:`Odometry.advance` integrates a pose from its stamp to now along them, piecewise constant between
samples, each step exact along its arc (16). This is ``--compensation predict``'s own-pose predictor.
"""

from __future__ import annotations

import bisect
from collections import deque

from zswarm.agent.law.drive import DriveConfig, body_from_motors
from zswarm.agent.law.kinematics import arc_displacement

KEEP = 2.0  # s of samples kept: longer than any pose age the agent accepts


class Odometry:
    def __init__(self, drive: DriveConfig) -> None:
        self.drive = drive
        self._right: float | None = None
        self._left: float | None = None
        self.t: deque[float] = deque()
        self.vr: deque[tuple[float, float]] = deque()

    def on_encoder(self, node_id: int, t: float, motor_rev_s: float) -> None:
        """An axis's speed estimate at mission time ``t``; a sample once both axes have reported."""
        if node_id == self.drive.right.node_id:
            self._right = motor_rev_s
        elif node_id == self.drive.left.node_id:
            self._left = motor_rev_s
        else:
            return
        if self._right is None or self._left is None or (self.t and t < self.t[-1]):
            return
        self.t.append(t)
        self.vr.append(body_from_motors(self._right, self._left, self.drive))
        while self.t and self.t[0] < t - KEEP:
            self.t.popleft()
            self.vr.popleft()

    def covers(self, t0: float) -> bool:
        """Whether the samples reach back to ``t0`` (else the pose cannot be carried by them)."""
        return bool(self.t) and self.t[0] <= t0

    def advance(self, x: float, y: float, theta: float, t0: float,
                t1: float) -> tuple[float, float, float, float, float]:
        """The pose at ``t0`` carried to ``t1`` along the measured (v, r); returns (x, y, theta, v, r) at ``t1``."""
        times = self.t
        k = max(bisect.bisect_right(times, t0) - 1, 0)
        t = t0
        v, r = self.vr[k]
        while t < t1:
            end = times[k + 1] if k + 1 < len(times) else t1
            end = min(max(end, t), t1)
            v, r = self.vr[k]
            dx, dy = arc_displacement(theta, v, r, end - t)
            x, y, theta = x + dx, y + dy, theta + r * (end - t)
            t = end
            k += 1
            if k >= len(times):
                k = len(times) - 1
                if t < t1:  # past the last sample: its speeds hold to t1
                    dx, dy = arc_displacement(theta, v, r, t1 - t)
                    x, y, theta = x + dx, y + dy, theta + r * (t1 - t)
                    t = t1
        return x, y, theta, v, r
