"""The law's shared pieces: the gains, the one angle wrap, S (23) and its rate, and the elementwise steps of the
point-mass law (10) and the unicycle law (23)-(31).

The law has two forms, and this module is what they share:

- the fused per-agent form, :func:`zswarm.agent.law.command.unicycle_command` -- what an agent process runs
  every tick, in plain floats -- calls :func:`wrap` and :func:`lambda_over_theta_e_floats` from here;
- the vectorised form, :mod:`zswarm.agent.law.swarm` -- :func:`~zswarm.agent.law.swarm.unicycle_swarm`
  (simulation: the reference's closed loops) and :class:`~zswarm.agent.law.swarm.PairLaw` (the agents' swarm
  model, in numpy or in floats) -- calls the numpy functions here, which broadcast over leading axes
  (PairLaw's float form calls the float ones).

Tests check the forms equal to 1e-12 (``tests/agent/law/test_law.py``, ``tests/agent/test_swarm_model.py``).

Corrected forms (``docs/control-law.md``), with ``O_i = sum_j Omega_ij`` and C = diag(c1, c2):

- (23)-(24): ``S = sqrt(1 + sum_over_all_robots |O_i|^2)``, ``u_d* = S u_d``,
  ``A = -c1 |u_d| O_x + S u_dx``, ``B = -c2 |u_d| O_y + S u_dy`` (``|u_d| cos theta_d = u_dx``);
- (27): ``alpha_i = atan2(B, A)``; (29): ``v_i = sqrt(A^2 + B^2)``;
- (31): ``r_i = alpha_dot_i - d theta_e - O_i^T (Lambda_i / theta_e)``, ``theta_e = wrap(theta_i - alpha_i)``,
  Lambda_i of (20).

Decentralisation: S needs every agent's ``|O_i|^2`` (:func:`s_term`) and an analytic alpha_dot
needs every agent's ``d|O_i|^2/dt`` (:func:`s_rate`); agents share both with their pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import overload

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)

TWO_PI = 2.0 * math.pi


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


@overload
def wrap(x: float) -> float: ...
@overload
def wrap(x: FloatArray) -> FloatArray: ...
def wrap(x: float | FloatArray) -> float | FloatArray:
    """The angle ``x`` wrapped to [-pi, pi): a float for a float, an array for an array (elementwise).

    The one angle wrap of the code, on the agent's hot path and in the vectorised law alike: Python's float ``%``
    and numpy's ``%`` (``np.remainder``) are the same floored modulo, so a float and an array give the same bits
    (a test checks it). At the cut rounding can give pi instead of -pi, for the float just below -pi for one.
    """
    return (x + math.pi) % TWO_PI - math.pi


# --- S (23) and its rate, from the shared terms ----------------------------------------------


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


def lambda_over_theta_e(theta_e: FloatArray, alpha: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(x, y) of Lambda_i / theta_e of (20), elementwise, exact at theta_e = 0.

    sin(x)/x = sinc(x/pi) and (cos(x) - 1)/x = -sin(x/2) sinc(x/(2 pi)) have no division by x. The float form
    is :func:`lambda_over_theta_e_floats`.
    """
    sx = np.sinc(theta_e / np.pi)
    cx = -np.sin(0.5 * theta_e) * np.sinc(theta_e / (2.0 * np.pi))
    ca, sa = np.cos(alpha), np.sin(alpha)
    return (cx * ca - sx * sa) * v, (sx * ca + cx * sa) * v


def lambda_over_theta_e_floats(theta_e: float, alpha: float, v: float) -> tuple[float, float]:
    """:func:`lambda_over_theta_e` for one robot in floats (``math``: a numpy call on a scalar costs ~1 us), what
    the fused command and :meth:`~zswarm.agent.law.swarm.PairLaw.floats` call: sin(x)/x and (cos(x) - 1)/x
    = -sin(x/2) (sin(x/2) / (x/2)), exact at theta_e = 0 without dividing by 0."""
    half = 0.5 * theta_e
    sx = math.sin(theta_e) / theta_e if theta_e else 1.0
    sinc_half = math.sin(half) / half if half else 1.0
    cx = -math.sin(half) * sinc_half
    ca, sa = math.cos(alpha), math.sin(alpha)
    return (cx * ca - sx * sa) * v, (sx * ca + cx * sa) * v


def heading_rate(
    theta: FloatArray,
    alpha: FloatArray,
    v: FloatArray,
    alpha_dot: FloatArray,
    o: FloatArray,
    gains: Gains,
) -> tuple[FloatArray, FloatArray]:
    """(r_i, theta_e) of (31), corrected: r = alpha_dot - d theta_e - O^T Lambda / theta_e."""
    theta_e = wrap(np.asarray(theta, dtype=np.float64) - alpha)
    lx, ly = lambda_over_theta_e(theta_e, alpha, v)
    o = np.asarray(o, dtype=np.float64)
    return alpha_dot - gains.d * theta_e - (o[..., 0] * lx + o[..., 1] * ly), theta_e


def unicycle_velocity(theta: FloatArray, v: FloatArray) -> FloatArray:
    """q_dot = v (cos theta, sin theta) of (16), shape (..., 2)."""
    theta = np.asarray(theta, dtype=np.float64)
    heading: FloatArray = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return heading * np.asarray(v)[..., None]
