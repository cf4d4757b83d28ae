"""The pymunk world: one dynamic circle per robot, moved by its actual wheel speeds, contacts counted.

Between contacts every body moves exactly as (14) says for its axes' actual wheel speeds (no sideways
slip): the body's velocity function (pymunk calls it after moving the bodies and before solving
contacts) sets the chord velocity of the exact arc for the next step and the turn rate. During a
contact pymunk's solver then adds its impulses to that velocity, so the contact is resolved
physically; the no-slip velocity is imposed again at the next step, once the contact has pushed the
bodies apart. (Chipmunk moves bodies with the velocity solved at the previous step, so the wheels act
on the body one physics step later: 5 ms at 200 Hz.)
Every robot-robot contact (pair, time, impulse) and every wall touch is recorded, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pymunk

from zswarm.robot.kinematics import body_pair, chord_velocity
from zswarm.runtime.stats import Events
from zswarm.scenarios.model import RobotSpec, Scenario
from zswarm.sim_bridge.axis import EmulatedAxis, MotorModel

ROBOT_TYPE, WALL_TYPE = 1, 2
TWO_PI = 2 * np.pi


@dataclass
class Contact:
    """One contact between robots ``a`` and ``b`` (1-based), from ``start`` to ``end`` (mission time)."""

    a: int
    b: int
    start: float
    end: float | None = None
    peak_impulse: float = 0.0
    total_impulse: float = 0.0


@dataclass
class ContactLog:
    """The run's contacts and wall touches, in bounded space (:class:`~zswarm.runtime.stats.Events`: the first
    1000 of each, their count, and those the truth record has not yet written)."""

    contacts: Events[Contact] = field(default_factory=Events)
    walls: Events[tuple[int, float]] = field(default_factory=Events)  # (robot, mission time) of each wall touch
    _open: dict[tuple[int, int], Contact] = field(default_factory=dict)

    def begin(self, a: int, b: int, now: float) -> None:
        key = (min(a, b), max(a, b))
        if key not in self._open:
            c = Contact(key[0], key[1], now)
            self._open[key] = c
            self.contacts.add(c)

    def impulse(self, a: int, b: int, value: float) -> None:
        c = self._open.get((min(a, b), max(a, b)))
        if c is not None:
            c.peak_impulse = max(c.peak_impulse, value)
            c.total_impulse += value

    def separate(self, a: int, b: int, now: float) -> None:
        c = self._open.pop((min(a, b), max(a, b)), None)
        if c is not None:
            c.end = now

    def wall(self, robot: int, now: float) -> None:
        self.walls.add((robot, now))

    @property
    def wall_touches(self) -> int:
        return self.walls.count

    def touching(self) -> set[int]:
        """The robots in a contact now."""
        return {i for c in self._open.values() for i in (c.a, c.b)}


def motor_model(robot: RobotSpec, gear_ratio: float) -> MotorModel:
    return MotorModel(
        time_constant=robot.motor_time_constant,
        speed_limit=robot.wheel_speed_limit * gear_ratio / TWO_PI,
        accel_limit=robot.wheel_accel_limit * gear_ratio / TWO_PI,
        watchdog_timeout=robot.watchdog_timeout,
    )


# the properties' own setters (mypy types a property read off its class as its accessor functions, without fset)
_SET_VELOCITY = pymunk.Body.velocity.fset  # type: ignore[attr-defined]  # mypy: a class's property has no fset
_SET_ANGULAR_VELOCITY = pymunk.Body.angular_velocity.fset  # type: ignore[attr-defined]  # mypy: property, no fset


class Robot:
    """A body and its two emulated axes (right, left)."""

    def __init__(self, robot_id: int, spec: RobotSpec, space: pymunk.Space, x: float, y: float, theta: float):
        self.id, self.spec = robot_id, spec
        moment = pymunk.moment_for_circle(spec.mass, 0, spec.body_radius)
        self.body = pymunk.Body(spec.mass, moment)
        self.body.position = (x, y)
        self.body.angle = theta
        self.shape = pymunk.Circle(self.body, spec.body_radius)
        self.shape.collision_type = ROBOT_TYPE
        self.shape.friction = 0.5
        self.shape.elasticity = 0.0
        self.shape.robot_id = robot_id
        space.add(self.body, self.shape)
        self.body.velocity_func = self._velocity_func
        self.right = EmulatedAxis(spec.right_axis, motor_model(spec, spec.right_axis.gear_ratio))
        self.left = EmulatedAxis(spec.left_axis, motor_model(spec, spec.left_axis.gear_ratio))
        self.axes = {self.right.node_id: self.right, self.left.node_id: self.left}
        self.vr = (0.0, 0.0)  # (v, r) of the wheels' speeds, for the coming physics step

    @property
    def pose(self) -> tuple[float, float, float]:
        p = self.body.position
        return float(p.x), float(p.y), float(self.body.angle)

    def body_speeds(self) -> tuple[float, float]:
        """(v, r) from the actual wheel speeds, (14)."""
        return body_pair(self.right.wheel_speed, self.left.wheel_speed, self.spec.geometry)

    def _velocity_func(self, body: pymunk.Body, gravity: object, damping: float, dt: float) -> None:
        """pymunk's velocity step (after it moved the bodies, before it solves the contacts): the body's velocity
        is the drive's (14), along the chord of its arc (:func:`chord_velocity`). ``self.vr``: the wheels' (v, r),
        which :meth:`World.step` sets before each physics step (the axes do not move during it)."""
        v, r = self.vr
        _SET_VELOCITY(body, chord_velocity(body.angle, v, r, dt))  # (pymunk's setters, without the
        _SET_ANGULAR_VELOCITY(body, r)  # attribute hook its Body adds: 32 bodies, 200 times a second)


class World:
    """All robots of a scenario in one pymunk space, stepped at ``rate`` Hz on the mission clock."""

    def __init__(self, scenario: Scenario, rate: float = 200.0) -> None:
        self.scenario, self.dt = scenario, 1.0 / rate
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.damping = 1.0
        self.time = 0.0
        self.steps = 0
        self.log = ContactLog()
        self.robots = [
            Robot(i + 1, scenario.robot, self.space, float(q[0]), float(q[1]), float(th))
            for i, (q, th) in enumerate(zip(scenario.initial_positions, scenario.initial_headings, strict=True))
        ]
        if scenario.arena is not None:
            self._add_walls(scenario.arena)
        self.space.on_collision(ROBOT_TYPE, ROBOT_TYPE, begin=self._begin, post_solve=self._post_solve,
                                separate=self._separate)
        self.space.on_collision(ROBOT_TYPE, WALL_TYPE, begin=self._wall)

    def _add_walls(self, bounds: tuple[float, float, float, float]) -> None:
        x0, y0, x1, y1 = bounds
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
            seg = pymunk.Segment(self.space.static_body, a, b, 0.01)
            seg.collision_type = WALL_TYPE
            self.space.add(seg)

    def _ids(self, arbiter: pymunk.Arbiter) -> tuple[int, int]:
        s1, s2 = arbiter.shapes
        return s1.robot_id, s2.robot_id

    def _begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.log.begin(*self._ids(arbiter), self.time)

    def _post_solve(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.log.impulse(*self._ids(arbiter), float(arbiter.total_impulse.length))

    def _separate(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.log.separate(*self._ids(arbiter), self.time)

    def _wall(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        robot = next(s.robot_id for s in arbiter.shapes if s.collision_type == ROBOT_TYPE)
        self.log.wall(robot, self.time)

    def robot(self, robot_id: int) -> Robot:
        return self.robots[robot_id - 1]

    def step(self) -> None:
        """One physics step: axes (watchdog, motor lag), then bodies by (14), then pymunk's contacts."""
        now, dt = self.time + self.dt, self.dt
        for robot in self.robots:
            robot.right.step(dt, now)
            robot.left.step(dt, now)
            robot.vr = robot.body_speeds()
        self.space.step(dt)
        self.time = now
        self.steps += 1

    def poses(self) -> np.ndarray:
        return np.array([r.pose for r in self.robots])
