"""A converged integration of the centralised closed loop (the paper's ideal system).

scipy's DOP853 with rtol 1e-10 / atol 1e-12, restarted at every eta_f switch so no step straddles a
discontinuity of the right-hand side, sampled every 0.01 s. ``robot_limits`` adds the scenario robot's
wheel speed limit (both wheels scaled together) and its first-order motor lag.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from tqdm import tqdm

from zswarm.agent.law.closed_loop import limited_unicycle_rhs, point_mass_rhs, split_state, unicycle_rhs
from zswarm.agent.law.control import eta_rate, point_mass_velocity
from zswarm.agent.law.swarm import omega_sums, unicycle_swarm
from zswarm.errors import ZswarmError
from zswarm.robot.kinematics import body_to_wheels, saturate_wheels, wheels_to_body
from zswarm.scenarios.model import Scenario

SAMPLE_DT = 0.01
RTOL, ATOL = 1e-10, 1e-12
METHOD = "DOP853"


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Sampled closed loop. Arrays are indexed by sample first; robots are 0-based here."""

    t: np.ndarray  # (T,)
    q: np.ndarray  # (T, N, 2)
    theta: np.ndarray | None  # (T, N)
    eta: np.ndarray  # (T, m)
    v: np.ndarray  # (T, N) actual linear speed (|u_i| for point mass)
    r: np.ndarray  # (T, N) actual turn rate (zeros for point mass)
    u: np.ndarray  # (T, N, 2) actual velocity q_dot
    v_cmd: np.ndarray  # (T, N) commanded by the law
    r_cmd: np.ndarray  # (T, N)
    saturated: np.ndarray  # (T, N) the command exceeds the robot's wheel speed limit
    nfev: int = 0


def _rhs(scenario: Scenario, robot_limits: bool):
    f, g, mission = scenario.formation, scenario.gains, scenario.mission()
    if not scenario.unicycle:
        return lambda t, x: point_mass_rhs(t, x, f, g, mission)
    if not robot_limits:
        return lambda t, x: unicycle_rhs(t, x, f, g, mission)
    robot = scenario.robot
    return lambda t, x: limited_unicycle_rhs(
        t, x, f, g, mission, robot.geometry, robot.wheel_speed_limit, robot.motor_time_constant)


def initial_state(scenario: Scenario, robot_limits: bool) -> np.ndarray:
    parts = [scenario.initial_positions.ravel()]
    if scenario.unicycle:
        parts.append(scenario.initial_headings)
    parts.append(scenario.eta0)
    if scenario.unicycle and robot_limits:
        parts.append(np.zeros(2 * scenario.n_robots))  # robots start at rest
    return np.concatenate(parts)


def sample_count(duration: float) -> int:
    """How many samples, ``SAMPLE_DT`` apart from 0, a run of ``duration`` s has (its end the last)."""
    return max(math.ceil((duration + SAMPLE_DT / 2) / SAMPLE_DT), 0)


def sample_times(duration: float, start: int = 0, count: int | None = None) -> np.ndarray:
    """The sample times of a run of ``duration`` s, or ``count`` of them from sample ``start`` (the same values a
    chunk at a time)."""
    total = sample_count(duration)
    stop = total if count is None else min(start + count, total)
    return np.round(np.arange(start, stop) * SAMPLE_DT, 10)


