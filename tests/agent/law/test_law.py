"""The unicycle and point-mass laws: the fused per-agent form == the vectorised one row by row, their shared
pieces (the angle wrap, Lambda / theta_e) in floats == in arrays, shared S, alpha_dot, Lyapunov (33)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zswarm.agent.law.closed_loop import MissionFunctions, point_mass_rhs, split_state, unicycle_rhs
from zswarm.agent.law.command import unicycle_command
from zswarm.agent.law.control import (
    TWO_PI,
    Gains,
    global_s,
    lambda_over_theta_e,
    lambda_over_theta_e_floats,
    s_rate,
    s_term,
    unicycle_velocity,
    virtual_control,
    virtual_control_rate,
    wrap,
)
from zswarm.agent.law.formation import Formation
from zswarm.agent.law.swarm import omega_sums, unicycle_swarm

CIRCULAR = MissionFunctions(
    u_d=lambda t: np.array([np.sin(0.5 * t), np.cos(0.5 * t)]),
    u_d_dot=lambda t: 0.5 * np.array([np.cos(0.5 * t), -np.sin(0.5 * t)]),
    eta_f=lambda t: np.array([0.0]),
)
Q0 = np.array([[0.10, 0.20], [-0.30, 0.15], [-0.05, -0.35], [0.30, -0.10]])
THETA0 = np.array([0.30, -0.20, 0.45, -0.40])


def _random_state(rng, formation: Formation, sampler):
    n, m = formation.n_robots, formation.n_eta
    return sampler(rng, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 1, m), rng.normal(size=m)


def _agents_commands(q, theta, l, ldot, formation: Formation, u_d, u_d_dot, gains: Gains, measured=None):
    """Every agent's fused command from what it knows: its neighbours' positions, velocities and offsets, and the
    |O_j|^2 and d|O_j|^2/dt every other agent shares -- each formed as the agents form it, by their own commands
    (|O_i|^2 needs nothing shared, v_i needs S, d|O_i|^2/dt the neighbours' velocities too). ``measured``: the
    robots' actual velocities (N, 2), as an agent passes its own; by default each moves as commanded."""
    n = formation.n_robots
    nbs = [formation.graph.neighbours(i) for i in range(n)]

    def commands(terms, rates, velocities):
        return [unicycle_command(q[i], theta[i], q[nbs[i]], velocities[nbs[i]], l[i, nbs[i]], ldot[i, nbs[i]],
                                 np.delete(terms, i), np.delete(rates, i), u_d, u_d_dot, gains,
                                 own_velocity=None if measured is None else measured[i]) for i in range(n)]

    nothing = np.zeros(n)
    terms = np.array([c.s_term for c in commands(nothing, nothing, np.zeros((n, 2)))])
    velocities = measured if measured is not None else unicycle_velocity(
        theta, np.array([c.v for c in commands(terms, nothing, np.zeros((n, 2)))]))
    rates = np.array([c.s_rate for c in commands(terms, nothing, velocities)])
    return commands(terms, rates, velocities), terms, rates


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("which", ["paper", "vector"])
@pytest.mark.parametrize("measured", [False, True])
def test_the_fused_command_is_the_vectorised_law_row_by_row(seed, which, measured, request,
                                                            positions_sampler) -> None:
    """unicycle_command (what an agent runs) against unicycle_swarm (what the reference integrates), every
    output: the shared terms, S and dS/dt, O_i and its rate, v, alpha, the analytic alpha_dot, theta_e, r --
    moving offsets, a changing u_d, the robots moving as commanded or at measured velocities."""
    formation: Formation = request.getfixturevalue(f"{which}_formation")
    gains: Gains = request.getfixturevalue(f"{which}_gains")
    rng = np.random.default_rng(seed)
    q, theta, eta, eta_dot = _random_state(rng, formation, positions_sampler)
    u_d, u_d_dot = rng.normal(size=2) + [0.5, 0], rng.normal(size=2)
    l, ldot, adj = formation.offsets(eta), formation.offsets_rate(eta, eta_dot), formation.graph.adjacency
    velocity = rng.normal(size=(formation.n_robots, 2)) if measured else None
    swarm = unicycle_swarm(q, theta, l, ldot, adj, u_d, u_d_dot, gains, velocity=velocity)
    cmds, terms, rates = _agents_commands(q, theta, l, ldot, formation, u_d, u_d_dot, gains, velocity)

    np.testing.assert_allclose(terms, s_term(swarm.omega_sum), rtol=1e-12)
    np.testing.assert_allclose(rates, s_rate(swarm.omega_sum, swarm.omega_sum_rate), rtol=1e-12, atol=1e-12)
    for i, cmd in enumerate(cmds):
        assert cmd.s_term == terms[i] and cmd.s_rate == rates[i]  # what it shares is what it used
        assert cmd.s == pytest.approx(swarm.s, rel=1e-14)
        assert cmd.s_dot == pytest.approx(swarm.s_dot, rel=1e-12, abs=1e-12)
        for name in ("v", "r", "alpha", "alpha_dot", "theta_e"):
            assert getattr(cmd, name) == pytest.approx(getattr(swarm, name)[i], rel=1e-12, abs=1e-12), name
        np.testing.assert_allclose(cmd.omega_sum, swarm.omega_sum[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cmd.omega_sum_rate, swarm.omega_sum_rate[i], rtol=1e-12, atol=1e-12)
    assert len({cmd.s for cmd in cmds}) == 1  # every agent forms bit for bit the same S from the shared terms: fsum


def test_an_alpha_dot_given_to_the_command_replaces_the_analytic_one_in_r(paper_formation, paper_gains) -> None:
    l, nb = paper_formation.offsets([0.0]), [1, 2, 3]
    args = (Q0[0], THETA0[0], Q0[nb], np.zeros((3, 2)), l[0, nb], np.zeros((3, 2)), [0.1] * 3, [0.0] * 3,
            np.array([1.0, 0.2]), np.array([0.0, 0.1]), paper_gains)
    analytic, given = unicycle_command(*args), unicycle_command(*args, alpha_dot=0.25)
    assert given.alpha_dot == 0.25 and given.v == analytic.v and given.theta_e == analytic.theta_e
    assert given.r == pytest.approx(analytic.r + 0.25 - analytic.alpha_dot, rel=1e-14, abs=1e-14)


def test_every_agent_forms_the_same_s(positions_sampler) -> None:
    rng = np.random.default_rng(3)
    terms = rng.uniform(0, 10, 64) * 10.0 ** rng.integers(-8, 8, 64)
    values = {global_s(np.append(np.delete(terms, i), terms[i])) for i in range(64)}
    values |= {global_s(rng.permutation(terms)) for _ in range(20)}
    assert len(values) == 1


def test_lambda_over_theta_e_is_exact_at_zero_and_matches_the_quotient() -> None:
    alpha, v = 0.7, 2.0
    at_zero = [-v * np.sin(alpha), v * np.cos(alpha)]
    np.testing.assert_allclose(lambda_over_theta_e(0.0, alpha, v), at_zero, atol=0)
    np.testing.assert_allclose(lambda_over_theta_e_floats(0.0, alpha, v), at_zero, atol=0)
    for x in [1e-9, 1e-4, 0.3, -1.2, 3.0]:
        lam = v * np.array([(np.cos(x) - 1) * np.cos(alpha) - np.sin(x) * np.sin(alpha),
                            np.sin(x) * np.cos(alpha) + (np.cos(x) - 1) * np.sin(alpha)])
        np.testing.assert_allclose(lambda_over_theta_e(x, alpha, v), lam / x, rtol=1e-7, atol=1e-12)
        np.testing.assert_allclose(lambda_over_theta_e_floats(x, alpha, v), lam / x, rtol=1e-7, atol=1e-12)


def test_lambda_over_theta_e_in_floats_is_the_array_form() -> None:
    """The float form (the fused command's, PairLaw.floats') and the numpy one (unicycle_swarm's, PairLaw's)."""
    rng = np.random.default_rng(11)
    theta_e = np.concatenate([rng.uniform(-np.pi, np.pi, 2000), rng.normal(0.0, 1e-6, 200),
                              [0.0, -0.0, 5e-324, -np.pi, np.nextafter(np.pi, 0.0)]])
    alpha, v = rng.uniform(-np.pi, np.pi, theta_e.size), rng.uniform(0.0, 10.0, theta_e.size)
    lx, ly = lambda_over_theta_e(theta_e, alpha, v)
    floats = np.array([lambda_over_theta_e_floats(*x) for x in zip(theta_e.tolist(), alpha.tolist(), v.tolist(),
                                                                    strict=True)])
    np.testing.assert_allclose(floats, np.column_stack([lx, ly]), rtol=1e-13, atol=1e-14)


def test_the_one_angle_wrap_gives_the_same_bits_for_floats_and_arrays() -> None:
    """wrap: [-pi, pi), a float for a float (the agent's hot path), an array for an array, the same bits, and the
    numpy floored modulo it always was."""
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.uniform(-50.0, 50.0, 20000), rng.normal(-np.pi, 1e-12, 100), rng.normal(np.pi, 1e-12, 100),
                        [0.0, -0.0, np.pi, -np.pi, 3 * np.pi, -3 * np.pi, TWO_PI, 1e300, -1e300, 5e-324]])
    arrays = wrap(x)
    floats = np.array([wrap(float(a)) for a in x])
    assert isinstance(wrap(0.5), float) and isinstance(arrays, np.ndarray)
    assert arrays.tobytes() == floats.tobytes() == (np.mod(x + np.pi, 2 * np.pi) - np.pi).tobytes()
    assert wrap(np.pi) == -np.pi and wrap(-np.pi) == -np.pi and wrap(0.0) == 0.0
    assert wrap(np.float64(3 * np.pi)) == -np.pi
    inside = np.abs(x + np.pi) > 1e-9  # (at the cut itself rounding may give pi: the float just below -pi does)
    assert np.all((-np.pi <= arrays[inside]) & (arrays[inside] < np.pi))
    small = np.abs(x) < 100.0  # the same angle (2 pi as a float is not quite 2 pi: not for 1e300)
    np.testing.assert_allclose(np.cos(arrays[small]), np.cos(x[small]), atol=1e-12)
    np.testing.assert_allclose(np.sin(arrays[small]), np.sin(x[small]), atol=1e-12)


