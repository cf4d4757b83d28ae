"""The law's vectorised form: all N robots at once, for simulation and the agents' swarm model.

- :func:`unicycle_swarm` (and :func:`point_mass_swarm`): pairs laid out as (N, N, ...) arrays masked by the
  graph's adjacency, the pair kernels of :mod:`zswarm.agent.law.potential` and the elementwise steps of
  :mod:`zswarm.agent.law.control`: what the reference's closed loops integrate
  (:mod:`zswarm.agent.law.closed_loop`, :mod:`zswarm.reference.integrate`), the yardstick of every run;
- :class:`PairLaw`: the same law on one graph's edge list, what the agents' swarm model
  (:mod:`zswarm.agent.swarm_model`, ``--compensation predict``) runs every tick, in numpy or, up to a few dozen
  edges, in plain floats (:meth:`PairLaw.floats`).

An agent's own command is the fused per-agent form, :func:`zswarm.agent.law.command.unicycle_command`. Tests
check the forms equal to 1e-12: the per-agent command and :func:`unicycle_swarm` row by row
(``tests/agent/law/test_law.py``), PairLaw's numpy and float forms and :func:`unicycle_swarm`
(``tests/agent/test_swarm_model.py``, ``tests/agent/test_predictor.py``). The potential phi (4), Psi (9) and the
Lyapunov function (33), which the law is the gradient of but never evaluates, are the tests' yardsticks
(``tests/agent/law/conftest.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zswarm.agent.law.control import (
    Gains,
    global_s,
    global_s_rate,
    heading_rate,
    lambda_over_theta_e,
    lambda_over_theta_e_floats,
    point_mass_velocity,
    s_rate,
    s_term,
    unicycle_velocity,
    virtual_control,
    virtual_control_rate,
    wrap,
)
from zswarm.agent.law.potential import omega, omega_rate

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)
BoolArray = NDArray[np.bool_]  # an adjacency

_SAFE = np.array([1.0, 0.0])


def _pairs(q: FloatArray, l: FloatArray, adjacency: BoolArray) -> tuple[FloatArray, FloatArray]:
    """q_ij and l_ij for all ordered pairs, with non-neighbour pairs replaced by a harmless value."""
    q = np.asarray(q, dtype=np.float64)
    q_ij = q[:, None, :] - q[None, :, :]
    mask = adjacency[..., None]
    return np.where(mask, q_ij, _SAFE), np.where(mask, l, _SAFE)


def _neighbour_sums(mask: BoolArray, terms: FloatArray) -> FloatArray:
    """sum_{j in N_i} of the (N, N, ...) pair terms, over the pairs ``mask`` (the adjacency, broadcast) holds."""
    total: FloatArray = np.where(mask, terms, 0.0).sum(axis=1)
    return total


def omega_sums(q: FloatArray, l: FloatArray, adjacency: BoolArray, gains: Gains) -> FloatArray:
    """O_i = sum_{j in N_i} Omega_ij for all robots, shape (N, 2)."""
    q_ij, l_ij = _pairs(q, l, adjacency)
    return _neighbour_sums(adjacency[..., None], omega(q_ij, l_ij, gains.delta, gains.k))


def omega_sum_rates(
    q: FloatArray, qdot: FloatArray, l: FloatArray, ldot: FloatArray, adjacency: BoolArray, gains: Gains
) -> FloatArray:
    """dO_i/dt for all robots, shape (N, 2)."""
    q_ij, l_ij = _pairs(q, l, adjacency)
    qdot = np.asarray(qdot, dtype=np.float64)
    qdot_ij = qdot[:, None, :] - qdot[None, :, :]
    rate = omega_rate(q_ij, l_ij, qdot_ij, np.where(adjacency[..., None], ldot, 0.0), gains.delta, gains.k)
    return _neighbour_sums(adjacency[..., None], rate)


def point_mass_swarm(q: FloatArray, l: FloatArray, adjacency: BoolArray, u_d: FloatArray, gains: Gains) -> FloatArray:
    """Closed loop (12): q_dot_i = -C O_i + u_d for all robots, shape (N, 2)."""
    return point_mass_velocity(omega_sums(q, l, adjacency, gains), u_d, gains)


@dataclass(frozen=True)
class SwarmUnicycle:
    """The unicycle law (23)-(31) evaluated for every robot (arrays of length N)."""

    v: FloatArray
    r: FloatArray
    alpha: FloatArray
    alpha_dot: FloatArray
    theta_e: FloatArray
    omega_sum: FloatArray
    omega_sum_rate: FloatArray
    s: float
    s_dot: float


def unicycle_swarm(
    q: FloatArray,
    theta: FloatArray,
    l: FloatArray,
    ldot: FloatArray,
    adjacency: BoolArray,
    u_d: FloatArray,
    u_d_dot: FloatArray,
    gains: Gains,
    *,
    velocity: FloatArray | None = None,
) -> SwarmUnicycle:
    """All robots' (v, r) with the analytic alpha_dot.

    ``velocity`` (N, 2) is the robots' actual q_dot; by default the commanded v (cos theta, sin theta),
    i.e. the ideal closed loop of the paper. Pass the wheel-limited one for robots with limits.
    """
    o = omega_sums(q, l, adjacency, gains)
    s = global_s(s_term(o))
    alpha, v = virtual_control(o, s, u_d, gains)
    qdot = unicycle_velocity(theta, v) if velocity is None else velocity
    o_dot = omega_sum_rates(q, qdot, l, ldot, adjacency, gains)
    s_dot = global_s_rate(s, s_rate(o, o_dot))
    alpha_dot = virtual_control_rate(o, o_dot, s, s_dot, u_d, u_d_dot, gains)
    r, theta_e = heading_rate(theta, alpha, v, alpha_dot, o, gains)
    return SwarmUnicycle(v, r, alpha, alpha_dot, theta_e, o, o_dot, s, s_dot)


class PairLaw:
    """:func:`unicycle_swarm` for one graph, on its edge list instead of (N, N) masked arrays.

    The same formulas -- (9) and its rate with the gain f of :class:`zswarm.agent.law.command._Pairs`,
    S and dS/dt of (23), (24), (27), (29), the analytic alpha_dot and (31), the angle wrap and (20) being
    :mod:`zswarm.agent.law.control`'s -- written with one numpy operation per term over the P directed edges and
    the N robots: for a handful of robots a call is dominated by the count of numpy calls, and this one makes ~5x
    fewer. The agents' swarm model (:mod:`zswarm.agent.swarm_model`) runs it every tick: :meth:`floats` up to
    ``FLOATS_UP_TO`` edges, the numpy :meth:`__call__` beyond (a complete graph of 8 robots has 56). Both agree
    with :func:`unicycle_swarm` to 1e-12 (``tests/agent/test_swarm_model.py``; on part of a graph,
    ``tests/agent/test_predictor.py``). Offsets standing still (eta constant) skip the beta_l rate terms.
    """

    def __init__(self, adjacency: BoolArray, gains: Gains) -> None:
        self.i, self.j = np.nonzero(adjacency)
        self.edges = list(zip(self.i.tolist(), self.j.tolist(), strict=True))
        self.rows = sorted(set(self.i.tolist()))  # the robots with edges: those the law gives a command
        self.involved = sorted(set(self.rows) | set(self.j.tolist()))
        self.n = adjacency.shape[0]
        self.gains = gains
        self._offsets_of: FloatArray | None = None  # (floats) the offsets array the edges' offsets were taken from
        self._edge_offsets: list[list[float]] = []

    def __call__(self, q: FloatArray, theta: FloatArray, v_actual: FloatArray, l: FloatArray,
                 ldot: FloatArray | None, u_d: FloatArray, u_d_dot: FloatArray,
                 s_extra: tuple[float, float] = (0.0, 0.0)) -> tuple[FloatArray, ...]:
        """(v, r, O (N, 2), dO/dt (N, 2)) of every robot; ``v_actual`` is each robot's actual speed along its
        heading (its q_dot), ``l``/``ldot`` the (N, N, 2) offsets and their rate (None: standing still).
        ``s_extra``: (sum of |O_j|^2, sum of their rates) of robots whose O this graph does not compute (a
        robot without edges here has O = 0), added in S and dS/dt (23), (29)."""
        g, i, j, n = self.gains, self.i, self.j, self.n
        dk, k = g.delta * g.k, g.k
        cos, sin = np.cos(theta), np.sin(theta)
        vx, vy = v_actual * cos, v_actual * sin
        qx, qy = q[i, 0] - q[j, 0], q[i, 1] - q[j, 1]
        lx, ly = l[i, j, 0], l[i, j, 1]
        beta, beta_l = 0.5 * (qx * qx + qy * qy), 0.5 * (lx * lx + ly * ly)
        bk = beta**k
        bl_2k, b_k1, b_mk1 = beta_l ** (-2.0 * k), bk / beta, 1.0 / (bk * beta)
        one_f = 1.0 + dk * (bl_2k * b_k1 - b_mk1)
        ox = np.bincount(i, one_f * qx - lx, n)
        oy = np.bincount(i, one_f * qy - ly, n)
        dqx, dqy = vx[i] - vx[j], vy[i] - vy[j]
        df_dbeta = ((dk * (k - 1.0)) * bl_2k * b_k1 + (dk * (k + 1.0)) * b_mk1) / beta
        h = df_dbeta * (qx * dqx + qy * dqy)
        rx, ry = one_f * dqx + h * qx, one_f * dqy + h * qy
        if ldot is not None:
            dlx, dly = ldot[i, j, 0], ldot[i, j, 1]
            h_l = (2.0 * dk * k) * bl_2k / beta_l * b_k1 * (lx * dlx + ly * dly)
            rx, ry = rx - h_l * qx - dlx, ry - h_l * qy - dly
        odx, ody = np.bincount(i, rx, n), np.bincount(i, ry, n)
        s = math.sqrt(1.0 + math.fsum((ox * ox + oy * oy).tolist()) + s_extra[0])
        s_dot = (math.fsum((2.0 * (ox * odx + oy * ody)).tolist()) + s_extra[1]) / (2.0 * s)
        ux, uy, dux, duy = float(u_d[0]), float(u_d[1]), float(u_d_dot[0]), float(u_d_dot[1])
        speed = math.hypot(ux, uy)
        speed_dot = (ux * dux + uy * duy) / speed
        c1, c2 = g.c
        a, b = -c1 * speed * ox + s * ux, -c2 * speed * oy + s * uy
        alpha, v = np.arctan2(b, a), np.hypot(a, b)
        da = -c1 * (speed_dot * ox + speed * odx) + s_dot * ux + s * dux
        db = -c2 * (speed_dot * oy + speed * ody) + s_dot * uy + s * duy
        alpha_dot = (a * db - b * da) / (a * a + b * b)
        theta_e = wrap(theta - alpha)
        lx, ly = lambda_over_theta_e(theta_e, alpha, v)
        r = alpha_dot - g.d * theta_e - (ox * lx + oy * ly)
        return v, r, np.column_stack([ox, oy]), np.column_stack([odx, ody])

    def floats(self, q: FloatArray, theta: FloatArray, v_actual: FloatArray, l: FloatArray, ldot: FloatArray | None,
               u_d: FloatArray, u_d_dot: FloatArray,
               s_extra: tuple[float, float] = (0.0, 0.0)) -> tuple[FloatArray, ...]:
        """:meth:`__call__` in plain floats, edge by edge: for a few dozen edges ~10x cheaper than numpy, whose
        per-call cost dominates there; the same formulas term by term. Only the robots with edges get a command
        (the others' v, r and O are 0: no term of theirs is computed), and the edges' offsets are taken from
        ``l`` once while the same array is passed (the swarm model keeps one while eta stands still)."""
        g, n = self.gains, self.n
        dk, k, d = g.delta * g.k, g.k, g.d
        c1, c2 = g.c
        xs, ys, th, vs = q[:, 0].tolist(), q[:, 1].tolist(), theta.tolist(), v_actual.tolist()
        vx, vy = [0.0] * n, [0.0] * n
        for m in self.involved:
            vx[m], vy[m] = vs[m] * math.cos(th[m]), vs[m] * math.sin(th[m])
        ox, oy, odx, ody = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
        if l is not self._offsets_of:
            self._offsets_of, self._edge_offsets = l, l[self.i, self.j].tolist()
        ldt = ldot[self.i, self.j].tolist() if ldot is not None else None
        for e, (i, j) in enumerate(self.edges):
            qx, qy = xs[i] - xs[j], ys[i] - ys[j]
            lx, ly = self._edge_offsets[e]
            beta, beta_l = 0.5 * (qx * qx + qy * qy), 0.5 * (lx * lx + ly * ly)
            bk = beta**k
            bl_2k, b_k1, b_mk1 = beta_l ** (-2.0 * k), bk / beta, 1.0 / (bk * beta)
            one_f = 1.0 + dk * (bl_2k * b_k1 - b_mk1)
            ox[i] += one_f * qx - lx
            oy[i] += one_f * qy - ly
            dqx, dqy = vx[i] - vx[j], vy[i] - vy[j]
            h = ((dk * (k - 1.0)) * bl_2k * b_k1 + (dk * (k + 1.0)) * b_mk1) / beta * (qx * dqx + qy * dqy)
            rx, ry = one_f * dqx + h * qx, one_f * dqy + h * qy
            if ldt is not None:
                dlx, dly = ldt[e]
                h_l = (2.0 * dk * k) * bl_2k / beta_l * b_k1 * (lx * dlx + ly * dly)
                rx, ry = rx - h_l * qx - dlx, ry - h_l * qy - dly
            odx[i] += rx
            ody[i] += ry
        rows = self.rows
        s = math.sqrt(1.0 + math.fsum(ox[i] * ox[i] + oy[i] * oy[i] for i in rows) + s_extra[0])
        s_dot = (math.fsum(2.0 * (ox[i] * odx[i] + oy[i] * ody[i]) for i in rows) + s_extra[1]) / (2.0 * s)
        ux, uy, dux, duy = float(u_d[0]), float(u_d[1]), float(u_d_dot[0]), float(u_d_dot[1])
        speed = math.hypot(ux, uy)
        speed_dot = (ux * dux + uy * duy) / speed
        v_out, r_out = [0.0] * n, [0.0] * n
        for i in rows:
            a, b = -c1 * speed * ox[i] + s * ux, -c2 * speed * oy[i] + s * uy
            alpha, v = math.atan2(b, a), math.hypot(a, b)
            da = -c1 * (speed_dot * ox[i] + speed * odx[i]) + s_dot * ux + s * dux
            db = -c2 * (speed_dot * oy[i] + speed * ody[i]) + s_dot * uy + s * duy
            alpha_dot = (a * db - b * da) / (a * a + b * b)
            theta_e = wrap(th[i] - alpha)
            lx, ly = lambda_over_theta_e_floats(theta_e, alpha, v)
            v_out[i], r_out[i] = v, alpha_dot - d * theta_e - (ox[i] * lx + oy[i] * ly)
        return (np.array(v_out), np.array(r_out), np.column_stack([ox, oy]), np.column_stack([odx, ody]))
