"""The formation law for one agent: the point-mass law (10) and the unicycle law (23)-(31).

Everything here is a plain function over numpy arrays, used unchanged by the agent process
(one robot, its neighbours, the shared S terms) and, through :mod:`zswarm.agent.law.swarm`, by the
vectorised simulation. The elementwise unicycle functions broadcast over leading axes.

Corrected forms (``docs/control-law.md``), with ``O_i = sum_j Omega_ij`` and C = diag(c1, c2):

- (23)-(24): ``S = sqrt(1 + sum_over_all_robots |O_i|^2)``, ``u_d* = S u_d``,
  ``A = -c1 |u_d| O_x + S u_dx``, ``B = -c2 |u_d| O_y + S u_dy`` (``|u_d| cos theta_d = u_dx``);
- (27): ``alpha_i = atan2(B, A)``; (29): ``v_i = sqrt(A^2 + B^2)``;
- (31): ``r_i = alpha_dot_i - d theta_e - O_i^T (Lambda_i / theta_e)``, ``theta_e = wrap(theta_i - alpha_i)``.

Decentralisation: S needs every agent's ``|O_i|^2`` (:func:`s_term`) and an analytic alpha_dot
needs every agent's ``d|O_i|^2/dt`` (:func:`s_rate`); agents share both with their pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from zswarm.agent.law.potential import omega, omega_rate

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)


@dataclass(frozen=True)
class Gains:
    """Control gains: C = diag(c1, c2), k, delta of (6), Gamma = diag(gamma) of (10), d_i of (31)."""

    c: tuple[float, float] = (0.4, 0.4)
    k: float = 0.5
    delta: float = 0.1
    gamma: tuple[float, ...] = field(default=(2.0,))
    d: float = 5.0

    @property
    def c_vec(self) -> FloatArray:
        return np.asarray(self.c, dtype=np.float64)


def wrap_angle(x: FloatArray | float) -> FloatArray:
    """Wrap to [-pi, pi)."""
    return np.mod(np.asarray(x, dtype=np.float64) + np.pi, 2 * np.pi) - np.pi


# --- neighbour sums for one agent -------------------------------------------------------------


def agent_omega_sum(q_i: FloatArray, q_nb: FloatArray, l_nb: FloatArray, gains: Gains) -> FloatArray:
    """O_i = sum_{j in N_i} Omega_ij (9) from the agent's position, its neighbours' (M, 2) and l_ij (M, 2)."""
    q_ij = np.asarray(q_i, dtype=np.float64)[None, :] - np.asarray(q_nb, dtype=np.float64)
    total: FloatArray = omega(q_ij, np.asarray(l_nb, dtype=np.float64), gains.delta, gains.k).sum(axis=0)
    return total


def agent_omega_sum_rate(
    q_i: FloatArray,
    qdot_i: FloatArray,
    q_nb: FloatArray,
    qdot_nb: FloatArray,
    l_nb: FloatArray,
    ldot_nb: FloatArray,
    gains: Gains,
) -> FloatArray:
    """dO_i/dt from the agent's and its neighbours' velocities and the offset rates dl_ij/dt (M, 2)."""
    q_ij = np.asarray(q_i, dtype=np.float64)[None, :] - np.asarray(q_nb, dtype=np.float64)
    qdot_ij = np.asarray(qdot_i, dtype=np.float64)[None, :] - np.asarray(qdot_nb, dtype=np.float64)
    l_ij, ldot_ij = np.asarray(l_nb, dtype=np.float64), np.asarray(ldot_nb, dtype=np.float64)
    total: FloatArray = omega_rate(q_ij, l_ij, qdot_ij, ldot_ij, gains.delta, gains.k).sum(axis=0)
    return total


def s_term(o: FloatArray) -> FloatArray:
    """This agent's share |O_i|^2 of the global S (23)."""
    o = np.asarray(o, dtype=np.float64)
    term: FloatArray = np.sum(o * o, axis=-1)
    return term


def s_rate(o: FloatArray, o_dot: FloatArray) -> FloatArray:
    """d|O_i|^2/dt = 2 O_i . dO_i/dt, what others need for dS/dt."""
    dot: FloatArray = np.sum(np.asarray(o, dtype=np.float64) * np.asarray(o_dot, dtype=np.float64), axis=-1)
    return 2.0 * dot


def global_s(s_terms: Sequence[float] | FloatArray) -> float:
    """S = sqrt(1 + sum over ALL robots of |O_i|^2) (23).

    ``math.fsum`` is correctly rounded, so every agent forms bit-for-bit the same S whatever order
    it holds the terms in.
    """
    return math.sqrt(1.0 + math.fsum(np.asarray(s_terms, dtype=np.float64).reshape(-1)))


def global_s_rate(s: float, s_rates: Sequence[float] | FloatArray) -> float:
    """dS/dt = sum_j d|O_j|^2/dt / (2 S) (order-independent like :func:`global_s`)."""
    return math.fsum(np.asarray(s_rates, dtype=np.float64).reshape(-1)) / (2.0 * s)