def _alpha_of_state(t, x, formation, gains, mission):
    q, _, eta, _ = split_state(x, formation.n_robots, formation.n_eta, unicycle=True)
    o = omega_sums(q, formation.offsets(eta), formation.graph.adjacency, gains)
    return virtual_control(o, global_s(s_term(o)), mission.u_d(t), gains)[0]


@pytest.mark.parametrize("seed", range(6))
def test_analytic_alpha_dot_matches_a_fine_finite_difference_along_the_flow(
    seed, vector_formation, vector_gains, positions_sampler
) -> None:
    rng = np.random.default_rng(seed)
    mission = MissionFunctions(CIRCULAR.u_d, CIRCULAR.u_d_dot, lambda t: np.array([1.0, 0.5, 1.0]))
    q, theta, eta, _ = _random_state(rng, vector_formation, positions_sampler)
    x = np.concatenate([q.ravel(), theta, eta])
    t = float(rng.uniform(0, 10))
    f = unicycle_rhs(t, x, vector_formation, vector_gains, mission)
    h = 1e-6
    fd = (_alpha_of_state(t + h, x + h * f, vector_formation, vector_gains, mission)
          - _alpha_of_state(t - h, x - h * f, vector_formation, vector_gains, mission)) / (2 * h)
    eta_dot = f[-3:]
    law = unicycle_swarm(q, theta, vector_formation.offsets(eta), vector_formation.offsets_rate(eta, eta_dot),
                         vector_formation.graph.adjacency, mission.u_d(t), mission.u_d_dot(t), vector_gains)
    np.testing.assert_allclose(law.alpha_dot, fd, rtol=1e-6, atol=1e-6)


