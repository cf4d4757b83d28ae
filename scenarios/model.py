"""Typed scenario: robot, formation with its eta schedule, gains, u_d(t), initial state, duration."""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from zswarm.agent.law.closed_loop import MissionFunctions
from zswarm.agent.law.conditions import ConditionReport, check_conditions
from zswarm.agent.law.control import Gains
from zswarm.agent.law.formation import Formation
from zswarm.robot.drive import AxisConfig, DriveConfig
from zswarm.robot.kinematics import WheelGeometry

MODELS = ("unicycle", "point_mass")
RIGHT_AXIS = AxisConfig(node_id=0, direction=1)
LEFT_AXIS = AxisConfig(node_id=1, direction=-1)  # the left motor is mounted mirrored
U_D_KINDS = ("constant", "circular")


@dataclass(frozen=True)
class RobotSpec:
    """The physical robot (the presets' one: ``docs/control-law.md``)."""

    body_radius: float = 0.1  # m
    mass: float = 1.0  # kg
    wheel_radius: float = 0.05  # R, m
    half_axle: float = 0.1  # b, m
    wheel_speed_limit: float = 100.0  # rad/s at the wheel
    motor_time_constant: float = 0.02  # s, first-order lag of the wheel speed
    watchdog_timeout: float = 0.2  # s, axis watchdog
    wheel_accel_limit: float = 1.0e4  # rad/s^2 at the wheel (above the lag's own 100/0.02 = 5000)
    right_axis: AxisConfig = RIGHT_AXIS
    left_axis: AxisConfig = LEFT_AXIS

    @cached_property
    def drive(self) -> DriveConfig:
        """The drive the fields describe (made once: the agent's tick and the world's bodies ask for it every
        step; the spec is frozen, so it never changes)."""
        return DriveConfig(self.geometry, self.wheel_speed_limit, self.right_axis, self.left_axis)

    @cached_property
    def geometry(self) -> WheelGeometry:
        return WheelGeometry(self.wheel_radius, self.half_axle)

    @property
    def top_speed(self) -> float:
        """Linear speed with both wheels at the limit, R * omega_max (m/s)."""
        return self.wheel_radius * self.wheel_speed_limit


