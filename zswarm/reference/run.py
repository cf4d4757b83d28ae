"""``zswarm reference SCENARIO --out DIR [--robot-limits]``: integrate, measure, write, draw."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from zswarm.analysis import figures
from zswarm.analysis.metrics import formation_errors, summarise
from zswarm.analysis.outputs import write_scenario, write_summary, write_trajectory_csv
from zswarm.reference.integrate import ATOL, METHOD, RTOL, SAMPLE_DT, Trajectory, integrate_reference
from zswarm.scenarios.model import Scenario


def reference_summary(scenario: Scenario, traj: Trajectory, robot_limits: bool) -> dict[str, Any]:
    summary = summarise(scenario, traj.t, traj.q, traj.eta, traj.theta, traj.saturated)
    summary["robot_limits"] = robot_limits
    summary["max_commanded_speed"] = float(abs(traj.v_cmd).max())
    summary["integration"] = {"method": METHOD, "rtol": RTOL, "atol": ATOL, "sample_dt": SAMPLE_DT,
                              "nfev": traj.nfev}
    summary["conditions"] = scenario.check().as_dict()
    return summary


def write_results(out: Path, scenario: Scenario, traj: Trajectory, robot_limits: bool) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    write_trajectory_csv(out / "trajectory.csv", scenario, traj.t, traj.q, traj.eta, traj.theta)
    summary = reference_summary(scenario, traj, robot_limits)
    write_summary(out / "summary.json", summary)
    write_scenario(out / "scenario.toml", scenario)
    figures.plot_paths(out / "paths.png", scenario, traj.t, traj.q, traj.theta)
    figures.plot_control(out / "control.png", scenario, traj.t, traj.u, traj.v, traj.r, traj.v_cmd, traj.r_cmd)
    figures.plot_distances(out / "distances.png", scenario, traj.t, traj.q)
    if traj.theta is not None:
        figures.plot_headings(out / "headings.png", scenario, traj.t, traj.theta)
    label = "reference" + (" with robot limits" if robot_limits else "")
    figures.plot_formation_error(out / "formation_error.png", scenario,
                                 {label: (traj.t, formation_errors(scenario, traj.q, traj.eta))})
    return summary


def run_reference(scenario: Scenario, out: Path, robot_limits: bool = False, progress: bool = True) -> dict[str, Any]:
    traj = integrate_reference(scenario, robot_limits=robot_limits, progress=progress)
    return write_results(out, scenario, traj, robot_limits)


def describe(summary: dict[str, Any], out: Path) -> str:
    settle = summary["settle_time"]
    lines = [
        f"{summary['scenario']} ({summary['model']}, {summary['n_robots']} robots, {summary['duration']:.1f} s"
        f"{', robot limits' if summary['robot_limits'] else ''}):",
        f"  final formation error {summary['final_formation_error']:.3g} m, settled below "
        f"{summary['settle_threshold']:g} m at {'never' if settle is None else f'{settle:.2f} s'}",
        f"  minimum distance {summary['min_distance']:.3f} m at t = {summary['min_distance_time']:.2f} s "
        f"(robots {summary['min_distance_pair'][0]} and {summary['min_distance_pair'][1]})",
        f"  eta -> {summary['eta_final']}, commands beyond the wheel limit for {summary['saturated_time']:.2f} s",
        f"  results in {out}/ (trajectory.csv, summary.json, scenario.toml, *.png)",
    ]
    return "\n".join(lines)
