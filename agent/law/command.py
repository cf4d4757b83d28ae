"""One agent's unicycle command (23)-(31), fused: what an agent process runs every tick.

The law's per-agent form: :meth:`zswarm.agent.core.AgentCore.tick` calls :func:`unicycle_command` with what the
agent knows (its neighbours' positions and velocities, everyone's shared |O_j|^2 and its rate). The same law as
the vectorised :func:`zswarm.agent.law.swarm.unicycle_swarm`, row by row (they agree to 1e-12 on random
states, alpha_dot and the heading rate included: ``tests/agent/law/test_law.py``), written for one agent's cost
rather than for broadcasting:

- the pair terms of Omega_ij (9) and its rate share one evaluation of beta, beta_l and the gain f and
  its derivatives (one power of beta per neighbour, one loop in floats over the neighbours; the
  offsets' rate term only while the offsets move);
- everything after the neighbour sums -- S (23), (24), (27), (29), the analytic alpha_dot, (20), (31) -- is a
  handful of scalars, computed with ``math`` on floats (a numpy scalar operation costs ~1 us, a float
  one ~50 ns); the angle wrap and Lambda_i / theta_e of (20) are :mod:`zswarm.agent.law.control`'s
  (:func:`~zswarm.agent.law.control.wrap`, :func:`~zswarm.agent.law.control.lambda_over_theta_e_floats`).

See :mod:`zswarm.agent.law.control` for the corrected forms and ``docs/control-law.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zswarm.agent.law.control import Gains, lambda_over_theta_e_floats, wrap

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)
Vector = Sequence[float] | FloatArray  # (x, y): a point or a velocity in the plane
Rows = FloatArray | Sequence[Sequence[float]]  # M (x, y): the neighbours' points, velocities or offsets


@dataclass(frozen=True)
class UnicycleCommand:
    """One agent's unicycle command and the terms it shares (S term and its rate)."""

    v: float
    r: float
    alpha: float
    alpha_dot: float
    theta_e: float
    omega_sum: FloatArray
    omega_sum_rate: FloatArray
    s_term: float
    s_rate: float
    s: float
    s_dot: float


def _rows(a: Rows) -> list[list[float]]:
    """An (M, 2) array as M [x, y] lists of floats (what the pair loops run over)."""
    return a.tolist() if isinstance(a, np.ndarray) else [[float(x), float(y)] for x, y in a]


class _Pairs:
    """The agent's pair terms with its M neighbours: q_ij, l_ij, beta, beta_l and the gain f of (9).

    In plain floats, one loop over the neighbours: an agent has a handful (its graph degree), where a numpy
    operation costs more than the arithmetic it does (~1 us each, several with the caches cold, as they are
    when 32 agent processes share two cores; measured: the law 101 -> 33 us a tick)."""

    def __init__(self, q_i: Vector, q_nb: Rows, l_nb: Rows, delta: float, k: float) -> None:
        xi, yi = float(q_i[0]), float(q_i[1])
        dk = delta * k
        self.dk, self.k = dk, k
        # per neighbour: qx, qy, lx, ly, beta, beta_l, beta_l^-2k, beta^(k-1), beta^(-k-1), 1 + f
        self.terms: list[tuple[float, ...]] = []
        for (xj, yj), (lx, ly) in zip(_rows(q_nb), _rows(l_nb), strict=True):
            qx, qy = xi - xj, yi - yj
            beta = 0.5 * (qx * qx + qy * qy)
            beta_l = 0.5 * (lx * lx + ly * ly)
            try:
                bk = beta**k  # one power a neighbour: beta^(k-1) = beta^k / beta, beta^(-k-1) = 1 / (beta^k beta)
                bl_2k = beta_l ** (-2.0 * k)
                b_k1, b_mk1 = bk / beta, 1.0 / (bk * beta)
            except (ZeroDivisionError, OverflowError):  # two robots on one spot, or out of range: not finite, as
                bl_2k = b_k1 = b_mk1 = math.nan    # numpy's inf * 0 would be (the agent then holds its robot)
            f = dk * (bl_2k * b_k1 - b_mk1)  # delta k (beta_l^-2k - beta^-2k) beta^(k-1)
            self.terms.append((qx, qy, lx, ly, beta, beta_l, bl_2k, b_k1, b_mk1, 1.0 + f))

    def omega_sum(self) -> tuple[float, float]:
        """O_i = sum_j (q - l + f q) = sum_j (1 + f) q - sum_j l (9)."""
        ox = oy = 0.0
        for qx, qy, lx, ly, *_, one_f in self.terms:
            ox += one_f * qx - lx
            oy += one_f * qy - ly
        return ox, oy

    def omega_sum_rate(self, vx: float, vy: float, qdot_nb: Rows, ldot_nb: Rows) -> tuple[float, float]:
        """dO_i/dt = sum_j (1 + f) dq + (df/dbeta (q . dq) + df/dbeta_l (l . dl)) q - dl, dq = q_i' - q_j'."""
        k, dk = self.k, self.dk
        c_beta_k1, c_beta_mk1, c_beta_l = dk * (k - 1.0), dk * (k + 1.0), 2.0 * dk * k
        ox = oy = 0.0
        for (qx, qy, lx, ly, beta, beta_l, bl_2k, b_k1, b_mk1, one_f), (vjx, vjy), (dlx, dly) in zip(
                self.terms, _rows(qdot_nb), _rows(ldot_nb), strict=True):
            dqx, dqy = vx - vjx, vy - vjy
            if not beta or not beta_l:  # (two robots on one spot: not finite, see __init__)
                return math.nan, math.nan
            g = (c_beta_k1 * bl_2k * b_k1 + c_beta_mk1 * b_mk1) / beta * (qx * dqx + qy * dqy)
            if dlx or dly:  # the offsets move (eta changes): the beta_l term and dl
                g -= c_beta_l * bl_2k / beta_l * b_k1 * (lx * dlx + ly * dly)
            ox += one_f * dqx + g * qx - dlx
            oy += one_f * dqy + g * qy - dly
        return ox, oy


