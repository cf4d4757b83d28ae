"""A launched run's results: the reference's files and figures, plus contacts, missed ticks, exit codes,
and a comparison by shape with the reference run *with robot limits* of the same scenario.

The poses are the world's ground truth (:mod:`zswarm.results.sources`); what the network delivered is
reported beside them (``network``), never used in their place.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from zswarm.analysis import figures
from zswarm.analysis.disturbances import first_settle_time
from zswarm.analysis.metrics import formation_errors, summarise
from zswarm.analysis.outputs import write_scenario, write_summary, write_trajectory_csv
from zswarm.errors import ZswarmError
from zswarm.reference.integrate import sample_times
from zswarm.reference.run import reference_summary
from zswarm.robot.kinematics import body_to_wheels, saturate_wheels
from zswarm.scenarios.model import Scenario

Poses = dict[int, np.ndarray]  # per robot, rows (t, x, y, theta, v, r)


def resample(poses: Poses, n: int, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses (t, x, y, theta, v, r) per robot -> (q (T, N, 2), theta (T, N), speeds (T, N, 2)) on ``t``."""
    q = np.full((len(t), n, 2), np.nan)
    th = np.full((len(t), n), np.nan)
    vr = np.full((len(t), n, 2), np.nan)
    for rid in range(1, n + 1):
        a = np.asarray(poses.get(rid, np.empty((0, 6))), dtype=float).reshape(-1, 6)
        if len(a) < 2:
            continue
        a = a[np.argsort(a[:, 0], kind="stable")]
        stamps = a[:, 0]
        inside = (t >= stamps[0]) & (t <= stamps[-1])
        for k, col in ((0, 1), (1, 2)):
            q[inside, rid - 1, k] = np.interp(t[inside], stamps, a[:, col])
        th[inside, rid - 1] = np.interp(t[inside], stamps, np.unwrap(a[:, 3]))
        vr[inside, rid - 1, 0] = np.interp(t[inside], stamps, a[:, 4])
        vr[inside, rid - 1, 1] = np.interp(t[inside], stamps, a[:, 5])
    return q, th, vr


def compute_results(out: Path, scenario: Scenario, poses: Poses, end_time: float,
                    extra: dict[str, Any], reference: bool = True) -> dict[str, Any]:
    """Results of ``poses`` up to ``end_time``, with ``extra`` (the run's facts) added to the summary as given."""
    n = scenario.n_robots
    t = sample_times(max(end_time, 0.01))
    q, theta, vr = resample(poses, n, t)
    valid = ~np.isnan(q).any(axis=(1, 2)) & ~np.isnan(theta).any(axis=1)
    if not valid.any():
        raise ZswarmError(f"no complete pose set of the {n} robots was recorded; see the logs in {out}/logs")
    t, q, theta, vr = t[valid], q[valid], theta[valid], vr[valid]
    eta = np.array([scenario.schedule.eta_at(scenario.eta0, scenario.gamma, float(x))[0] for x in t])
    eta = eta.reshape(len(t), -1)
    robot = scenario.robot
    _, sat = saturate_wheels(body_to_wheels(vr[..., 0], vr[..., 1], robot.geometry), robot.wheel_speed_limit * 0.999)
    summary = summarise(scenario, t, q, eta, theta, sat)
    summary["saturated_note"] = "time with a wheel at its speed limit (from the world's measured speeds)"
    summary.update(extra)
    e = formation_errors(scenario, q, eta)
    if extra.get("disturbances") is not None:  # when it first settled, not moved by later disturbances
        summary["settle_time_undisturbed"] = first_settle_time(t, e, extra["disturbances"], summary["settle_threshold"])
    curves = {"networked run": (t, e)}
    if reference:
        ref_s = dataclasses.replace(scenario, duration=float(t[-1]))
        from zswarm.reference.integrate import integrate_reference

        ref = integrate_reference(ref_s, robot_limits=True)
        rs = reference_summary(ref_s, ref, robot_limits=True)
        curves["reference with robot limits"] = (ref.t, formation_errors(ref_s, ref.q, ref.eta))
        k = min(len(ref.t), len(t))
        deviation = np.linalg.norm(q[:k] - ref.q[:k], axis=-1)
        centroid = np.linalg.norm(q[:k].mean(axis=1) - ref.q[:k].mean(axis=1), axis=-1)
        summary["comparison"] = {
            "reference": "zswarm reference --robot-limits (continuous, same scenario and duration)",
            "settle_time": {"run": summary["settle_time"], "reference": rs["settle_time"]},
            "min_distance": {"run": summary["min_distance"], "reference": rs["min_distance"]},
            "final_formation_error": {"run": summary["final_formation_error"],
                                      "reference": rs["final_formation_error"]},
            "final_heading_error_max": {"run": summary.get("final_heading_error_max"),
                                        "reference": rs.get("final_heading_error_max")},
            "info_max_position_deviation": float(deviation.max()),
            "info_final_centroid_offset": float(centroid[-1]),
        }
    out.mkdir(parents=True, exist_ok=True)
    write_trajectory_csv(out / "trajectory.csv", scenario, t, q, eta, theta)
    write_summary(out / "summary.json", summary)
    write_scenario(out / "scenario.toml", scenario)
    np.savetxt(out / "formation_error.csv", np.column_stack([t, e]), delimiter=",", header="t,formation_error",
               comments="", fmt="%.10g")
    u = np.stack([np.cos(theta), np.sin(theta)], axis=-1) * vr[..., :1]
    figures.plot_paths(out / "paths.png", scenario, t, q, theta, title=f"{scenario.name}: networked run")
    figures.plot_control(out / "control.png", scenario, t, u, vr[..., 0], vr[..., 1])
    figures.plot_distances(out / "distances.png", scenario, t, q)
    if scenario.unicycle:
        figures.plot_headings(out / "headings.png", scenario, t, theta)
    figures.plot_formation_error(out / "formation_error.png", scenario, curves)
    return summary
