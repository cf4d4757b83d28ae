"""``zswarm_udp`` filters in the kernel (a BPF socket filter) keep exactly what python-can's own rule keeps."""

from __future__ import annotations

import os
import select
import socket
import sys
import time

import can
import pytest

from zswarm.protocol.udp_filter import compile_filters

FILTERS = [{"can_id": 0x101, "can_mask": 0x7FF, "extended": False},  # one standard id
           {"can_id": 0x1F0, "can_mask": 0x7F0},  # a block of 16, either kind
           {"can_id": 0x12345600, "can_mask": 0x1FFFFF00, "extended": True}]  # 256 extended ids
FRAMES = [(0x100, False), (0x101, False), (0x101, True), (0x1F3, False), (0x1F5, True), (0x2F3, False),
          (0x102, False), (0x12345678, True), (0x12345778, True), (0x7FF, False), (0x0, False)]
LINUX = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="BPF socket filters are Linux's")


def _channel() -> str:
    return f"239.74.199.{1 + os.getpid() % 200}:{40000 + os.getpid() % 20000}"


def _exchange(interface: str, channel: str, filters) -> tuple[list[tuple[int, bool]], can.BusABC]:
    """Send FRAMES on ``channel``; what a bus made with ``filters`` received, and that bus (still open)."""
    with can.Bus(interface=interface, channel=channel) as tx:
        rx = can.Bus(interface=interface, channel=channel, can_filters=filters)
        for arb, ext in FRAMES:
            tx.send(can.Message(arbitration_id=arb, is_extended_id=ext, data=b"\x01"))
        time.sleep(0.05)
        got = []
        while (m := rx.recv(0.05)) is not None:  # (python-can's recv(0) gives up at the first frame it filters)
            got.append((m.arbitration_id, m.is_extended_id))
        return got, rx


@LINUX
def test_the_kernel_keeps_what_python_cans_rule_keeps_and_nothing_else_reaches_the_process() -> None:
    expected, ref = _exchange("virtual", "udp-filter-oracle", FILTERS)  # python-can's own filtering, the oracle
    ref.shutdown()
    assert 0 < len(expected) < len(FRAMES)
    channel = _channel()
    got, rx = _exchange("zswarm_udp", channel, FILTERS)
    try:
        assert got == expected
        assert rx.kernel_filter and rx.filtered == 0  # nothing it did not want was read from the socket
        rx.set_filters(None)  # and off again: everything
        with can.Bus(interface="zswarm_udp", channel=channel) as tx:
            tx.send(can.Message(arbitration_id=0x2F3, is_extended_id=False, data=b""))
            assert rx.recv(1.0) is not None and not rx.kernel_filter
    finally:
        rx.shutdown()


@LINUX
def test_a_datagram_too_short_to_filter_still_reaches_the_bus_to_be_counted_as_malformed() -> None:
    channel = _channel()
    group, port = channel.split(":")
    with can.Bus(interface="zswarm_udp", channel=channel, can_filters=FILTERS[:1]) as rx:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
            s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
            s.sendto(b"ZC\x01", (group, int(port)))
        assert select.select([rx._sock], [], [], 10)[0]  # it reached the socket (the filter let it through) ...
        assert rx.recv(0.0) is None and rx.dropped == 1  # ... and was counted as malformed


@LINUX
@pytest.mark.parametrize("filters", [None, FILTERS])
def test_the_kernel_drops_a_bus_s_own_frames_before_they_reach_its_socket(filters) -> None:
    """Multicast loops every datagram back to its sender's socket; a bus that does not receive its own messages
    never wakes for them (nothing queued on its socket), with or without filters, while every other bus on the
    channel gets them, and a bus that asks for its own messages gets them too."""
    channel = _channel()
    with can.Bus(interface="zswarm_udp", channel=channel, can_filters=filters) as a, \
            can.Bus(interface="zswarm_udp", channel=channel) as b, \
            can.Bus(interface="zswarm_udp", channel=channel, receive_own_messages=True) as echo:
        assert a.kernel_own_drop and not b.kernel_filter and not echo.kernel_own_drop
        a.send(can.Message(arbitration_id=0x101, is_extended_id=False, data=b"\x01"))
        echo.send(can.Message(arbitration_id=0x101, is_extended_id=False, data=b"\x02"))
        assert select.select([a._sock], [], [], 10)[0]  # echo's frame, sent after a's own, has arrived
        raw = a._sock.recv(256)  # a's socket holds echo's frame only: one datagram (echo's data), then none
        assert raw[26:27] == b"\x02"
        with pytest.raises(BlockingIOError):
            a._sock.recv(256)
        assert [bytes(m.data) for m in iter(lambda: b.recv(0.05), None)] == [b"\x01", b"\x02"]
        assert [bytes(m.data) for m in iter(lambda: echo.recv(0.05), None)] == [b"\x01", b"\x02"]


def test_a_program_needs_filters_or_a_sender_and_fits_its_jumps() -> None:
    with pytest.raises(ValueError, match="no filters"):
        compile_filters([])
    assert len(compile_filters([], 0x0123456789ABCDEF)) == 2 + 4 + 2  # length check, the sender's two words
    assert len(compile_filters(FILTERS, 1)) == 2 + 4 + 6 + 3 + 6 + 2
    with pytest.raises(ValueError, match="too many"):
        compile_filters([{"can_id": i, "can_mask": 0x7FF} for i in range(100)])
    assert len(compile_filters(FILTERS)) == 2 + 6 + 3 + 6 + 2  # length check, per filter (kind,) id, DROP, KEEP
