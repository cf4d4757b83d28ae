"""A mission from ROS 2: the same checks as zswarm mission, a verdict the caller reads, the swarm takes it."""

from __future__ import annotations

import json
import threading
import time

import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from zswarm.deploy.launch.processes import free_port
from zswarm.mission.gate import MissionGate
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission
from zswarm.protocol.mission_service import wait_for_mission
from zswarm.protocol.ros2_messages import Ros2Types
from zswarm.protocol.ros2_wire import Qos, Token, encode_attachment, topic_key
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.ros2.bridge import Ros2Bridge
from zswarm.ros2.missions import decide
from zswarm.ros2.options import Ros2Options
from zswarm.scenarios.loader import load_scenario, parse_scenario_text, scenario_to_toml

KEYS = KeySpace("rosmission")


def test_a_preset_is_accepted_once_then_the_running_mission_is_kept() -> None:
    gate = MissionGate(KEYS.swarm)
    first = decide("paper-unicycle", encode_attachment(7, 0, bytes(16)), gate, KEYS, lead=5.0, now=1000.0)
    assert first.mission is not None and first.status["accepted"] and first.status["request"] == 7
    assert first.mission.start_epoch == first.status["start_epoch"] == 1005.0
    assert parse_scenario_text(first.mission.scenario_toml, "m").name == "paper-unicycle"
    again = decide("square-constant", None, gate, KEYS, lead=5.0)
    assert again.mission is None and not again.status["accepted"]
    assert "runs mission 1" in again.status["reason"] and "new launch" in again.status["reason"]


def _broken_toml() -> str:
    text = scenario_to_toml(load_scenario("square-constant"))
    return text.replace("    [\n        -0.3,\n        0.15,\n    ],", "    [\n        0.1,\n        0.2,\n    ],")


@pytest.mark.parametrize("text, says", [
    ("no-such-preset", "neither a preset"),
    ("/etc/hostname", "not valid TOML"),  # a path is text, never a file the bridge would read
    ("name = 'x'", "the ROS 2 mission request"),
    (None, "theorem's conditions"),  # two robots starting on one spot
    ("x" * 20000, "at most 16384"),
])
def test_a_bad_request_is_refused_with_its_reason(text, says) -> None:
    gate = MissionGate(KEYS.swarm)
    decision = decide(_broken_toml() if text is None else text, b"junk", gate, KEYS, lead=5.0)
    assert decision.mission is None and says in decision.status["reason"], decision.status
    assert decision.status["request"] is None and gate.running is None  # (a malformed attachment: no number)


def test_a_ros2_node_starts_the_mission_a_waiting_swarm_takes() -> None:
    """A request in CDR built with rosbags, put where a ROS 2 publisher puts it; the verdicts decoded with a
    second decoder; an agent waiting for its mission (the real wait and gate) takes the accepted one, then the
    revision a later request asks for (a new eta_f of the running mission)."""
    port = free_port()
    types = Ros2Types("jazzy")
    string = "std_msgs/msg/String"
    request_key = topic_key(0, "/mission/request", string, types.type_hash(string))
    status_key = topic_key(0, "/mission/status", string, types.type_hash(string))
    decode = DecoderFactory().decoder_for("cdr", Schema(id=1, name=string, encoding="ros2msg", data=b"string data"))
    verdicts: list[dict] = []
    taken: list = []
    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as swarm:
        swarm.declare_subscriber(status_key, lambda s: verdicts.append(json.loads(decode(s.payload.to_bytes()).data)))
        stop = threading.Event()
        gate = MissionGate(KEYS.swarm, robot_id=1)
        agent = threading.Thread(target=wait_for_mission, args=(swarm, KEYS, stop, lambda m: bool(
            gate.offer(m).scenario) and not taken.append(m)), daemon=True)
        agent.start()
        with open_session(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",))) as side, \
                Ros2Bridge(side, KEYS, Ros2Options(rate=50.0), robots=4, lead=3.0) as bridge, \
                open_session(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",))) as ros:
            me = Token(0, str(ros.info.zid()), 0, 1, "MP", "/", "/", "operator_node", "/mission/request", string,
                       types.type_hash(string), Qos(depth=10))
            publisher = ros.declare_publisher(request_key)
            deadline = time.monotonic() + 20
            while not publisher.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.05)
            heard: list[Mission] = []  # what the swarm's mission key carries (the agent takes the first, then any)
            swarm.declare_subscriber(KEYS.mission, lambda s: heard.append(Mission.decode(s.payload.to_bytes())))
            for seq, text in enumerate(["not-a-preset", "paper-unicycle", "square-constant",
                                        "[revision]\neta_f = [0.5]"], start=1):
                publisher.put(types.encode(types.string(text)), attachment=encode_attachment(seq, time.time_ns(),
                                                                                           me.gid()))
                deadline = time.monotonic() + 20
                while len(verdicts) < seq and time.monotonic() < deadline:
                    time.sleep(0.05)
            agent.join(timeout=20)
            stop.set()
            counts = bridge.counts()
    assert [v["request"] for v in verdicts] == [1, 2, 3, 4]
    assert [v["accepted"] for v in verdicts] == [False, True, False, True]
    revision = next(m for m in heard if m.mission_seq == 2)  # the running mission changed under way, from ROS 2
    assert gate.offer(revision).revised_at == verdicts[3]["revised_at"] and gate.running == revision
    assert "neither a preset" in verdicts[0]["reason"] and "new launch" in verdicts[2]["reason"]
    assert len(taken) == 1 and taken[0].start_epoch == verdicts[1]["start_epoch"]
    assert parse_scenario_text(taken[0].scenario_toml, "m").name == "paper-unicycle"
    assert counts["errors"] == 0


