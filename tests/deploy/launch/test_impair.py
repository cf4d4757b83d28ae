"""Impaired links in a real launch: applied to the real messages, per robot, and measured where they land."""

from __future__ import annotations

import pytest

from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.scenarios.loader import load_scenario

TICK = 0.02  # s: a state is taken at the first tick after it comes out of its links
SLACK = 0.015  # s: the machine (a loaded 2-core CI runner wakes a loop late by a few ms)


def test_a_delay_and_a_loss_on_chosen_robots_links_land_where_they_were_put(tmp_path) -> None:
    # robot 1: 40 ms on each of its links; robot 2: 30 % of the states it receives lost; 3 and 4 untouched
    specs = ["1:delay=40ms", "2:loss=0.3,links=state,seed=5"]
    s = launch(load_scenario("paper-unicycle"), LaunchOptions(out=tmp_path, duration=8.0, progress=False,
                                                               reference=False, impair=specs))
    assert s["impairment"] == specs
    agents = s["agents"]
    age = {(int(r), int(j)): v["mean"] for r, a in agents.items() for j, v in a["ages"].items()}
    for j in (2, 3, 4):  # robot 1 takes every state through its own delayed link: 40 ms, plus up to a tick
        assert 0.040 <= age[1, j] <= 0.040 + TICK + SLACK, (j, age[1, j])
        assert 0.040 <= age[j, 1] <= 0.040 + TICK + SLACK, (j, age[j, 1])  # robot 1's states left 40 ms late
    assert age[3, 4] <= TICK + SLACK and age[4, 3] <= TICK + SLACK  # between untouched robots: a tick
    one = agents["1"]["impairment"]
    assert one["applied"]["delay"] == 0.04 and all(one["links"][k]["admitted"] > 100 for k in ("pose", "state", "out"))
    assert all(one["links"][k]["lost"] == 0 for k in ("pose", "state", "out"))
    two = agents["2"]["impairment"]["links"]
    share = two["state"]["lost"] / (two["state"]["lost"] + two["state"]["admitted"])
    assert share == pytest.approx(0.3, abs=0.04) and two["pose"]["admitted"] == two["out"]["admitted"] == 0
    assert agents["3"]["impairment"] is None and agents["4"]["impairment"] is None
    assert s["contacts"] == []


def test_predict_takes_its_wheels_odometry_from_the_bus_and_holds_the_formation_at_60_ms(tmp_path) -> None:
    # 60 ms each way, inside predict's measured margin (75 ms converged to 2e-8 m, 100 ms did not)
    s = launch(load_scenario("paper-unicycle"), LaunchOptions(out=tmp_path, duration=14.0, progress=False,
                                                               reference=False, impair=["delay=60ms"],
                                                               agent_args=["--compensation", "predict"]))
    for rid, a in s["agents"].items():  # heartbeats (2 x 10 Hz) and encoder estimates (2 x 100 Hz) taken
        assert a["received"]["can"] > 150 * 14, (rid, a["received"])
    assert s["contacts"] == [] and s["final_formation_error"] < 0.01, s["final_formation_error"]
