"""A launched run's results: the reference's files and figures, plus contacts, missed ticks, exit codes,
and a comparison by shape with the reference run *with robot limits* of the same scenario.

The poses are the world's ground truth (:mod:`zswarm.results.sources`); what the network delivered is
reported beside them (``network``), never used in their place.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from zswarm.analysis import figures
from zswarm.analysis.disturbances import first_settle_time
from zswarm.analysis.metrics import formation_errors
from zswarm.analysis.outputs import trajectory_header, trajectory_table, write_scenario, write_summary
from zswarm.errors import ZswarmError
from zswarm.reference.integrate import SAMPLE_DT, sample_count, sample_times
from zswarm.reference.run import reference_summary
from zswarm.results.stream import CHUNK, FigureSamples, Resampler, RunMetrics, resample_chunk, scratch
from zswarm.robot.kinematics import body_to_wheels, saturate_wheels
from zswarm.scenarios.model import Scenario

Poses = dict[int, np.ndarray]  # per robot, rows (t, x, y, theta, v, r)
REFERENCE_SPAN = 600.0  # s of a run compared with the reference: integrating it for a day's run would take hours


class _Samples:
    """What the figures and the comparison keep of a run's samples, bounded: the run's (t, e) in a file mapped
    beside the results (unlinked at once: nothing is left behind, whatever ends the process), the first ``span``
    seconds' positions and measures, and the figures' samples."""

    def __init__(self, out: Path, scenario: Scenario, total: int) -> None:
        self.te = scratch(out, (max(total, 1), 2))
        self.n = 0
        self.first_q: list[np.ndarray] = []  # the positions of the samples up to REFERENCE_SPAN
        self.first = RunMetrics(scenario)  # the run's measures up to REFERENCE_SPAN, beside the reference's
        self.figures = FigureSamples(total)

    def add(self, t: np.ndarray, q: np.ndarray, theta: np.ndarray, vr: np.ndarray, e: np.ndarray,
            early: tuple[np.ndarray, np.ndarray]) -> None:
        self.te[self.n:self.n + len(t), 0], self.te[self.n:self.n + len(t), 1] = t, e
        head = int(np.searchsorted(t, REFERENCE_SPAN + 1e-9, side="left"))
        if head:
            self.first_q.append(q[:head].copy())
            eta, sat = early
            self.first.add(t[:head], q[:head], eta[:head], theta[:head], sat[:head], e[:head])
        self.figures.add(t=t, q=q, theta=theta, vr=vr, e=e)
        self.n += len(t)


def _span(end_time: float) -> float:
    """The span the run's samples cover (at least one step past the start)."""
    return max(end_time, SAMPLE_DT)


def _chunks(csv: TextIO, scenario: Scenario, poses: Poses, end_time: float, samples: _Samples, chunk: int,
            metrics: RunMetrics) -> None:
    """Every chunk of the run's samples: resampled, measured, written to ``csv`` (trajectory.csv) and kept as
    :class:`_Samples` keeps them. Samples where a robot's pose is missing are left out."""
    n, robot = scenario.n_robots, scenario.robot
    robots = [Resampler(poses.get(rid, np.empty((0, 6)))) for rid in range(1, n + 1)]
    csv.write(",".join(trajectory_header(scenario)) + "\n")
    for start in range(0, sample_count(_span(end_time)), chunk):
        t = sample_times(_span(end_time), start, chunk)
        q, theta, vr = resample_chunk(robots, t)
        valid = ~np.isnan(q).any(axis=(1, 2)) & ~np.isnan(theta).any(axis=1)
        t, q, theta, vr = t[valid], q[valid], theta[valid], vr[valid]
        if not len(t):
            continue
        eta = np.array([scenario.schedule.eta_at(scenario.eta0, scenario.gamma, float(x))[0] for x in t])
        eta = eta.reshape(len(t), -1)
        _, sat = saturate_wheels(body_to_wheels(vr[..., 0], vr[..., 1], robot.geometry),
                                 robot.wheel_speed_limit * 0.999)
        e = formation_errors(scenario, q, eta)
        metrics.add(t, q, eta, theta, sat, e)
        samples.add(t, q, theta, vr, e, (eta, sat))
        np.savetxt(csv, trajectory_table(t, q, eta, theta), delimiter=",", fmt="%.10g")


