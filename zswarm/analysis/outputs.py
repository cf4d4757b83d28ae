"""Writers for a run's results folder: trajectory.csv, summary.json, scenario.toml.

Each file is written to a temporary name and renamed into place, so a crash never leaves half a file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from zswarm.scenarios.loader import scenario_to_toml
from zswarm.scenarios.model import Scenario


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def trajectory_header(scenario: Scenario) -> list[str]:
    m = scenario.formation.n_eta
    cols = ["t"] + (["eta"] if m == 1 else [f"eta{a + 1}" for a in range(m)])
    for i in range(1, scenario.n_robots + 1):
        cols += [f"x{i}", f"y{i}"] + ([f"theta{i}"] if scenario.unicycle else [])
    return cols


def trajectory_table(t: np.ndarray, q: np.ndarray, eta: np.ndarray, theta: np.ndarray | None) -> np.ndarray:
    T = q.shape[0]
    per_robot = [q] if theta is None else [q, theta[..., None]]
    robots = np.concatenate(per_robot, axis=-1).reshape(T, -1)
    return np.column_stack([t, eta.reshape(T, -1), robots])


def write_trajectory_csv(path: Path, scenario: Scenario, t, q, eta, theta) -> None:
    table = trajectory_table(t, q, eta, theta)
    header = ",".join(trajectory_header(scenario))
    tmp = path.with_name(path.name + ".tmp")
    np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.10g")
    os.replace(tmp, path)


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    _atomic_write(path, json.dumps(summary, indent=2, sort_keys=False) + "\n")


def write_scenario(path: Path, scenario: Scenario) -> None:
    _atomic_write(path, scenario_to_toml(scenario))


def read_trajectory_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
