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


def test_a_launch_takes_a_revision_heard_on_its_mission_key_and_refuses_what_is_not_one(wait_for) -> None:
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
            def garbage_heard() -> bool:  # (put until heard: the peers' declarations have reached each other)
                issuer.put(keys.mission, b"\x00not a mission")
                return follower.refused > 0
            assert wait_for(garbage_heard, timeout=20), "the follower never heard the mission key"
            # one session's puts arrive in order: once a revision is heard, everything put before it has been
            revision = revision_mission(running, scenario, [0.5], 4.0, 1.0, time.time())
            issuer.put(keys.mission, revision.encode())
            assert wait_for(lambda: len(follower.revisions) == 1, timeout=20), follower.revisions
            garbage = follower.refused
            other = Mission(running.start_epoch + 5.0, 3, running.scenario_toml, keys.swarm)  # a new mission
            issuer.put(keys.mission, other.encode())
            again = revision_mission(revision, follower.scenario, [0.7], 6.0, 1.0, time.time())
            issuer.put(keys.mission, again.encode())
            assert wait_for(lambda: len(follower.revisions) == 2, timeout=20), follower.revisions
            assert follower.refused == garbage + 1  # the new mission: it changes more than the schedule's future
            assert follower.revisions == [{"mission_seq": 2, "at": 4.0, "eta_f": [0.5]},
                                          {"mission_seq": 3, "at": 6.0, "eta_f": [0.7]}]
            schedule = follower.scenario.schedule
            assert [schedule.at(t).tolist() for t in (3.99, 4.0, 5.99, 6.0)] == [[0.0], [0.5], [0.5], [0.7]]
            fetched = fetch_mission(issuer, keys, timeout=5.0).mission  # what a late agent gets: the revision
            assert fetched is not None and fetched.mission_seq == 3
        finally:
            follower.close()
            server.close()
