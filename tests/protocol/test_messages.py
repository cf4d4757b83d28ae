"""Message codecs: round trips, strict refusal of malformed payloads, fuzzing (hypothesis)."""

from __future__ import annotations

import contextlib
import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zswarm.errors import ProtocolError, ScenarioError
from zswarm.protocol.command_message import AgentCommand
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import (
    AgentDiagnostics,
    AgentState,
    Mission,
    RobotPose,
    WorldDiagnostics,
    message_type,
)
from zswarm.scenarios.loader import load_scenario, parse_scenario_text, scenario_to_toml

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
f64 = st.floats(allow_nan=False, allow_infinity=False)
rid = st.integers(1, 65535)
u32 = st.integers(0, 2**32 - 1)

states = st.builds(AgentState, rid, u32, finite, finite, finite, finite, finite, finite, finite, finite,
                   eta=st.lists(finite, max_size=8).map(tuple), flags=st.sampled_from([0, 1, 5, 9]))
poses = st.builds(RobotPose, rid, u32, finite, finite, finite, finite, finite, finite)
agent_diags = st.builds(AgentDiagnostics, rid, u32, finite, finite, finite, u32, u32, u32, finite,
                        flags=st.integers(0, 3),
                        neighbour_ages=st.lists(st.tuples(rid, f64, f64), max_size=20).map(tuple))
world_diags = st.builds(WorldDiagnostics, u32, finite, finite, u32, u32, u32,
                        st.lists(st.tuples(rid, rid, finite, finite), max_size=10).map(tuple))
MISSION = Mission(1.7e9, 3, scenario_to_toml(load_scenario("paper-unicycle")), "alpha")


def _decode_any(payload: bytes) -> object:
    cls = message_type(payload)
    return cls.decode(payload)


commands = st.builds(AgentCommand, rid, u32, finite, finite, finite, finite, finite,
                     flags=st.sampled_from([0, 1, 16, 17]))


@given(st.one_of(states, poses, agent_diags, world_diags, commands))
def test_round_trip(msg) -> None:
    assert type(msg).decode(msg.encode()) == msg


def test_mission_round_trip_and_scenario() -> None:
    again = Mission.decode(MISSION.encode())
    assert again == MISSION
    assert parse_scenario_text(again.scenario_toml, "mission").name == "paper-unicycle"


def test_documented_sizes() -> None:
    assert len(AgentState(1, 0, 0, 0, 0, 0, 0, 0, 0, 0, eta=(0.0, 1.0)).encode()) == 76 + 16
    assert len(RobotPose(1, 0, 0, 0, 0, 0).encode()) == 59
    assert len(AgentDiagnostics(1, 0, 0, 0, 0, 0, 0, 0, 0, neighbour_ages=((2, 0.1, 0.05),)).encode()) == 56 + 18
    assert len(WorldDiagnostics(0, 0, 1, 0, 0, 1, ((1, 2, 0.5, 0.1),)).encode()) == 37 + 20
    assert len(MISSION.encode()) == 21 + len("alpha") + len(MISSION.scenario_toml.encode())


STATE = AgentState(2, 5, 1.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, eta=(0.0,))


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (b"", "shorter than the 4-byte header"),
        (STATE.encode()[:-1], "body is 79 bytes, expected 80"),
        (STATE.encode() + b"\x00", "body is 81 bytes, expected 80"),
        (b"\x00" + STATE.encode()[1:], "bad magic"),
        (STATE.encode()[:1] + b"\x01" + STATE.encode()[2:], "unsupported version 1"),
        (RobotPose(2, 0, 0, 0, 0, 0).encode(), "message type 2, expected 1"),
        (STATE.encode()[:3] + b"\x01" + STATE.encode()[4:], "reserved header byte"),
        (STATE.encode()[:18] + struct.pack("<d", math.nan) + STATE.encode()[26:], "must be finite"),
        (STATE.encode()[:18] + struct.pack("<d", math.inf) + STATE.encode()[26:], "must be finite"),
        (STATE.encode()[:74] + b"\x80" + STATE.encode()[75:], "reserved flag bits"),
        (STATE.encode()[:74] + b"\x02" + STATE.encode()[75:], "reserved flag bits"),  # (a diagnostics-only bit)
        (STATE.encode()[:74] + b"\x04" + STATE.encode()[75:], "SLOW_LINKS or LATE_POSES without FAILSAFE"),
        (STATE.encode()[:74] + b"\x08" + STATE.encode()[75:], "SLOW_LINKS or LATE_POSES without FAILSAFE"),
        (STATE.encode()[:74] + b"\x0d" + STATE.encode()[75:], "both SLOW_LINKS and LATE_POSES"),
        (STATE.encode()[:74] + b"\x10" + STATE.encode()[75:], "reserved flag bits"),
        (STATE.encode()[:75] + b"\x09" + STATE.encode()[76:], "9 eta components exceed 8"),
    ],
)
def test_malformed_state_is_refused(payload: bytes, message: str) -> None:
    with pytest.raises(ProtocolError, match=message):
        AgentState.decode(payload)