def _lyapunov_along(sol, formation, gains, mission, yardsticks):
    values, rates = [], []
    for t, x in zip(sol.t, sol.y.T, strict=True):
        q, theta, eta, _ = split_state(x, formation.n_robots, formation.n_eta, unicycle=True)
        l, adj = formation.offsets(eta), formation.graph.adjacency
        law = unicycle_swarm(q, theta, l, np.zeros_like(l), adj, mission.u_d(t), mission.u_d_dot(t), gains)
        values.append(yardsticks.unicycle_lyapunov(q, law.theta_e, l, adj, gains))
        # (34) with eta constant: dV/dt = -2 (|u_d| sum O^T C O + sum d theta_e^2) / (1 + sum(phi + theta_e^2))
        denom = 1 + yardsticks.potentials(q, l, adj, gains).sum() + np.sum(law.theta_e**2)
        num = np.linalg.norm(mission.u_d(t)) * np.sum(gains.c_vec * law.omega_sum**2) + gains.d * np.sum(law.theta_e**2)
        rates.append(-2 * num / denom)
    return np.array(values), np.array(rates)


def test_lyapunov_33_decreases_along_the_unicycle_closed_loop(paper_formation, paper_gains, yardsticks) -> None:
    x0 = np.concatenate([Q0.ravel(), THETA0, [0.0]])
    sol = solve_ivp(unicycle_rhs, (0, 12), x0, args=(paper_formation, paper_gains, CIRCULAR),
                    method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True, t_eval=np.linspace(0, 12, 1201))
    assert sol.success
    v, dv = _lyapunov_along(sol, paper_formation, paper_gains, CIRCULAR, yardsticks)
    assert np.all(np.diff(v) < 1e-12), f"V increased by up to {np.diff(v).max():.3g}"
    assert v[-1] < 0.5 * v[0]
    # and its rate along the solution is (34): check by a central difference of V(t)
    fd = np.gradient(v, sol.t, edge_order=2)
    np.testing.assert_allclose(fd[5:-5], dv[5:-5], rtol=2e-3, atol=2e-4)


