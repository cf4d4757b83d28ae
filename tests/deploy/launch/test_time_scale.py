"""A mission clock slower than the wall clock (``time_scale``, for the HIL VM): the same closed loop, slower."""

from __future__ import annotations

import time

import numpy as np
import pytest

from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.errors import ScenarioError
from zswarm.records.tick_log import read_tick_log
from zswarm.scenarios.loader import load_scenario, parse_scenario, scenario_to_dict, with_time_scale
from zswarm.sim_bridge.truth import read_truth

SCALE, DURATION = 3.0, 5.0


def test_every_process_keeps_the_slow_clock_and_the_formation_converges(tmp_path) -> None:
    scenario = with_time_scale(load_scenario("paper-unicycle"), SCALE)
    start = time.monotonic()
    s = launch(scenario, LaunchOptions(out=tmp_path, duration=DURATION, progress=False, reference=False,
                                       agent_args=["--tick-log", str(tmp_path / "ticks" / "agent{id}.csv")]))
    wall = time.monotonic() - start
    assert wall > SCALE * DURATION  # the mission took three times its length
    truth = read_truth(tmp_path)
    t = np.unique(truth.rows["t"])
    assert t.max() >= DURATION - 0.05 and np.allclose(np.diff(t), 0.01)  # the world: 100 Hz of mission time
    for rid in range(1, 5):  # each agent: 50 ticks per mission second (not per wall second)
        rows = read_tick_log(tmp_path / "ticks" / f"agent{rid}.csv")[0]
        ticks = np.array([r[0] for r in rows if r[0] >= 0.0])
        assert len(ticks) == pytest.approx(50 * DURATION, rel=0.03), rid
        assert np.median(np.diff(ticks)) == pytest.approx(0.02, rel=0.05)
    assert s["contacts"] == [] and truth.of_kind("watchdog_trip") == []
    e = np.loadtxt(tmp_path / "formation_error.csv", delimiter=",", skiprows=1)
    assert e[e[:, 0] >= 4.0, 1].max() < 0.05  # converged as in real time (paper-unicycle settles in ~2.6 s)
    assert all(codes == [0] for codes in s["exit_codes"].values() if codes is not None), s["exit_codes"]


def test_the_time_scale_is_part_of_the_mission_and_checked() -> None:
    scaled = with_time_scale(load_scenario("paper-unicycle"), 10.0)
    data = scenario_to_dict(scaled)
    assert data["time_scale"] == 10.0 and parse_scenario(data).time_scale == 10.0  # carried by the mission's TOML
    assert "time_scale" not in scenario_to_dict(load_scenario("paper-unicycle"))  # real time: as before
    for bad in (0.5, 0.0, -2.0, 5000.0):
        with pytest.raises(ScenarioError, match="time_scale"):
            parse_scenario({**data, "time_scale": bad})
