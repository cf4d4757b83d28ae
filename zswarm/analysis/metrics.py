"""Run metrics shared by the reference and every networked run (definitions: ``docs/control-law.md``).

All take sampled arrays (t (T,), q (T, N, 2), eta (T, m), theta (T, N)) and the scenario, so a
recording of a real run is measured by exactly the same code as the ideal one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from zswarm.agent.law.control import wrap
from zswarm.agent.law.formation import formation_error
from zswarm.scenarios.model import Scenario

SETTLE_THRESHOLD = 1e-2  # m


def nondecreasing(a: np.ndarray, chunk: int = 1 << 16) -> bool:
    """Whether ``a`` (1-D) never decreases, ``chunk`` values at a time (each chunk's first against the one before's
    last), so a mapped log of hours is checked without an array of its differences."""
    return all(bool((np.diff(a[s:s + chunk + 1]) >= 0).all()) for s in range(0, len(a), chunk))


def formation_errors(scenario: Scenario, q: np.ndarray, eta: np.ndarray) -> np.ndarray:
    f = scenario.formation
    return np.array([formation_error(q[k], f.offsets(eta[k]), f.graph.adjacency) for k in range(len(q))])


def closest_approach(q: np.ndarray, cells: int = 1 << 20) -> tuple[int, int, int, float]:
    """The smallest distance between two robots over a run (q (T, N, 2)): (sample, i, j, distance), the first
    sample where it occurs, i < j (0-based). Computed ``cells`` pair-samples at a time, so a run of hours
    needs no array of every pair at every sample (with its temporaries, gigabytes an hour at 16 robots)."""
    n = q.shape[1]
    if n < 2 or len(q) == 0:
        raise ValueError(f"closest approach of {n} robots over {len(q)} samples: needs two robots and a sample")
    iu = np.triu_indices(n, 1)
    step = max(1, cells // len(iu[0]))
    best = (0, 0, 0, np.inf)
    for start in range(0, len(q), step):
        chunk = q[start:start + step]
        dist = np.linalg.norm(chunk[:, iu[0]] - chunk[:, iu[1]], axis=-1)
        k, p = np.unravel_index(int(np.argmin(dist)), dist.shape)
        if np.isnan(dist[k, p]):  # (a missing position: as one argmin over everything, the first NaN)
            return start + int(k), int(iu[0][p]), int(iu[1][p]), float("nan")
        if dist[k, p] < best[3]:  # (strictly: the first sample of the smallest, as one argmin over all)
            best = (start + int(k), int(iu[0][p]), int(iu[1][p]), float(dist[k, p]))
    return best


def settle_time_to_end(t: np.ndarray, e: np.ndarray, threshold: float = SETTLE_THRESHOLD) -> float | None:
    """The time after which the formation error stays below ``threshold`` to the end of the run (the
    summary's ``settle_time``): just after the last sample at or above it; None if the last one is."""
    above = np.flatnonzero(e >= threshold)
    if len(above) == 0:
        return float(t[0])
    if above[-1] == len(e) - 1:
        return None
    return float(t[above[-1] + 1])


def theta_d_of(scenario: Scenario, t: np.ndarray) -> np.ndarray:
    u = np.array([scenario.u_d.at(float(x)) for x in t])
    return np.arctan2(u[:, 1], u[:, 0])


def summarise(
    scenario: Scenario,
    t: np.ndarray,
    q: np.ndarray,
    eta: np.ndarray,
    theta: np.ndarray | None,
    saturated: np.ndarray,
) -> dict[str, Any]:
    e = formation_errors(scenario, q, eta)
    k, i, j, closest = closest_approach(q)
    dt = np.diff(t, append=t[-1])
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "model": scenario.model,
        "n_robots": scenario.n_robots,
        "duration": float(t[-1]),
        "min_distance": closest,
        "min_distance_time": float(t[k]),
        "min_distance_pair": [i + 1, j + 1],
        "body_clearance": closest - 2 * scenario.robot.body_radius,
        "final_formation_error": float(e[-1]),
        "settle_time": settle_time_to_end(t, e),
        "settle_threshold": SETTLE_THRESHOLD,
        "eta_final": eta[-1].tolist(),
        "eta_f_final": scenario.schedule.at(float(t[-1])).tolist(),
        "saturated_time": float(np.sum(dt[np.any(saturated, axis=1)])),
    }
    if theta is not None:
        heading_error = wrap(theta - theta_d_of(scenario, t)[:, None])
        summary["final_heading_error_max"] = float(np.max(np.abs(heading_error[-1])))
    return summary
