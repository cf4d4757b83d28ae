"""Defects a code review found on the wire, each pinned by a test that failed before its fix."""

from __future__ import annotations

import can
import pytest

from zswarm.errors import ProtocolError
from zswarm.protocol.messages import (
    U32,
    AgentDiagnostics,
    AgentState,
    Mission,
    WorldDiagnostics,
    next_seq,
    seq_after,
    u32,
)
from zswarm.protocol.udp_bus import _HEAD, MAGIC, VERSION, decode_datagram, encode_datagram


def test_an_age_beyond_float32_encodes_exactly() -> None:
    d = AgentDiagnostics(1, 1, 0.0, 0.0, 0.0, 0, 0, 0, 0.0, 0, ((2, 1e39, -1e39),))  # float32 raised OverflowError
    assert AgentDiagnostics.decode(d.encode()) == d


def test_the_world_refuses_to_encode_a_contact_its_decoder_refuses() -> None:
    with pytest.raises(ProtocolError, match="robot 0"):
        WorldDiagnostics(1, 0.0, 1.0, 0, 0, 1, ((0, 2, 1.0, 0.5),)).encode()


def test_sequence_numbers_and_counters_wrap_instead_of_failing() -> None:
    assert next_seq(U32 - 1) == 0 and seq_after(0, U32 - 1) and not seq_after(U32 - 1, 0)
    assert seq_after(5, 3) and not seq_after(3, 5) and not seq_after(4, 4)
    assert u32(U32 + 7) == 7
    with pytest.raises(ProtocolError):  # a sender that does not wrap is told so, with a ProtocolError
        AgentState(1, U32, 0, 0, 0, 0, 0, 0, 0, 0).encode()


def test_mission_decoding_does_not_run_the_theorem_checks() -> None:
    m = Mission(1.0, 1, "this is not TOML at all", "s")
    assert Mission.decode(m.encode()) == m  # validation is the acceptor's (zswarm.mission.gate)


def _datagram(dlc: int, data: bytes, flags: int = 0) -> bytes:
    return _HEAD.pack(MAGIC, VERSION, flags, 1, 0.0, 0x2D, dlc, len(data)) + data + b"\x00"


def test_a_datagram_whose_dlc_disagrees_with_its_data_is_refused() -> None:
    assert decode_datagram(_datagram(8, bytes(8))) is not None
    assert decode_datagram(_datagram(8, bytes(2))) is None  # dlc 8, 2 data bytes
    assert decode_datagram(_datagram(9, bytes(9))) is None  # classic CAN carries at most 8
    assert decode_datagram(_datagram(2, bytes(2), flags=2)) is None  # a remote frame has no data
    assert decode_datagram(_datagram(4, b"", flags=2)) is not None  # ... but asks for dlc bytes
    good = encode_datagram(can.Message(arbitration_id=0x2D, data=bytes(3), is_extended_id=False), 5)
    assert decode_datagram(good)[1].dlc == 3


def test_a_receive_error_is_counted_not_mistaken_for_silence(udp_channel) -> None:
    channel = udp_channel()
    bus = can.Bus(interface="zswarm_udp", channel=channel)
    sender = can.Bus(interface="zswarm_udp", channel=channel)
    real = bus._sock
    try:
        sender.send(can.Message(arbitration_id=0x2D, data=bytes(8), is_extended_id=False))  # something to read
        bus._sock = _Failing(real)
        assert bus.recv(0.5) is None
        # counted, and backed off (about one try per 0.1 s), not a spin of the CPU until the timeout
        assert 1 <= bus.receive_errors <= 10 and "boom" in (bus.last_receive_error or "")
    finally:
        bus._sock = real
        bus.shutdown()
        sender.shutdown()


class _Failing:
    """A socket whose receive fails (what a real socket does when its interface vanishes)."""

    def __init__(self, real) -> None:
        self.real = real

    def fileno(self) -> int:
        return self.real.fileno()

    def recvmsg(self, *args):
        raise OSError("boom")