def test_point_mass_potential_decreases_with_constant_eta(paper_formation, paper_gains, yardsticks) -> None:
    mission = MissionFunctions(lambda t: np.array([1.0, 0.2]), lambda t: np.zeros(2), lambda t: np.array([1.0]))
    x0 = np.concatenate([Q0.ravel(), [1.0]])
    sol = solve_ivp(point_mass_rhs, (0, 10), x0, args=(paper_formation, paper_gains, mission),
                    method="DOP853", rtol=1e-10, atol=1e-12, t_eval=np.linspace(0, 10, 501))
    phi = [yardsticks.potentials(x[:8].reshape(4, 2), paper_formation.offsets(x[8:]), paper_formation.graph.adjacency,
                      paper_gains).sum() for x in sol.y.T]
    assert np.all(np.diff(phi) < 1e-10)
    o = omega_sums(sol.y[:8, -1].reshape(4, 2), paper_formation.offsets([1.0]), paper_formation.graph.adjacency,
                   paper_gains)
    assert np.abs(o).max() < 1e-6


def test_virtual_control_rate_uses_u_d_derivative() -> None:
    gains = Gains()
    o, o_dot = np.array([0.2, -0.1]), np.zeros(2)
    u = lambda t: np.array([np.cos(t), np.sin(t)])  # noqa: E731
    h = 1e-6
    fd = (virtual_control(o, 1.5, u(h), gains)[0] - virtual_control(o, 1.5, u(-h), gains)[0]) / (2 * h)
    assert virtual_control_rate(o, o_dot, 1.5, 0.0, u(0), np.array([0.0, 1.0]), gains) == pytest.approx(fd, rel=1e-7)