@dataclass(frozen=True)
class DesiredVelocity:
    """u_d(t): ``constant`` (value) or ``circular``: amplitude * (sin(w t + phase), cos(w t + phase))."""

    kind: str
    value: tuple[float, float] = (0.0, 0.0)
    amplitude: float = 1.0
    frequency: float = 0.5  # rad/s
    phase: float = 0.0  # rad

    def at(self, t: float) -> np.ndarray:
        if self.kind == "constant":
            return np.array(self.value, dtype=float)
        a = self.frequency * t + self.phase
        return self.amplitude * np.array([np.sin(a), np.cos(a)])

    def rate(self, t: float) -> np.ndarray:
        if self.kind == "constant":
            return np.zeros(2)
        a = self.frequency * t + self.phase
        return self.amplitude * self.frequency * np.array([np.cos(a), -np.sin(a)])

    def pair(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """u_d(t) and its rate as floats (what one agent's tick needs: no arrays)."""
        if self.kind == "constant":
            return (float(self.value[0]), float(self.value[1])), (0.0, 0.0)
        a = self.frequency * t + self.phase
        s, c = math.sin(a), math.cos(a)
        w = self.amplitude * self.frequency
        return (self.amplitude * s, self.amplitude * c), (w * c, -w * s)


class EtaClock:
    """(eta(t), eta_dot(t)) of :meth:`EtaSchedule.eta_at` in plain floats: each segment's start value is
    computed once, so a call is a bisection and one ``exp`` per component (~1 us instead of ~9 us); the
    values agree with :meth:`EtaSchedule.eta_at` to rounding."""

    def __init__(self, schedule: EtaSchedule, eta0: np.ndarray, gamma: np.ndarray) -> None:
        start = [float(e) for e in np.asarray(eta0, dtype=float).reshape(-1)]
        g = np.broadcast_to(np.asarray(gamma, dtype=float).reshape(-1), (len(start),))
        self._gamma = [float(x) for x in g]
        self._times = [float(t) for t in schedule.times]
        self._targets_at = [tuple(float(e) for e in row) for row in schedule.eta_f]
        self._starts = [0.0, *schedule.switch_times(math.inf)]
        self._segments: list[tuple[tuple[float, ...], tuple[float, ...]]] = []  # (eta at start, target)
        eta = start
        for k, t0 in enumerate(self._starts):
            target = tuple(float(e) for e in schedule.at(t0))
            self._segments.append((tuple(eta), target))
            if k + 1 < len(self._starts):
                dt = self._starts[k + 1] - t0
                eta = [tt + (e - tt) * math.exp(-gg * dt) for e, tt, gg in zip(eta, target, self._gamma, strict=True)]

    def eta(self, t: float) -> tuple[float, ...]:
        """eta(t) alone (what a plausibility check compares a neighbour's shared eta with)."""
        if t < 0.0:
            t = 0.0
        k = bisect.bisect_left(self._starts, t) - 1  # the segment t ends: switches strictly before t
        if k < 0:
            k = 0
        eta0, target = self._segments[k]
        dt = t - self._starts[k]
        return tuple([tt + (e - tt) * math.exp(-g * dt) for e, tt, g in zip(eta0, target, self._gamma, strict=True)])

    def __call__(self, t: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        t = max(t, 0.0)
        eta = self.eta(t)
        now_target = self._targets_at[max(bisect.bisect_right(self._times, t) - 1, 0)]
        rate = tuple(-g * (e - tt) for e, tt, g in zip(eta, now_target, self._gamma, strict=True))
        return eta, rate


@dataclass(frozen=True, eq=False)
class EtaSchedule:
    """eta_f(t), piecewise constant: ``eta_f[k]`` holds from ``times[k]`` on (times[0] == 0)."""

    times: np.ndarray  # (K,)
    eta_f: np.ndarray  # (K, m)

    def at(self, t: float) -> np.ndarray:
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        return self.eta_f[max(k, 0)].copy()

    def switch_times(self, duration: float) -> list[float]:
        return [float(t) for t in self.times[1:] if t < duration]

    def eta_at(self, eta0: np.ndarray, gamma: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(eta(t), eta_dot(t)): the exact solution of eta_dot = -Gamma (eta - eta_f(t)) from eta(0) = eta0.

        Every agent evaluates it on the shared mission clock, so all agree on eta without sharing it.
        """
        eta = np.asarray(eta0, dtype=float).copy()
        t = max(t, 0.0)
        bounds = [0.0, *[s for s in self.switch_times(math.inf) if s < t], t]
        for t0, t1 in itertools.pairwise(bounds):
            target = self.at(t0)
            eta = target + (eta - target) * np.exp(-gamma * (t1 - t0))
        return eta, -gamma * (eta - self.at(t))

    def clock(self, eta0: np.ndarray, gamma: np.ndarray) -> EtaClock:
        """:meth:`eta_at` precomputed per segment, for the many calls of an agent's tick and checks."""
        return EtaClock(self, eta0, gamma)

    def eta_path(self, eta0: np.ndarray, gamma: np.ndarray, duration: float, samples: int = 400) -> np.ndarray:
        """Every eta the exact solution of eta_dot = -Gamma (eta - eta_f(t)) visits on [0, duration]."""
        out = [np.asarray(eta0, dtype=float)]
        bounds = [0.0, *self.switch_times(duration), duration]
        eta = np.asarray(eta0, dtype=float)
        for t0, t1 in itertools.pairwise(bounds):
            target = self.at(t0)
            tau = np.linspace(0.0, t1 - t0, samples)[:, None]
            seg = target + (eta - target) * np.exp(-gamma * tau)
            out.extend(seg)
            eta = seg[-1]
            out.append(target)  # where it is heading: check the limit too
        return np.array(out)


@dataclass(frozen=True, eq=False)
class Scenario:
    name: str
    description: str
    model: str
    duration: float
    robot: RobotSpec
    formation: Formation
    eta0: np.ndarray
    schedule: EtaSchedule
    gains: Gains
    u_d: DesiredVelocity
    initial_positions: np.ndarray  # (N, 2)
    initial_headings: np.ndarray  # (N,), zeros for point mass
    allow_violations: bool = False
    source: str = "<built>"
    arena: tuple[float, float, float, float] | None = None  # (xmin, ymin, xmax, ymax) walls, metres
    # wall seconds per mission second: 1 is real time; more runs every clock (rates, timeouts, watchdogs) that
    # much slower, the same closed loop on a machine that cannot keep real time (an emulated VM)
    time_scale: float = 1.0

    @property
    def n_robots(self) -> int:
        return self.formation.n_robots

    @property
    def unicycle(self) -> bool:
        return self.model == "unicycle"

    @property
    def gamma(self) -> np.ndarray:
        return np.asarray(self.gains.gamma, dtype=float)

    def mission(self) -> MissionFunctions:
        return MissionFunctions(u_d=self.u_d.at, u_d_dot=self.u_d.rate, eta_f=self.schedule.at)

    def desired(self, t: float, centroid: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Where the formation wants the robots at mission time ``t`` (clipped at 0): (eta(t), the spots p_i(eta)
        placed at ``centroid`` (N, 2), the heading of u_d(t)). The law fixes only the shape (every term is
        relative, Def. 1), so a view draws it at the robots' centroid."""
        t = max(t, 0.0)
        eta, _ = self.schedule.eta_at(self.eta0, self.gamma, t)
        u = self.u_d.at(t)
        return eta, self.formation.placed(eta, np.asarray(centroid, dtype=float)), math.atan2(float(u[1]), float(u[0]))

    def eta_path(self) -> np.ndarray:
        return self.schedule.eta_path(self.eta0, self.gamma, self.duration)

    def check(self) -> ConditionReport:
        """Theorem conditions over the whole eta range and mission; raises ConditionError on failure."""
        u_samples = np.array([self.u_d.at(t) for t in np.linspace(0.0, self.duration, 1001)])
        return check_conditions(
            self.formation, self.gains, self.eta_path(), unicycle=self.unicycle, u_d_samples=u_samples,
            initial_positions=self.initial_positions, allow_violations=self.allow_violations,
        )
