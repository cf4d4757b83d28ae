"""The checks of a containers run (:mod:`zswarm.deploy.containers.run`): from the world's truth copied out of its
container, the containers' states and logs, and podman's own answers (``facts``, with the run's timeline: the
mission times of the kill and the stop). Same bounds as the process end-to-end tests."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from zswarm.analysis.disturbances import CONVERGED
from zswarm.analysis.hil import Check


class Truth(Protocol):
    """What the checks read of the world's truth record (:class:`zswarm.sim_bridge.truth.Truth`)."""

    @property
    def meta(self) -> dict[str, Any]: ...

    def of_kind(self, kind: str) -> list[dict[str, Any]]: ...

BOUND = CONVERGED  # m: the shape error (and the survivors' sub-formation error) that counts as held
KILL_SLACK = 0.3  # s: from the kill command to the process's death and its last frame (podman, the kernel)


def _sub_error(q: np.ndarray, offsets: np.ndarray, robots: list[int]) -> np.ndarray:
    """RMS over the pairs of ``robots`` (0-based) of |q_i - q_j - l_ij| at every sample of ``q`` (T, N, 2)."""
    pairs = [(i, j) for i in robots for j in robots if i != j]
    return np.sqrt(np.mean([np.sum((q[:, i] - q[:, j] - offsets[i, j]) ** 2, axis=-1) for i, j in pairs], axis=0))


def _worst_error(results: Path, until: float) -> tuple[float, int]:
    """The largest shape error from t = 10 s to ``until`` (the world's truth), and how many samples that is."""
    t, e = np.loadtxt(results / "formation_error.csv", delimiter=",", skiprows=1, unpack=True)
    window = (t >= 10.0) & (t < until)
    return (float(e[window].max()) if window.any() else float("inf")), int(window.sum())


def evaluate(results: Path, facts: dict[str, Any], summary: dict[str, Any], truth: Truth) -> list[Check]:
    """``truth``: the world's record of the run (:func:`zswarm.sim_bridge.truth.read_truth` of ``results``)."""
    from zswarm.analysis.outputs import read_trajectory_csv
    from zswarm.scenarios.loader import parse_scenario

    checks = []
    kill_at, stop_at = facts["kill_at"], facts["stop_at"]
    worst, samples = _worst_error(results, kill_at)
    checks.append(Check("converged in containers", worst < BOUND and samples > 100,
                        f"shape error from t = 10 s to the kill: max {worst:.2e} m (bound {BOUND} m), every agent in "
                        "its own container", {"max_error": worst}))
    contacts = summary.get("contacts") or []
    checks.append(Check("no contact", not contacts, f"{len(contacts)} contacts over the run, min distance "
                        f"{summary.get('min_distance', float('nan')):.3f} m"))
    scenario = parse_scenario(tomllib.loads(truth.meta["scenario"]), check=False)  # the mission's, as run
    watchdog = scenario.robot.watchdog_timeout  # the axes' (mission s): a trip within it and the kill's latency
    trips = {rid: [ev["t"] for ev in truth.of_kind("watchdog_trip") if ev["robot"] == rid] for rid in (2, 4)}
    killed = facts["killed_at"]
    ok = any(killed <= tt <= killed + watchdog + KILL_SLACK for tt in trips[2])
    checks.append(Check("SIGKILL: the watchdog stops the robot", ok, f"agent 2 killed at t = {killed:.2f} s; robot 2's "
                        f"watchdog trips at {trips[2]} (within {watchdog + KILL_SLACK:g} s); exit "
                        f"{facts['agent2_state'].get('ExitCode')}", {"trips": trips[2]}))
    header, data = read_trajectory_csv(results / "trajectory.csv")
    tt = data[:, 0]
    q = np.stack([data[:, [header.index(f"x{i}"), header.index(f"y{i}")]] for i in range(1, 5)], axis=1)
    offsets = scenario.formation.offsets(scenario.eta0)
    still = (tt >= killed + 0.6) & (tt < stop_at)
    moved = float(np.ptp(q[still, 1], axis=0).max()) if still.any() else float("inf")
    later = (tt >= killed + 3.0) & (tt < stop_at)
    sub = float(_sub_error(q[later], offsets, [0, 2, 3]).max()) if later.any() else float("inf")
    checks.append(Check("the others keep their sub-formation", moved < 1e-6 and sub < BOUND,
                        f"robot 2 moved {moved:.1e} m once stopped; robots 1, 3, 4: sub-formation error at most "
                        f"{sub:.2e} m from 3 s after the kill to agent 4's stop", {"moved": moved, "sub_error": sub}))
    st, log = facts["agent4_state"], facts["agent4_log"]
    ok = st.get("ExitCode") == 0 and "wheels stopped, axes IDLE" in log and not any(t0 >= stop_at for t0 in trips[4])
    checks.append(Check("podman stop: SIGTERM, wheels to zero, axes IDLE, exit 0", ok,
                        f"agent 4 exit {st.get('ExitCode')} after {facts['stop_s']:.1f} s; its log "
                        f"{'says' if 'wheels stopped, axes IDLE' in log else 'does not say'} 'wheels stopped, axes "
                        f"IDLE'; robot 4's watchdog trips after the stop: {[x for x in trips[4] if x >= stop_at]}"))
    h = facts["health"]
    want = {"agent1 running": True, "world running": True, "agent1 paused": False, "agent3 SIGSTOP": False}
    checks.append(Check("HEALTHCHECK", h == want, "podman healthcheck run: " + ", ".join(
        f"{k} {'healthy' if v else 'unhealthy'}" for k, v in h.items()), {"health": h}))
    return checks


def compose_check(results: Path, summary: dict[str, Any], until: float) -> Check:
    """The compose file run by podman-compose: converged from t = 10 s until it was stopped, no contact."""
    worst, samples = _worst_error(results, until)
    contacts = summary.get("contacts") or []
    return Check("the compose file under podman-compose", worst < BOUND and not contacts and samples > 100,
                 f"shape error from t = 10 s to {until:g} s: max {worst:.2e} m, {len(contacts)} contacts",
                 {"max_error": worst})
