"""``zswarm revise``: the running mission fetched from the swarm, revised, held; no mission to revise is one line."""

from __future__ import annotations

import signal
import subprocess
import time

from zswarm.deploy.launch.processes import free_port, zswarm_command
from zswarm.mission.gate import MissionGate
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission
from zswarm.protocol.mission_service import MissionServer
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.scenarios.loader import load_scenario, scenario_to_toml


def test_zswarm_revise_holds_a_revision_of_the_running_mission_that_the_agents_gate_takes(tmp_path) -> None:
    port = free_port()
    keys = KeySpace(f"revise{port}")
    client = ["--swarm", keys.swarm, "--zenoh-mode", "client", "--zenoh-connect", f"tcp/127.0.0.1:{port}"]
    scenario = load_scenario("paper-unicycle")
    heard: list[Mission] = []
    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as swarm:
        none = subprocess.run(zswarm_command("revise", "--eta-f", "0.5", *client), capture_output=True, text=True,
                              timeout=60)
        assert none.returncode != 0 and "no valid mission answers" in none.stderr, none.stderr
        swarm.declare_subscriber(keys.mission, lambda s: heard.append(Mission.decode(s.payload.to_bytes())))
        started = time.time()
        running = Mission(started - 1.0, 1, scenario_to_toml(scenario), keys.swarm)  # t = 1 s now
        with MissionServer(swarm, keys, running), (tmp_path / "revise.log").open("w") as log:
            proc = subprocess.Popen(zswarm_command("revise", "--eta-f", "0.5", "--lead", "1", *client),
                                    stdout=log, stderr=subprocess.STDOUT, text=True)
            try:
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline and not any(m.mission_seq == 2 for m in heard):
                    time.sleep(0.05)
            finally:
                proc.send_signal(signal.SIGTERM)
                assert proc.wait(20) == 0
    said = (tmp_path / "revise.log").read_text()
    revision = next(m for m in heard if m.mission_seq == 2)
    gate = MissionGate(keys.swarm, robot_id=3)
    gate.offer(running)
    verdict = gate.offer(revision)  # what an agent running mission 1 does with it
    # at least the lead (1 s) after the command fetched the mission (itself after the test's t = 1 s)
    assert verdict.revised_at is not None and verdict.revised_at >= 2.0, (verdict, said)
    assert verdict.scenario.schedule.eta_f.ravel().tolist() == [0.0, 0.5]
    assert f"mission 2 revises mission 1 of swarm '{keys.swarm}': eta_f = [0.5] from t = " in said, said
