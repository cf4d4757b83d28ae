"""Encoders and decoders fuzzed alike (hypothesis), with both round trips for every message type:

- any field values: ``encode`` returns bytes or raises ProtocolError (nothing else), and what it
  returns decodes back to the same message, which encodes to the same bytes;
- any bytes near a valid message: ``decode`` returns a message or raises ProtocolError, and what it
  returns encodes back to exactly those bytes.

The strategies deliberately step *on* the edges (u32 overflow, floats beyond float32, NaN, robot 0,
long lists, non-ASCII swarm names) instead of around them.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zswarm.errors import ProtocolError
from zswarm.protocol.command_message import AgentCommand
from zswarm.protocol.messages import AgentDiagnostics, AgentState, Mission, RobotPose, WorldDiagnostics
from zswarm.protocol.udp_bus import decode_datagram, encode_datagram

ints = st.one_of(st.integers(-5, 70_000), st.integers(0, 2**33), st.sampled_from([0, 1, 255, 256, 2**16, 2**32 - 1,
                                                                                   2**32, -1]))
floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e30, -3e38, 3.5e38,
                                                                                    1e300, 5e-324]))
small_lists = st.integers(0, 3)


def _state() -> st.SearchStrategy[AgentState]:
    return st.builds(AgentState, ints, ints, floats, floats, floats, floats, floats, floats, floats, floats,
                     eta=st.lists(floats, max_size=10).map(tuple), flags=ints)


def _pose() -> st.SearchStrategy[RobotPose]:
    return st.builds(RobotPose, ints, ints, floats, floats, floats, floats, floats, floats, flags=ints)


def _mission() -> st.SearchStrategy[Mission]:
    swarm = st.one_of(st.from_regex(r"[A-Za-z0-9_.\-]{1,12}", fullmatch=True), st.text(max_size=8))
    return st.builds(Mission, floats, ints, st.text(max_size=200), swarm)


def _diag() -> st.SearchStrategy[AgentDiagnostics]:
    ages = st.lists(st.tuples(ints, floats, floats), max_size=260).map(tuple)
    return st.builds(AgentDiagnostics, ints, ints, floats, floats, floats, ints, ints, ints, floats, flags=ints,
                     neighbour_ages=ages)


def _world() -> st.SearchStrategy[WorldDiagnostics]:
    contacts = st.lists(st.tuples(ints, ints, floats, floats), max_size=260).map(tuple)
    return st.builds(WorldDiagnostics, ints, floats, floats, ints, ints, ints, recent_contacts=contacts)


def _command() -> st.SearchStrategy[AgentCommand]:
    return st.builds(AgentCommand, ints, ints, floats, floats, floats, floats, floats, flags=ints)


MESSAGES = st.one_of(_state(), _pose(), _mission(), _diag(), _world(), _command())


def _decode(cls, raw: bytes):
    return cls.decode(raw)


@settings(max_examples=1500, suppress_health_check=[HealthCheck.too_slow])
@given(MESSAGES)
def test_encoding_anything_either_refuses_or_round_trips_exactly(msg) -> None:
    try:
        raw = msg.encode()
    except ProtocolError:
        return
    again = _decode(type(msg), raw)
    assert again == msg
    assert again.encode() == raw


def _valid() -> list[bytes]:
    return [AgentState(2, 9, 1.5, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, (0.0,), 1).encode(),
            RobotPose(1, 2, 3.0, 4, 5, 6, 7, 8).encode(),
            Mission(1.7e9, 3, 'name = "x"\n', "alpha").encode(),
            AgentDiagnostics(1, 2, 3, 4, 5, 6, 7, 8, 9, 3, ((2, 0.5, 0.25), (3, -1.0, -1.0))).encode(),
            WorldDiagnostics(1, 2, 3, 4, 5, 6, ((1, 2, 3.0, 4.0),)).encode(),
            AgentCommand(3, 4, 5.0, 0.5, -0.25, 12.5, 7.5, 0x11).encode()]


@settings(max_examples=1500)
@given(st.sampled_from(_valid()), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=6),
       st.integers(-8, 8))
def test_whatever_decodes_encodes_back_to_the_same_bytes(raw: bytes, flips, cut: int) -> None:
    data = bytearray(raw)
    for pos, value in flips:
        data[pos % len(data)] = value
    data = data[:cut] if cut < 0 else data + bytes(cut)
    for cls in (AgentState, RobotPose, Mission, AgentDiagnostics, WorldDiagnostics, AgentCommand):
        try:
            msg = cls.decode(bytes(data))
        except ProtocolError:
            continue
        assert msg.encode() == bytes(data), cls.__name__


@settings(max_examples=500)
@given(st.binary(max_size=60))
def test_loopback_can_datagrams_decode_only_when_consistent(raw: bytes) -> None:
    parsed = decode_datagram(raw)
    if parsed is None:
        return
    sender, msg = parsed
    assert len(msg.data) <= 8
    assert (msg.dlc == len(msg.data)) or msg.is_remote_frame or msg.is_error_frame
    assert encode_datagram(msg, sender) == raw
