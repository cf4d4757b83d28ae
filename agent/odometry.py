"""Wheel odometry: the robot's own motion from its axes' encoder estimates, to carry a delayed pose fix forward (pure).

A robot localised from outside (the world's poses here, motion capture on a real one) gets its fix late
when the link is slow, but its own wheels report their speeds on its local CAN bus at 100 Hz with no
such delay. :class:`Odometry` keeps the recent body speeds (v, r) those estimates give through (14), and
:meth:`Odometry.advance` carries a pose from its stamp to now along them, piecewise constant between
samples, each step exact along its arc (16): the dead-reckoned track's motion between the two instants,
turned into the pose's frame (the same as integrating from the pose, since (16) commutes with rotation).
This is ``--compensation predict``'s own-pose predictor.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

from zswarm.robot.drive import DriveConfig, body_from_motors
from zswarm.robot.kinematics import arc_displacement

KEEP = 2.0  # s of samples kept: longer than any pose age the agent accepts


class Odometry:
    def __init__(self, drive: DriveConfig) -> None:
        self.drive = drive
        self._right: float | None = None
        self._left: float | None = None
        self.t: deque[float] = deque()
        self.vr: deque[tuple[float, float]] = deque()
        # the dead-reckoned track in the odometry's own frame at each sample (x, y, theta): a pose is carried
        # from t0 to t1 by the track's motion between them, turned into the pose's frame, in O(log n)
        self.track: deque[tuple[float, float, float]] = deque()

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
        if self.t:
            (v, r), (x, y, th) = self.vr[-1], self.track[-1]
            dx, dy = arc_displacement(th, v, r, t - self.t[-1])
            self.track.append((x + dx, y + dy, th + r * (t - self.t[-1])))
        else:
            self.track.append((0.0, 0.0, 0.0))
        self.t.append(t)
        self.vr.append(body_from_motors(self._right, self._left, self.drive))
        while self.t and self.t[0] < t - KEEP:
            self.t.popleft()
            self.vr.popleft()
            self.track.popleft()

    def clear(self) -> None:
        """Forget every sample (the odometry starts again from the next two)."""
        self._right = self._left = None
        self.t.clear()
        self.vr.clear()
        self.track.clear()

    def covers(self, t0: float) -> bool:
        """Whether the samples reach back to ``t0`` (else the pose cannot be carried by them)."""
        return bool(self.t) and self.t[0] <= t0

    def _at(self, t: float) -> tuple[float, float, float, float, float]:
        """The track at ``t`` (x, y, theta) and the speeds (v, r) then: the last sample's, held along its arc."""
        k = max(bisect.bisect_right(self.t, t) - 1, 0)
        (x, y, th), (v, r) = self.track[k], self.vr[k]
        dt = t - self.t[k]
        dx, dy = arc_displacement(th, v, r, dt)
        return x + dx, y + dy, th + r * dt, v, r

    def advance(self, x: float, y: float, theta: float, t0: float,
                t1: float) -> tuple[float, float, float, float, float]:
        """The pose at ``t0`` carried to ``t1`` along the measured (v, r); returns (x, y, theta, v, r) at ``t1``."""
        x0, y0, th0, _, _ = self._at(t0)
        x1, y1, th1, v, r = self._at(t1)
        turn = theta - th0  # from the odometry's frame into the pose's
        c, s = math.cos(turn), math.sin(turn)
        dx, dy = x1 - x0, y1 - y0
        return x + c * dx - s * dy, y + s * dx + c * dy, theta + th1 - th0, v, r
