"""A launch follows its mission's revisions (deploy/launch/revisions.py): a revision heard on the mission key is
taken (its instant and eta_f listed, the scenario revised, the launch's server answering with it); anything else
is refused and counted. In-process Zenoh peers on loopback, no agents."""

from __future__ import annotations

import time

from zswarm.deploy.launch.processes import free_port
from zswarm.deploy.launch.revisions import RevisionFollower
from zswarm.mission.revision import revision_mission
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission
from zswarm.protocol.mission_service import MissionServer, fetch_mission
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.scenarios.loader import load_scenario, scenario_to_toml


def _until(condition, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not condition():
        time.sleep(0.02)
    return condition()


def test_a_launch_takes_a_revision_heard_on_its_mission_key_and_refuses_what_is_not_one() -> None:
    port = free_port()
    keys = KeySpace(f"follow{port}")
    scenario = load_scenario("paper-unicycle")
    running = Mission(time.time() - 1.0, 1, scenario_to_toml(scenario), keys.swarm)  # mission time 1 s now
    listen = ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))
    issuer_settings = ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",))
    with open_session(listen) as launcher, open_session(issuer_settings) as issuer:
        server = MissionServer(launcher, keys, running)
        follower = RevisionFollower(launcher, keys, server, running, scenario)
        try:
            time.sleep(0.3)  # (the peers' subscriptions reach each other)
            issuer.put(keys.mission, b"\x00not a mission")
            other = Mission(running.start_epoch + 5.0, 2, running.scenario_toml, keys.swarm)  # a new mission
            issuer.put(keys.mission, other.encode())
            revision = revision_mission(running, scenario, [0.5], 4.0, 1.0, time.time())
            issuer.put(keys.mission, revision.encode())
            assert _until(lambda: follower.revisions and follower.refused >= 2), (follower.revisions, follower.refused)
            assert follower.revisions == [{"mission_seq": 2, "at": 4.0, "eta_f": [0.5]}]
            assert follower.refused == 2  # the garbage and the mission that changes more than the schedule's future
            assert follower.scenario.schedule.at(3.99).tolist() == [0.0]
            assert follower.scenario.schedule.at(4.0).tolist() == [0.5]
            fetched = fetch_mission(issuer, keys, timeout=5.0).mission  # what a late agent gets: the revision
            assert fetched is not None and fetched.mission_seq == 2
        finally:
            follower.close()
            server.close()