def integrate_states(scenario: Scenario, robot_limits: bool = False, progress: bool = False,
                     rtol: float = RTOL, atol: float = ATOL) -> tuple[np.ndarray, np.ndarray, int]:
    """(t (T,), states (T, dim), nfev): the solution sampled every 0.01 s."""
    rhs = _rhs(scenario, robot_limits)
    t_all = sample_times(scenario.duration)
    breaks = sorted({0.0, *scenario.schedule.switch_times(scenario.duration), scenario.duration})
    # progress in chunks of about 1 % of the run, restarted at eta_f switches
    chunk = max(scenario.duration / 100, 0.25)
    edges = sorted({round(e, 10) for e in (*breaks, *np.arange(0.0, scenario.duration, chunk))
                    if e <= scenario.duration})
    x = initial_state(scenario, robot_limits)
    out_t, out_x, nfev = [np.array([0.0])], [x[None, :]], 0
    bar = tqdm(total=scenario.duration, unit="s", desc=f"reference {scenario.name}", disable=not progress,
               bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]")
    try:
        for t0, t1 in itertools.pairwise(edges):
            inside = t_all[(t_all > t0) & (t_all <= t1)]
            t_eval = np.unique(np.append(inside, t1))
            sol = solve_ivp(rhs, (t0, t1), x, method=METHOD, rtol=rtol, atol=atol, t_eval=t_eval)
            if not sol.success:
                raise ZswarmError(f"integration of {scenario.name} failed at t = {sol.t[-1]:.4f}: {sol.message}")
            nfev += sol.nfev
            keep = np.isin(sol.t, inside)
            out_t.append(sol.t[keep])
            out_x.append(sol.y.T[keep])
            x = sol.y[:, -1]
            bar.update(t1 - t0)
    finally:
        bar.close()
    return np.concatenate(out_t), np.concatenate(out_x), nfev


def integrate_reference(scenario: Scenario, robot_limits: bool = False, progress: bool = False) -> Trajectory:
    t, states, nfev = integrate_states(scenario, robot_limits, progress)
    return derive_trajectory(scenario, t, states, robot_limits, nfev)


def derive_trajectory(scenario: Scenario, t: np.ndarray, states: np.ndarray, robot_limits: bool,
                      nfev: int = 0) -> Trajectory:
    """Re-evaluate the law along the states for speeds, commands and saturation."""
    f, g, mission, robot = scenario.formation, scenario.gains, scenario.mission(), scenario.robot
    n, m = f.n_robots, f.n_eta
    T = len(t)
    q = states[:, : 2 * n].reshape(T, n, 2)
    theta = states[:, 2 * n : 3 * n] if scenario.unicycle else None
    eta = states[:, (3 * n if scenario.unicycle else 2 * n) :][:, :m]
    v, r, v_cmd, r_cmd = (np.zeros((T, n)) for _ in range(4))
    u = np.zeros((T, n, 2))
    saturated = np.zeros((T, n), dtype=bool)
    adj = f.graph.adjacency
    for k in range(T):
        tk = float(t[k])
        eta_dot = eta_rate(eta[k], mission.eta_f(tk), g)
        l = f.offsets(eta[k])
        if not scenario.unicycle:
            u[k] = point_mass_velocity(omega_sums(q[k], l, adj, g), mission.u_d(tk), g)
            v[k] = v_cmd[k] = np.linalg.norm(u[k], axis=1)
            saturated[k] = v[k] > robot.top_speed
            continue
        if robot_limits:
            _, th, _, omega = split_state(states[k], n, m, unicycle=True, wheels=True)
            v[k], r[k] = wheels_to_body(omega, robot.geometry)
            vel = np.stack([np.cos(th), np.sin(th)], axis=1) * v[k][:, None]
        else:
            _, th, _, _ = split_state(states[k], n, m, unicycle=True)
            vel = None
        law = unicycle_swarm(q[k], th, l, f.offsets_rate(eta[k], eta_dot), adj, mission.u_d(tk),
                             mission.u_d_dot(tk), g, velocity=vel)
        v_cmd[k], r_cmd[k] = law.v, law.r
        if not robot_limits:
            v[k], r[k] = law.v, law.r
        u[k] = np.stack([np.cos(th), np.sin(th)], axis=1) * v[k][:, None]
        _, saturated[k] = saturate_wheels(body_to_wheels(law.v, law.r, robot.geometry), robot.wheel_speed_limit)
    return Trajectory(t, q, theta, eta, v, r, u, v_cmd, r_cmd, saturated, nfev)