def test_robot_id_must_agree_with_the_key() -> None:
    keys = KeySpace("s")
    key = keys.state(3)
    with pytest.raises(ProtocolError, match="robot id 2 disagrees with the key's id 3"):
        AgentState.decode(STATE.encode(), robot_id=keys.robot_id_of(key, "state"))
    with pytest.raises(ProtocolError, match="robot id 0"):
        AgentState.decode(STATE.encode()[:4] + b"\x00\x00" + STATE.encode()[6:])
    with pytest.raises(ProtocolError, match="robot id 0"):
        RobotPose(0, 0, 0, 0, 0, 0).encode()


def test_encoding_refuses_nan() -> None:
    with pytest.raises(ProtocolError, match="finite"):
        RobotPose(1, 0, 0, math.nan, 0, 0).encode()


def test_mission_decoding_decodes_and_acceptance_validates() -> None:
    bad = Mission(1.0, 1, MISSION.scenario_toml.replace("delta = 0.1", "delta = 0.6"), "alpha")
    decoded = Mission.decode(bad.encode())  # decoding decodes: the theorem's checks are the acceptor's
    assert decoded == bad
    with pytest.raises(ScenarioError, match=r"mission 1: the theorem's conditions fail: delta = 0\.6 exceeds"):
        parse_scenario_text(decoded.scenario_toml, "mission 1")
    with pytest.raises(ProtocolError, match="swarm name"):
        Mission(1.0, 1, MISSION.scenario_toml, "a/b").encode()
    raw = bytearray(MISSION.encode())
    raw[21 + len("alpha")] = 0xFF  # not UTF-8
    with pytest.raises(ProtocolError, match="not UTF-8"):
        Mission.decode(bytes(raw))


DECODERS = [AgentState.decode, RobotPose.decode, Mission.decode, AgentDiagnostics.decode, WorldDiagnostics.decode,
            _decode_any]


@settings(max_examples=300)
@given(st.binary(max_size=200))
def test_random_bytes_only_ever_raise_protocol_error(raw: bytes) -> None:
    for decode in DECODERS:
        with contextlib.suppress(ProtocolError):
            decode(raw)


VALID = [STATE.encode(), RobotPose(1, 2, 3.0, 4, 5, 6, 7, 8).encode(), MISSION.encode(),
         AgentDiagnostics(1, 2, 3, 4, 5, 6, 7, 8, 9, 1, ((2, 0.5, 0.25), (3, -1.0, -1.0))).encode(),
         WorldDiagnostics(1, 2, 3, 4, 5, 6, ((1, 2, 3.0, 4.0),)).encode()]


@settings(max_examples=300)
@given(st.sampled_from(VALID), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), min_size=1,
                                         max_size=6), st.integers(-8, 8))
def test_mutated_valid_messages_decode_or_raise_protocol_error(raw: bytes, flips, cut: int) -> None:
    data = bytearray(raw)
    for pos, value in flips:
        data[pos % len(data)] = value
    data = data[:cut] if cut < 0 else data + bytes(cut)
    for decode in DECODERS:
        with contextlib.suppress(ProtocolError):
            decode(bytes(data))


def test_a_command_is_refused_when_malformed_and_says_why() -> None:
    good = AgentCommand(2, 7, 1.25, 0.5, -0.25, 12.5, 7.5, 0x10)
    raw = good.encode()
    assert len(raw) == 4 + 47 and message_type(raw) is AgentCommand
    assert AgentCommand.decode(raw, robot_id=2) == good
    for bad, says in [(raw[:-1], "expected 47"), (raw[:-1] + b"\x02", "reserved flag"),
                      (raw[:10] + struct.pack("<d", math.nan) + raw[18:], "finite")]:
        with pytest.raises(ProtocolError, match=says):
            AgentCommand.decode(bad)
    with pytest.raises(ProtocolError, match="disagrees"):
        AgentCommand.decode(raw, robot_id=3)
    with pytest.raises(ProtocolError, match="finite"):
        AgentCommand(1, 1, 0.0, math.inf, 0.0, 0.0, 0.0).encode()