def unicycle_command(
    q_i: Vector,
    theta_i: float,
    q_nb: Rows,
    qdot_nb: Rows,
    l_nb: Rows,
    ldot_nb: Rows,
    other_s_terms: Sequence[float] | FloatArray,
    other_s_rates: Sequence[float] | FloatArray,
    u_d: Vector,
    u_d_dot: Vector,
    gains: Gains,
    *,
    own_velocity: Vector | None = None,
    alpha_dot: float | None = None,
    extra: tuple[FloatArray, Callable[[FloatArray], FloatArray]] | None = None,
) -> UnicycleCommand:
    """The unicycle law (23)-(31) for one agent, from what it knows.

    ``other_s_terms``/``other_s_rates`` are the shared |O_j|^2 and d|O_j|^2/dt of every *other*
    robot (neighbours or not). ``own_velocity`` defaults to the commanded v (cos theta, sin theta);
    pass the measured one when wheels lag. ``alpha_dot`` overrides the analytic rate (for example an
    agent's filtered numerical derivative). ``extra`` adds a gradient term to O_i (the agent's
    obstacles for lost neighbours): its value and a function of the agent's velocity giving its rate.
    """
    pairs = _Pairs(q_i, q_nb, l_nb, gains.delta, gains.k)
    ox, oy = pairs.omega_sum()
    if extra is not None:
        ox, oy = ox + float(extra[0][0]), oy + float(extra[0][1])
    term = ox * ox + oy * oy  # (23): this agent's |O_i|^2
    s = math.sqrt(1.0 + math.fsum([*np.asarray(other_s_terms, dtype=np.float64).tolist(), term]))
    ux, uy = float(u_d[0]), float(u_d[1])
    dux, duy = float(u_d_dot[0]), float(u_d_dot[1])
    speed = math.hypot(ux, uy)
    c1, c2 = gains.c
    a, b = -c1 * speed * ox + s * ux, -c2 * speed * oy + s * uy  # (24)
    alpha, v = math.atan2(b, a), math.hypot(a, b)  # (27), (29)
    if own_velocity is None:
        vx, vy = v * math.cos(theta_i), v * math.sin(theta_i)
    else:
        vx, vy = float(own_velocity[0]), float(own_velocity[1])
    odx, ody = pairs.omega_sum_rate(vx, vy, qdot_nb, ldot_nb)
    if extra is not None:
        rate_extra = extra[1](np.array([vx, vy]))
        odx, ody = odx + float(rate_extra[0]), ody + float(rate_extra[1])
    rate = 2.0 * (ox * odx + oy * ody)
    s_dot = math.fsum([*np.asarray(other_s_rates, dtype=np.float64).tolist(), rate]) / (2.0 * s)
    if alpha_dot is None:  # d/dt atan2(B, A) = (A dB - B dA) / (A^2 + B^2)
        speed_dot = (ux * dux + uy * duy) / speed
        da = -c1 * (speed_dot * ox + speed * odx) + s_dot * ux + s * dux
        db = -c2 * (speed_dot * oy + speed * ody) + s_dot * uy + s * duy
        alpha_dot = (a * db - b * da) / (a * a + b * b)
    theta_e = wrap(float(theta_i) - alpha)
    lx, ly = lambda_over_theta_e_floats(theta_e, alpha, v)
    r = alpha_dot - gains.d * theta_e - (ox * lx + oy * ly)  # (31), corrected
    return UnicycleCommand(v=v, r=r, alpha=alpha, alpha_dot=float(alpha_dot), theta_e=theta_e,
                           omega_sum=np.array([ox, oy]), omega_sum_rate=np.array([odx, ody]), s_term=term,
                           s_rate=rate, s=s, s_dot=s_dot)
