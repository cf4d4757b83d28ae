"""Centralised closed loops of the paper, as ODE right-hand sides (pure numpy).

The ideal systems the reference integrates (and the yardstick for every networked run):

- point mass (12) with the eta update (10): state ``[q (N*2), eta (m)]``;
- unicycle (16) under (23)-(31): state ``[q (N*2), theta (N), eta (m)]``;
- unicycle with robot limits: the same plus the actual wheel speeds ``omega (N*2)`` that follow the
  commanded ones through a first-order motor lag, after the wheel mapping (15) and a common scaling
  of both wheels to the speed limit (see :mod:`zswarm.robot.kinematics`).

The mission (u_d(t), its derivative, eta_f(t)) is passed in as plain callables.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, overload

import numpy as np
from numpy.typing import NDArray

from zswarm.agent.law.control import Gains, eta_rate, unicycle_velocity
from zswarm.agent.law.formation import Formation
from zswarm.agent.law.swarm import point_mass_swarm, unicycle_swarm
from zswarm.robot.kinematics import WheelGeometry, body_to_wheels, saturate_wheels, wheels_to_body
from zswarm.robot.motor import MotorLag

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)

Vector = Callable[[float], FloatArray]


@dataclass(frozen=True)
class MissionFunctions:
    """u_d(t), du_d/dt(t) and eta_f(t) on the mission clock."""

    u_d: Vector
    u_d_dot: Vector
    eta_f: Vector


@overload
def split_state(x: FloatArray, n: int, m: int, unicycle: Literal[False],
                wheels: Literal[False] = False) -> tuple[FloatArray, None, FloatArray, None]: ...
@overload
def split_state(x: FloatArray, n: int, m: int, unicycle: Literal[True],
                wheels: Literal[False] = False) -> tuple[FloatArray, FloatArray, FloatArray, None]: ...
@overload
def split_state(x: FloatArray, n: int, m: int, unicycle: Literal[True],
                wheels: Literal[True]) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]: ...
@overload
def split_state(x: FloatArray, n: int, m: int, unicycle: bool,
                wheels: bool = False) -> tuple[FloatArray, FloatArray | None, FloatArray, FloatArray | None]: ...
def split_state(x: FloatArray, n: int, m: int, unicycle: bool,
                wheels: bool = False) -> tuple[FloatArray, FloatArray | None, FloatArray, FloatArray | None]:
    """Views (q (N,2), theta (N,) or None, eta (m,), omega (N,2) or None) into a state vector."""
    q = x[: 2 * n].reshape(n, 2)
    pos = 2 * n
    theta = None
    if unicycle:
        theta = x[pos : pos + n]
        pos += n
    eta = x[pos : pos + m]
    pos += m
    omega = x[pos : pos + 2 * n].reshape(n, 2) if wheels else None
    return q, theta, eta, omega


def point_mass_rhs(
    t: float, x: FloatArray, formation: Formation, gains: Gains, mission: MissionFunctions
) -> FloatArray:
    n, m = formation.n_robots, formation.n_eta
    q, _, eta, _ = split_state(x, n, m, unicycle=False)
    qdot = point_mass_swarm(q, formation.offsets(eta), formation.graph.adjacency, mission.u_d(t), gains)
    return np.concatenate([qdot.ravel(), eta_rate(eta, mission.eta_f(t), gains)])


def unicycle_rhs(
    t: float, x: FloatArray, formation: Formation, gains: Gains, mission: MissionFunctions
) -> FloatArray:
    n, m = formation.n_robots, formation.n_eta
    q, theta, eta, _ = split_state(x, n, m, unicycle=True)
    eta_dot = eta_rate(eta, mission.eta_f(t), gains)
    law = unicycle_swarm(
        q, theta, formation.offsets(eta), formation.offsets_rate(eta, eta_dot), formation.graph.adjacency,
        mission.u_d(t), mission.u_d_dot(t), gains,
    )
    return np.concatenate([unicycle_velocity(theta, law.v).ravel(), law.r, eta_dot])


def limited_unicycle_rhs(
    t: float,
    x: FloatArray,
    formation: Formation,
    gains: Gains,
    mission: MissionFunctions,
    geometry: WheelGeometry,
    wheel_limit: float,
    motor_tau: float,
) -> FloatArray:
    """Unicycle with wheel speed limit and first-order motor lag (time constant ``motor_tau``)."""
    n, m = formation.n_robots, formation.n_eta
    q, theta, eta, omega = split_state(x, n, m, unicycle=True, wheels=True)
    v_act, r_act = wheels_to_body(omega, geometry)
    eta_dot = eta_rate(eta, mission.eta_f(t), gains)
    qdot = unicycle_velocity(theta, v_act)
    law = unicycle_swarm(
        q, theta, formation.offsets(eta), formation.offsets_rate(eta, eta_dot), formation.graph.adjacency,
        mission.u_d(t), mission.u_d_dot(t), gains, velocity=qdot,
    )
    cmd, _ = saturate_wheels(body_to_wheels(law.v, law.r, geometry), wheel_limit)
    omega_dot = MotorLag(motor_tau).rate(omega, cmd)
    return np.concatenate([qdot.ravel(), r_act, eta_dot, omega_dot.ravel()])
