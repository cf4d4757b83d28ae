"""One agent's unicycle command (23)-(31), fused: what an agent process runs every tick.

The same law as :func:`zswarm.agent.law.swarm.unicycle_swarm` for one robot (the vectorised and this
agree to 1e-12, a test checks it), written for one agent's cost rather than for broadcasting:

- the pair terms of Omega_ij (9) and its rate share one evaluation of beta, beta_l and the gain f and
  its derivatives (one power of beta per neighbour, ``numpy`` over the neighbours, x and y apart; the
  offsets' rate term only while the offsets move);
- everything after the neighbour sums -- S, (27), (29), the analytic alpha_dot, (20), (31) -- is a
  handful of scalars, computed with ``math`` on floats (a numpy scalar operation costs ~1 us, a float
  one ~50 ns).

See :mod:`zswarm.agent.law.control` for the corrected forms and ``docs/control-law.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from zswarm.agent.law.control import Gains

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class UnicycleCommand:
    """One agent's unicycle command and the terms it shares (S term and its rate)."""

    v: float
    r: float
    alpha: float
    alpha_dot: float
    theta_e: float
    omega_sum: np.ndarray
    omega_sum_rate: np.ndarray
    s_term: float
    s_rate: float
    s: float
    s_dot: float


class _Pairs:
    """The agent's pair terms with its M neighbours: q_ij, l_ij, beta, beta_l and the gain f of (9)."""

    def __init__(self, q_i: np.ndarray, q_nb: np.ndarray, l_nb: np.ndarray, delta: float, k: float) -> None:
        q_nb, l_nb = np.asarray(q_nb, dtype=float), np.asarray(l_nb, dtype=float)
        self.qx, self.qy = q_i[0] - q_nb[:, 0], q_i[1] - q_nb[:, 1]
        self.lx, self.ly = l_nb[:, 0], l_nb[:, 1]
        beta = 0.5 * (self.qx * self.qx + self.qy * self.qy)
        beta_l = 0.5 * (self.lx * self.lx + self.ly * self.ly)
        self.beta, self.beta_l, self.dk, self.k = beta, beta_l, delta * k, k
        bk = beta**k  # one power of beta per neighbour: beta^(k-1) = beta^k / beta, beta^(-k-1) = 1 / (beta^k beta)
        self.bl_2k = beta_l ** (-2.0 * k)  # beta_l^-2k
        self.b_k1 = bk / beta
        self.b_mk1 = 1.0 / (bk * beta)
        self.f = self.dk * (self.bl_2k * self.b_k1 - self.b_mk1)  # delta k (beta_l^-2k - beta^-2k) beta^(k-1)
        self.one_f = 1.0 + self.f

    def omega_sum(self) -> tuple[float, float]:
        """O_i = sum_j (q - l + f q) = sum_j (1 + f) q - sum_j l (9)."""
        return float(self.one_f @ self.qx - self.lx.sum()), float(self.one_f @ self.qy - self.ly.sum())

    def omega_sum_rate(self, vx: float, vy: float, qdot_nb: np.ndarray, ldot_nb: np.ndarray) -> tuple[float, float]:
        """dO_i/dt = sum_j (1 + f) dq + (df/dbeta (q . dq) + df/dbeta_l (l . dl)) q - dl, dq = q_i' - q_j'."""
        qdot_nb, ldot_nb = np.asarray(qdot_nb, dtype=float), np.asarray(ldot_nb, dtype=float)
        qx, qy, lx, ly = self.qx, self.qy, self.lx, self.ly
        dqx, dqy = vx - qdot_nb[:, 0], vy - qdot_nb[:, 1]
        dlx, dly = ldot_nb[:, 0], ldot_nb[:, 1]
        k, dk = self.k, self.dk
        df_dbeta = ((dk * (k - 1.0)) * self.bl_2k * self.b_k1 + (dk * (k + 1.0)) * self.b_mk1) / self.beta
        g = df_dbeta * (qx * dqx + qy * dqy)
        one_f = self.one_f
        if not (dlx.any() or dly.any()):  # the offsets stand still (eta constant): no beta_l term, no dl
            return float(one_f @ dqx + g @ qx), float(one_f @ dqy + g @ qy)
        g = g - (2.0 * dk * k) * self.bl_2k / self.beta_l * self.b_k1 * (lx * dlx + ly * dly)
        return (float(one_f @ dqx + g @ qx - dlx.sum()), float(one_f @ dqy + g @ qy - dly.sum()))