def compute_results(out: Path, scenario: Scenario, poses: Poses, end_time: float,
                    extra: dict[str, Any], reference: bool = True, chunk: int = CHUNK) -> dict[str, Any]:
    """Results of ``poses`` up to ``end_time``, with ``extra`` (the run's facts) added to the summary as given.

    A chunk of samples at a time (:mod:`zswarm.results.stream`): what it keeps in memory does not grow with the
    run's length (the figures draw at most ``FIGURE_SAMPLES`` samples of it; the comparison with the reference
    covers the first ``REFERENCE_SPAN`` seconds). Its files are written beside their names and renamed into place
    together at the end: an error or an interrupt leaves the folder as it was."""
    out.mkdir(parents=True, exist_ok=True)
    metrics = RunMetrics(scenario)
    samples = _Samples(out, scenario, sample_count(_span(end_time)))
    tmp = {name: out / f"{name}.tmp" for name in ("trajectory.csv", "formation_error.csv")}
    try:
        with tmp["trajectory.csv"].open("w", encoding="utf-8") as csv:
            _chunks(csv, scenario, poses, end_time, samples, chunk, metrics)
        if not metrics.samples:
            raise ZswarmError(f"no complete pose set of the {scenario.n_robots} robots was recorded; see the logs "
                              f"in {out}/logs")
        t, e = samples.te[:samples.n, 0], samples.te[:samples.n, 1]
        summary = metrics.summary()
        summary["saturated_note"] = "time with a wheel at its speed limit (from the world's measured speeds)"
        summary.update(extra)
        if extra.get("disturbances") is not None:  # when it first settled, not moved by later disturbances
            summary["settle_time_undisturbed"] = first_settle_time(t, e, extra["disturbances"],
                                                                   summary["settle_threshold"])
        np.savetxt(tmp["formation_error.csv"], samples.te[:samples.n], delimiter=",", header="t,formation_error",
                   comments="", fmt="%.10g")
        figs = samples.figures
        curves = {"networked run": (figs.get("t"), figs.get("e"))}
        if reference:
            summary["comparison"] = _comparison(scenario, summary, samples, curves)
        for name, path in tmp.items():
            os.replace(path, out / name)
    finally:
        for path in tmp.values():
            path.unlink(missing_ok=True)
    write_summary(out / "summary.json", summary)
    write_scenario(out / "scenario.toml", scenario)
    _figures(out, scenario, figs, curves)
    return summary


def _comparison(scenario: Scenario, summary: dict[str, Any], samples: _Samples,
                curves: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    """The run against the reference with robot limits, both over the run's first ``REFERENCE_SPAN`` s when it is
    longer (the run's measures there: ``samples.first``); the reference's formation error joins ``curves``."""
    clipped = summary["duration"] > REFERENCE_SPAN
    run = samples.first.summary() if clipped else summary
    ref_s = dataclasses.replace(scenario, duration=float(run["duration"]))
    from zswarm.reference.integrate import integrate_reference

    ref = integrate_reference(ref_s, robot_limits=True)
    rs = reference_summary(ref_s, ref, robot_limits=True)
    curves["reference with robot limits"] = (ref.t, formation_errors(ref_s, ref.q, ref.eta))
    q = np.concatenate(samples.first_q)
    k = min(len(ref.t), len(q))
    deviation = np.linalg.norm(q[:k] - ref.q[:k], axis=-1)
    centroid = np.linalg.norm(q[:k].mean(axis=1) - ref.q[:k].mean(axis=1), axis=-1)
    return {
        "reference": "zswarm reference --robot-limits (continuous, same scenario and duration)" if not clipped else
                     f"zswarm reference --robot-limits (continuous, same scenario; the first {REFERENCE_SPAN:g} s, "
                     "the reference and the run there)",
        "settle_time": {"run": run["settle_time"], "reference": rs["settle_time"]},
        "min_distance": {"run": run["min_distance"], "reference": rs["min_distance"]},
        "final_formation_error": {"run": run["final_formation_error"], "reference": rs["final_formation_error"]},
        "final_heading_error_max": {"run": run.get("final_heading_error_max"),
                                    "reference": rs.get("final_heading_error_max")},
        "info_max_position_deviation": float(deviation.max()),
        "info_final_centroid_offset": float(centroid[-1]),
    }


def _figures(out: Path, scenario: Scenario, figs: FigureSamples,
             curves: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    t, q, theta, vr = figs.get("t"), figs.get("q"), figs.get("theta"), figs.get("vr")
    u = np.stack([np.cos(theta), np.sin(theta)], axis=-1) * vr[..., :1]
    figures.plot_paths(out / "paths.png", scenario, t, q, theta, title=f"{scenario.name}: networked run")
    figures.plot_control(out / "control.png", scenario, t, u, vr[..., 0], vr[..., 1])
    figures.plot_distances(out / "distances.png", scenario, t, q)
    if scenario.unicycle:
        figures.plot_headings(out / "headings.png", scenario, t, theta)
    figures.plot_formation_error(out / "formation_error.png", scenario, curves)
