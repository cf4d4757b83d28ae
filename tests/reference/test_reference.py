"""The reference: presets converge, larger scenarios converge without contact, outputs as documented."""

from __future__ import annotations

import json

import numpy as np
import pytest

from zswarm.analysis.metrics import settle_time_to_end
from zswarm.cli import main
from zswarm.reference.integrate import integrate_reference
from zswarm.reference.run import reference_summary
from zswarm.scenarios.loader import load_scenario, parse_scenario

SUMMARY_KEYS = {"min_distance", "min_distance_time", "final_formation_error", "settle_time", "eta_final",
                "saturated_time", "conditions"}


@pytest.mark.parametrize("name", ["paper-linear", "paper-circular", "paper-unicycle"])
def test_paper_presets_converge(name: str) -> None:
    scenario = load_scenario(name)
    traj = integrate_reference(scenario)
    s = reference_summary(scenario, traj, robot_limits=False)
    assert s["final_formation_error"] < 1e-6
    assert s["min_distance"] > 0.3
    np.testing.assert_allclose(s["eta_final"], s["eta_f_final"], atol=1e-6)
    if scenario.unicycle:
        assert s["final_heading_error_max"] < 1e-6
    assert all(c["ok"] for c in s["conditions"].values())


@pytest.mark.parametrize("name", ["circle-8", "line-to-wedge", "square-constant"])
def test_larger_scenarios_converge_without_contact(name: str) -> None:
    scenario = load_scenario(name)
    s = reference_summary(scenario, integrate_reference(scenario), robot_limits=False)
    assert s["final_formation_error"] < 1e-6
    assert s["body_clearance"] > 0, f"robots {s['min_distance_pair']} touch"
    assert s["settle_time"] is not None and s["settle_time"] < 0.75 * scenario.duration


def test_robot_limits_keep_speeds_within_the_wheel_limit_and_still_converge() -> None:
    scenario = load_scenario("paper-unicycle")
    traj = integrate_reference(scenario, robot_limits=True)
    s = reference_summary(scenario, traj, robot_limits=True)
    assert np.max(np.abs(traj.v)) <= scenario.robot.top_speed + 1e-9
    assert np.max(np.abs(traj.v_cmd)) > 2 * scenario.robot.top_speed  # the law asked for far more
    assert s["saturated_time"] > 0
    assert s["final_formation_error"] < 1e-6 and s["min_distance"] > 2 * scenario.robot.body_radius


def test_settle_time_definition() -> None:
    t = np.arange(6.0)
    assert settle_time_to_end(t, np.array([1, 0.5, 0.001, 0.02, 0.001, 0.001])) == 4.0
    assert settle_time_to_end(t, np.array([1, 0.5, 0.001, 0.001, 0.001, 0.02])) is None
    assert settle_time_to_end(t, np.zeros(6)) == 0.0


def test_cli_writes_documented_columns_keys_and_figures(tmp_path, capsys) -> None:
    out = tmp_path / "r"
    assert main(["reference", "paper-unicycle", "--out", str(out), "--quiet"]) == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header == ["t", "eta"] + [f"{c}{i}" for i in range(1, 5) for c in ("x", "y", "theta")]
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape == (3001, 14)
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.01, atol=1e-9)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= SUMMARY_KEYS
    for fig in ["paths", "control", "distances", "headings", "formation_error"]:
        assert (out / f"{fig}.png").stat().st_size > 10_000
    # the resolved scenario reads back as the same scenario
    again = load_scenario(out / "scenario.toml")
    np.testing.assert_array_equal(again.initial_positions, load_scenario("paper-unicycle").initial_positions)
    assert "final formation error" in capsys.readouterr().out


def test_point_mass_and_vector_eta_columns(tmp_path) -> None:
    out = tmp_path / "pm"
    assert main(["reference", "paper-linear", "--out", str(out), "--quiet"]) == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header == ["t", "eta"] + [f"{c}{i}" for i in range(1, 5) for c in ("x", "y")]
    assert not (out / "headings.png").exists()
    base = load_scenario("paper-unicycle")
    data = {
        "model": "unicycle", "duration": 1.0,
        "formation": {"shape": base.formation.base.tolist(), "eta": ["expand", "rotate"], "eta0": [0.0, 0.0]},
        "gains": {"c": [0.4, 0.4], "k": 0.5, "delta": 0.1, "gamma": [2.0, 1.0]},
        "u_d": {"kind": "constant", "value": [0.5, 0.0]},
        "initial": {"positions": base.initial_positions.tolist(), "headings": [0.0] * 4},
    }
    from zswarm.analysis.outputs import trajectory_header

    assert trajectory_header(parse_scenario(data))[:3] == ["t", "eta1", "eta2"]
