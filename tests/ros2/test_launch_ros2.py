"""zswarm launch --ros2 under the secure default: a ROS 2 node with the ros2 identity sees the swarm on its domain.

A client as a ROS 2 node joins the launch's router with the session config the launch writes for one
(``ros2-session.json5``: the ``ros2`` certificate, what docs/ros2.md tells a ROS 2 user to point
``ZENOH_SESSION_CONFIG_URI`` at), listens on ROS domain 7 and asks for a mission, which the launch, holding its
own, refuses; then for a revision of the running one (a new eta_f), which every agent takes under way.
"""

from __future__ import annotations

import json
import re
import threading
import time
from collections import defaultdict

import pytest

from zswarm.deploy.certs.make import make_certs
from zswarm.deploy.launch.launcher import ROS2_SESSION_FILE, launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.ros2_messages import Ros2Types
from zswarm.protocol.ros2_wire import Token, topic_key
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.ros2.options import Ros2Options
from zswarm.scenarios.loader import load_scenario

DOMAIN = 7


def topics_of(heard: dict[str, int]) -> set[str]:
    """The topics of the data keys heard (``<domain>/<topic>/<type>/<hash>``)."""
    return {"/" + "/".join(k.split("/")[1:-2]) for k in list(heard)}


def test_a_secure_launch_with_ros2_shows_the_swarm_to_a_ros2_node(tmp_path) -> None:
    scenario = load_scenario("square-constant")
    certs = make_certs(tmp_path / "certs", "ros", scenario.n_robots).directory
    port = free_port()
    options = LaunchOptions(out=tmp_path / "run", duration=16.0, progress=False, reference=False, router_port=port,
                            swarm="rosrun", certs=certs, ros2=Ros2Options(domain=DOMAIN, rate=20.0))
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(summary=launch(scenario, options)))
    runner.start()
    types, string = Ros2Types("jazzy"), "std_msgs/msg/String"
    expected = {f"/robot{rid}/{kind}" for rid in range(1, scenario.n_robots + 1)
                for kind in ("pose", "odom", "joint_states", "cmd_vel", "cmd_vel_sent")}
    expected |= {"/tf", "/formation/desired", "/formation/error", "/formation/eta", "/mission/status"}  # (status:
    # after the request)
    heard: dict[str, int] = defaultdict(int)
    statuses: list[dict] = []
    tokens: set[str] = set()
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                cm = open_session(ZenohSettings(config_file=tmp_path / "run" / ROS2_SESSION_FILE))
                node = cm.__enter__()
                break
            except Exception:  # the router is not up yet
                if time.monotonic() > deadline:
                    pytest.fail("could not join the launch's router as ros2")
                time.sleep(0.2)
        try:
            status_key = topic_key(DOMAIN, "/mission/status", string, types.type_hash(string))
            node.declare_subscriber(f"{DOMAIN}/**", lambda s: heard.__setitem__(str(s.key_expr),
                                                                                heard[str(s.key_expr)] + 1))
            node.declare_subscriber(status_key, lambda s: statuses.append(
                json.loads(types.decode(s.payload.to_bytes(), string).data)))
            request = node.declare_publisher(topic_key(DOMAIN, "/mission/request", string, types.type_hash(string)))
            while time.monotonic() < deadline and "/tf" not in topics_of(heard):  # the bridge publishes
                time.sleep(0.1)
            while time.monotonic() < deadline and not statuses:
                request.put(types.encode(types.string("paper-unicycle")))
                time.sleep(0.5)
            while time.monotonic() < deadline and not statuses[-1].get("accepted"):  # (until the bridge has the
                asked = len(statuses)                                                # launch's mission to revise)
                request.put(types.encode(types.string("[revision]\neta_f = [0.6]")))
                while time.monotonic() < deadline and len(statuses) == asked:
                    time.sleep(0.05)
            while time.monotonic() < deadline and not expected <= topics_of(heard):  # (the agents look for a
                time.sleep(0.1)                                                   # listener once a second)
            tokens = {str(r.ok.key_expr) for r in node.liveliness().get(f"@ros2_lv/{DOMAIN}/**", timeout=2.0)
                      if r.ok is not None}
        finally:
            cm.__exit__(None, None, None)
    finally:
        runner.join(timeout=120)
    summary = result["summary"]
    assert expected <= topics_of(heard), sorted(expected - topics_of(heard))
    assert statuses and not statuses[0]["accepted"] and "new launch" in statuses[0]["reason"]
    # the revision the ROS 2 node asked for: every agent took it, the launch followed it, the shape is the new one
    revised = statuses[-1]
    assert revised["accepted"] and revised["mission_seq"] == 2 and revised["eta_f"] == [0.6], statuses
    assert summary["revisions"] == [{"mission_seq": 2, "at": revised["revised_at"], "eta_f": [0.6]}]
    assert load_scenario(str(tmp_path / "run" / "scenario.toml")).schedule.eta_f.ravel().tolist() == [0.0, 0.6]
    assert revised["revised_at"] < 10.0, revised  # (the lead's 5 s after the request: the shape had 6 s to change)
    assert summary["final_formation_error"] < 0.01 and summary["contacts"] == [], summary["final_formation_error"]
    for rid in range(1, scenario.n_robots + 1):
        assert "mission 2 revises the running one" in (tmp_path / "run" / "logs" / f"agent{rid}.log").read_text()
    nodes = [Token.parse(k) for k in tokens if "/NN/" in k]
    assert [(t.node, t.domain) for t in nodes] == [("zswarm", DOMAIN)]
    assert summary["exit_codes"]["ros2"] == [0]
    assert summary["cost"] is not None and summary["cost"]["cpu_cores"]["ros2"] is not None  # its share, measured
    log = (tmp_path / "run" / "logs" / "ros2.log").read_text()
    assert re.search(r"\b0 malformed dropped, 0 errors\b", log), log[-2000:]