def wrap(x: float) -> float:
    """Wrap to [-pi, pi), as :func:`zswarm.agent.law.control.wrap_angle`."""
    return (x + math.pi) % TWO_PI - math.pi


def _lambda_over_theta_e(theta_e: float, alpha: float, v: float) -> tuple[float, float]:
    """Lambda_i / theta_e of (20), exact at theta_e = 0: sin(x)/x and (cos(x) - 1)/x without dividing by 0."""
    half = 0.5 * theta_e
    sx = math.sin(theta_e) / theta_e if theta_e else 1.0
    sinc_half = math.sin(half) / half if half else 1.0
    cx = -math.sin(half) * sinc_half
    ca, sa = math.cos(alpha), math.sin(alpha)
    return (cx * ca - sx * sa) * v, (sx * ca + cx * sa) * v


def unicycle_command(
    q_i: np.ndarray,
    theta_i: float,
    q_nb: np.ndarray,
    qdot_nb: np.ndarray,
    l_nb: np.ndarray,
    ldot_nb: np.ndarray,
    other_s_terms: Sequence[float] | np.ndarray,
    other_s_rates: Sequence[float] | np.ndarray,
    u_d: np.ndarray,
    u_d_dot: np.ndarray,
    gains: Gains,
    *,
    own_velocity: np.ndarray | None = None,
    alpha_dot: float | None = None,
    extra: tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]] | None = None,
) -> UnicycleCommand:
    """The unicycle law (23)-(31) for one agent, from what it knows.

    ``other_s_terms``/``other_s_rates`` are the shared |O_j|^2 and d|O_j|^2/dt of every *other*
    robot (neighbours or not). ``own_velocity`` defaults to the commanded v (cos theta, sin theta);
    pass the measured one when wheels lag. ``alpha_dot`` overrides the analytic rate (for example an
    agent's filtered numerical derivative). ``extra`` adds a gradient term to O_i (the agent's
    obstacles for lost neighbours): its value and a function of the agent's velocity giving its rate.
    """
    q_i = np.asarray(q_i, dtype=float)
    pairs = _Pairs(q_i, q_nb, l_nb, gains.delta, gains.k)
    ox, oy = pairs.omega_sum()
    if extra is not None:
        ox, oy = ox + float(extra[0][0]), oy + float(extra[0][1])
    term = ox * ox + oy * oy  # (23): this agent's |O_i|^2
    s = math.sqrt(1.0 + math.fsum([*np.asarray(other_s_terms, dtype=float).tolist(), term]))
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
    s_dot = math.fsum([*np.asarray(other_s_rates, dtype=float).tolist(), rate]) / (2.0 * s)
    if alpha_dot is None:  # d/dt atan2(B, A) = (A dB - B dA) / (A^2 + B^2)
        speed_dot = (ux * dux + uy * duy) / speed
        da = -c1 * (speed_dot * ox + speed * odx) + s_dot * ux + s * dux
        db = -c2 * (speed_dot * oy + speed * ody) + s_dot * uy + s * duy
        alpha_dot = (a * db - b * da) / (a * a + b * b)
    theta_e = wrap(float(theta_i) - alpha)
    lx, ly = _lambda_over_theta_e(theta_e, alpha, v)
    r = alpha_dot - gains.d * theta_e - (ox * lx + oy * ly)  # (31), corrected
    return UnicycleCommand(v=v, r=r, alpha=alpha, alpha_dot=float(alpha_dot), theta_e=theta_e,
                           omega_sum=np.array([ox, oy]), omega_sum_rate=np.array([odx, ody]), s_term=term,
                           s_rate=rate, s=s, s_dot=s_dot)