# --- point mass (10) --------------------------------------------------------------------------


def point_mass_velocity(o: FloatArray, u_d: FloatArray, gains: Gains) -> FloatArray:
    """u_i = -C O_i + u_d (10); broadcasts over leading axes of ``o``."""
    return -gains.c_vec * np.asarray(o, dtype=np.float64) + np.asarray(u_d, dtype=np.float64)


def eta_rate(eta: FloatArray, eta_f: FloatArray, gains: Gains) -> FloatArray:
    """eta_dot = -Gamma (eta - eta_f) (10), (23), Gamma = diag(gains.gamma)."""
    eta = np.asarray(eta, dtype=np.float64).reshape(-1)
    gamma = np.asarray(gains.gamma, dtype=np.float64).reshape(-1)
    if gamma.size == 1 and eta.size != 1:
        gamma = np.full(eta.size, gamma[0])
    return -gamma[: eta.size] * (eta - np.asarray(eta_f, dtype=np.float64).reshape(-1))


# --- unicycle (23)-(31), elementwise ----------------------------------------------------------


def _ab(o: FloatArray, s: FloatArray | float, u_d: FloatArray, gains: Gains) -> tuple[FloatArray, FloatArray]:
    o = np.asarray(o, dtype=np.float64)
    u_d = np.asarray(u_d, dtype=np.float64)
    speed = np.linalg.norm(u_d)
    c1, c2 = gains.c
    a = -c1 * speed * o[..., 0] + s * u_d[0]
    b = -c2 * speed * o[..., 1] + s * u_d[1]
    return a, b


def virtual_control(
    o: FloatArray, s: float, u_d: FloatArray, gains: Gains
) -> tuple[FloatArray, FloatArray]:
    """(alpha_i, v_i) of (27) and (29): the heading and speed that realise u_i of (23)."""
    a, b = _ab(o, s, u_d, gains)
    return np.arctan2(b, a), np.hypot(a, b)


def virtual_control_rate(
    o: FloatArray,
    o_dot: FloatArray,
    s: float,
    s_dot: float,
    u_d: FloatArray,
    u_d_dot: FloatArray,
    gains: Gains,
) -> FloatArray:
    """Analytic alpha_dot: d/dt atan2(B, A) = (A dB - B dA) / (A^2 + B^2).

    dA = -c1 (d|u_d| O_x + |u_d| dO_x) + dS u_dx + S du_dx, likewise dB; d|u_d| = u_d . du_d / |u_d|.
    """
    o = np.asarray(o, dtype=np.float64)
    o_dot = np.asarray(o_dot, dtype=np.float64)
    u_d = np.asarray(u_d, dtype=np.float64)
    u_d_dot = np.asarray(u_d_dot, dtype=np.float64)
    speed = np.linalg.norm(u_d)
    speed_dot = float(u_d @ u_d_dot) / speed
    c1, c2 = gains.c
    a, b = _ab(o, s, u_d, gains)
    da = -c1 * (speed_dot * o[..., 0] + speed * o_dot[..., 0]) + s_dot * u_d[0] + s * u_d_dot[0]
    db = -c2 * (speed_dot * o[..., 1] + speed * o_dot[..., 1]) + s_dot * u_d[1] + s * u_d_dot[1]
    alpha_dot: FloatArray = (a * db - b * da) / (a * a + b * b)
    return alpha_dot


def lambda_over_theta_e(theta_e: FloatArray, alpha: FloatArray, v: FloatArray) -> FloatArray:
    """Lambda_i / theta_e of (20), exact at theta_e = 0. Shape (..., 2).

    sin(x)/x = sinc(x/pi) and (cos(x) - 1)/x = -sin(x/2) sinc(x/(2 pi)) have no division by x.
    """
    theta_e = np.asarray(theta_e, dtype=np.float64)
    sx = np.sinc(theta_e / np.pi)
    cx = -np.sin(theta_e / 2) * np.sinc(theta_e / (2 * np.pi))
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.stack([cx * ca - sx * sa, sx * ca + cx * sa], axis=-1) * np.asarray(v)[..., None]


def heading_rate(
    theta: FloatArray,
    alpha: FloatArray,
    v: FloatArray,
    alpha_dot: FloatArray,
    o: FloatArray,
    gains: Gains,
) -> tuple[FloatArray, FloatArray]:
    """(r_i, theta_e) of (31), corrected: r = alpha_dot - d theta_e - O^T Lambda / theta_e."""
    theta_e = wrap_angle(np.asarray(theta, dtype=np.float64) - alpha)
    cross = np.sum(np.asarray(o, dtype=np.float64) * lambda_over_theta_e(theta_e, alpha, v), axis=-1)
    return alpha_dot - gains.d * theta_e - cross, theta_e


def unicycle_velocity(theta: FloatArray, v: FloatArray) -> FloatArray:
    """q_dot = v (cos theta, sin theta) of (16), shape (..., 2)."""
    theta = np.asarray(theta, dtype=np.float64)
    heading: FloatArray = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return heading * np.asarray(v)[..., None]