def test_a_mission_the_swarm_or_its_router_cannot_carry_is_refused() -> None:
    gate = MissionGate(KEYS.swarm)
    small = decide("ring-8", None, gate, KEYS, lead=5.0, robots=4)
    assert small.mission is None and "8 robots; this swarm has at most 4" in small.status["reason"]
    large = decide("ring-80", None, gate, KEYS, lead=5.0)  # its scenario TOML alone is over 16 KiB
    assert large.mission is None and "the router passes at most 16384" in large.status["reason"]
    assert gate.running is None


def test_a_revision_request_gives_the_running_mission_a_new_eta_f_at_least_the_lead_ahead() -> None:
    gate = MissionGate(KEYS.swarm)
    assert "no mission runs to revise" in decide("[revision]\neta_f = [0.5]", None, gate, KEYS, lead=2.0,
                                                 now=1000.0).status["reason"]
    first = decide("paper-unicycle", None, gate, KEYS, lead=5.0, now=1000.0)  # t = 0 at 1005
    assert first.mission is not None
    soon = decide("[revision]\neta_f = [0.5]\nat = 6.0", None, gate, KEYS, lead=2.0, now=1010.0)  # t = 5 now
    assert not soon.status["accepted"] and "at least the lead (2 s) ahead, so at or after t = 7.000 s" in \
        soon.status["reason"]
    for text, why in (("[revision]\neta_f = 'x'", "eta_f = 'x' is not a list of finite numbers"),
                      ("[revision]\neta_f = [0.5]\nwhen = 3", "[revision] takes eta_f"),
                      ("[revision]\neta_f = [-2.0]", "theorem's conditions fail"),
                      ("[revision]\neta_f = [0.5, 1.0]", "must be 1 finite number(s)"),
                      ("[revision]\neta_f = [1" + "0" * 400 + "]", "is not a list of finite numbers"),  # (no float)
                      ("[revision]\neta_f = [inf]", "is not a list of finite numbers"),
                      ("[revision]\neta_f = [" + "9" * 5000 + "]", "not readable TOML"),  # (past Python's digits)
                      ("[revision]\neta_f = [0.5]\nat = nan", "at = nan is not a finite number")):
        assert why in decide(text, None, gate, KEYS, lead=2.0, now=1010.0).status["reason"], text
    ok = decide("[revision]\neta_f = [0.5]", encode_attachment(9, 0, bytes(16)), gate, KEYS, lead=2.0, now=1010.0)
    assert ok.status["accepted"] and ok.status["request"] == 9 and ok.status["revised_at"] == 7.0
    assert ok.mission.mission_seq == 2 and ok.mission.start_epoch == 1005.0 and gate.running == ok.mission
    assert ok.scenario.schedule.times.tolist() == [0.0, 7.0] and ok.status["eta_f"] == [0.5]
    assert "new launch (or a revision" in decide("ring-8", None, gate, KEYS, lead=2.0).status["reason"]
    at_once = decide("[revision]\neta_f = [0.2]", None, gate, KEYS, lead=0.0, now=1010.0)  # a lead of 0 is 0.5 s
    assert at_once.status["accepted"] and at_once.status["revised_at"] == 5.5 and at_once.mission.mission_seq == 3
