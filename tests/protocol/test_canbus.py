"""Opening buses (config layering, clear socketcan refusal) and the loopback multi-process bus."""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import textwrap
import threading
import time

import can
import pytest

from zswarm.errors import ProtocolError
from zswarm.protocol.canbus import (
    CanBusError,
    CanConfig,
    can_config,
    from_message,
    open_bus,
    recv_frame,
    send_frame,
    socketcan_unavailable_reason,
    to_message,
)
from zswarm.protocol.odrive import EncoderEstimates, Heartbeat, SetInputVel
from zswarm.protocol.udp_bus import decode_datagram, encode_datagram

INTERFACES = ["virtual", "zswarm_udp"] + ([] if socketcan_unavailable_reason() else ["socketcan"])


def test_layering_cli_over_env_over_defaults() -> None:
    assert can_config(None, {}) == CanConfig("zswarm_udp", None)
    env = {"ZSWARM_CAN_INTERFACE": "virtual", "ZSWARM_CAN_CHANNEL": "9"}
    assert can_config(None, env) == CanConfig("virtual", "9")
    cli = argparse.Namespace(can_interface="zswarm_udp", can_channel=None)
    assert can_config(cli, env) == CanConfig("zswarm_udp", "9")
    cli = argparse.Namespace(can_interface=None, can_channel="f{id}")
    assert can_config(cli, env) == CanConfig("virtual", "f{id}")
    assert can_config(None, {}).channel_for(3) == "3"
    assert CanConfig("socketcan", "vcan{id}").channel_for(2) == "vcan2"
    with pytest.raises(CanBusError, match="not one of python-can's"):
        can_config(None, {"ZSWARM_CAN_INTERFACE": "no_such_adapter"})


def test_every_interface_python_can_knows_is_accepted() -> None:
    import can.interfaces

    for name in can.interfaces.VALID_INTERFACES:  # its own list and the can.interface entry points (ours too)
        assert can_config(None, {"ZSWARM_CAN_INTERFACE": name}).interface == name
    assert {"slcan", "gs_usb", "pcan", "kvaser", "socketcan", "zswarm_udp"} <= set(can.interfaces.VALID_INTERFACES)
    assert CanConfig("slcan", "/dev/ttyACM{id}").channel_for(2) == "/dev/ttyACM2"
    assert CanConfig("pcan").channel_for(1) is None  # an adapter without a default here: its driver's own


def test_a_usb_adapter_whose_device_is_absent_is_one_line_naming_interface_and_channel(tmp_path) -> None:
    pytest.importorskip("serial", reason="slcan needs pyserial (zswarm's dev extra installs it)")
    absent = tmp_path / "ttyACM7"  # a serial device that is not there, as an unplugged slcan adapter
    with pytest.raises(CanBusError) as err:
        open_bus(CanConfig("slcan", str(absent)), 1)
    text = str(err.value)
    assert "\n" not in text and text.startswith("cannot open CAN interface slcan channel") and str(absent) in text
    assert "No such file or directory" in text


def test_an_adapter_without_its_driver_library_is_one_line_too() -> None:
    with pytest.raises(CanBusError) as err:  # PCAN-Basic is not installed here (a vendor library)
        open_bus(CanConfig("pcan", "PCAN_USBBUS1"), 1)
    assert "\n" not in str(err.value) and "pcan" in str(err.value) and "PCAN_USBBUS1" in str(err.value)


@pytest.mark.skipif(socketcan_unavailable_reason() is None, reason="this kernel has CAN; the refusal cannot happen")
def test_socketcan_without_kernel_support_says_so_and_names_the_alternatives() -> None:
    with pytest.raises(CanBusError) as err:
        open_bus(CanConfig("socketcan", "vcan0"), 1)
    text = str(err.value)
    assert "no CAN support" in text and "zswarm_udp" in text and "virtual" in text


@pytest.mark.parametrize("interface", INTERFACES)
class TestBackToBack:
    """The same exchange on every interface this machine has (python-can's back2back habit)."""

    def test_frames_cross_between_two_buses(self, interface: str, udp_channel) -> None:
        channel = {"socketcan": "vcan0", "zswarm_udp": udp_channel(), "virtual": f"b2b{os.getpid()}"}[interface]
        config = CanConfig(interface, channel)
        a, b = open_bus(config, 1), open_bus(config, 1)
        try:
            frames = [SetInputVel(1, v / 4, 0.0) for v in range(-8, 9)]
            for f in frames:
                a.send(to_message(f))
            got = [from_message(b.recv(1.0)) for _ in frames]
            assert got == frames
            assert a.recv(0.05) is None  # no echo of one's own frames
        finally:
            a.shutdown()
            b.shutdown()

    def test_send_frame_is_the_same_frame_as_a_message_sent(self, interface: str, udp_channel) -> None:
        # send_frame takes zswarm_udp's send_data (no can.Message made) and bus.send elsewhere: what the other
        # end reads is the same either way, every field of the message; send_data refuses, as a CAN error, what
        # is not a classic 11-bit data frame (Frame.encode never makes one)
        channel = {"socketcan": "vcan0", "zswarm_udp": udp_channel(), "virtual": f"sf{os.getpid()}"}[interface]
        config = CanConfig(interface, channel)
        a, b = open_bus(config, 1), open_bus(config, 1)
        try:
            frames = [SetInputVel(3, v / 4, 0.5) for v in range(-4, 5)]
            for f in frames:
                send_frame(a, f)
                a.send(to_message(f))
            got = [b.recv(1.0) for _ in range(2 * len(frames))]
            assert [from_message(m) for m in got[::2]] == frames
            for fast, sent in zip(got[::2], got[1::2], strict=True):
                assert (fast.arbitration_id, bytes(fast.data), fast.dlc, fast.is_extended_id, fast.is_remote_frame,
                        fast.is_error_frame) == (sent.arbitration_id, bytes(sent.data), sent.dlc,
                                                 sent.is_extended_id, sent.is_remote_frame, sent.is_error_frame)
                assert abs(fast.timestamp - sent.timestamp) < 1.0
            if interface == "zswarm_udp":
                for arbitration_id, data in ((0x800, b"\x00"), (0x10, bytes(9))):
                    with pytest.raises(can.CanOperationError, match="classic 11-bit"):
                        a.send_data(arbitration_id, data)
        finally:
            a.shutdown()
            b.shutdown()


    def test_recv_frame_reads_what_recv_and_from_message_read(self, interface: str, udp_channel) -> None:
        # recv_frame takes zswarm_udp's recv_data (no can.Message made) and bus.recv elsewhere: beside a bus read
        # the python-can way, the same frames, stamps and refusals, in order, through the same filters
        channel = {"socketcan": "vcan0", "zswarm_udp": udp_channel(), "virtual": f"rf{os.getpid()}"}[interface]
        config = CanConfig(interface, channel)
        a, fast, slow = open_bus(config, 1), open_bus(config, 1), open_bus(config, 1)
        try:
            for bus in (fast, slow):  # node 3's frames only (the agent's filters: its axes)
                bus.set_filters([{"can_id": 3 << 5, "can_mask": 0x7E0, "extended": False}])
            sent = [SetInputVel(3, 0.5), Heartbeat(3, 0, 8), EncoderEstimates(3, 1.5, -2.0)]
            for f in sent:
                a.send(to_message(f))
            a.send(can.Message(arbitration_id=(3 << 5) | 0x1F, data=bytes(8), is_extended_id=False))  # no command
            a.send(can.Message(arbitration_id=(3 << 5) | 0x0D, is_remote_frame=True, is_extended_id=False))
            a.send(to_message(SetInputVel(3, -0.25)))
            a.send(to_message(SetInputVel(4, 1.0)))  # filtered out (last: python-can's recv(0.0) on a bus that
            # filters in userspace, virtual, gives None for it, as for an empty bus)
            time.sleep(0.1)

            def read(bus: can.BusABC, fast_path: bool) -> list:
                out: list = []
                for _ in range(20):
                    try:
                        if fast_path:
                            got = recv_frame(bus)
                        else:
                            msg = bus.recv(0.0)
                            got = None if msg is None else (from_message(msg), msg.timestamp)
                    except ProtocolError as err:
                        out.append(type(err).__name__)
                        continue
                    if got is None:
                        return out
                    out.append(got)
                raise AssertionError(f"more frames than sent: {out}")

            quick, python_can = read(fast, True), read(slow, False)
            assert [x if isinstance(x, str) else x[0] for x in quick] == \
                [*sent, "CanFrameError", "CanFrameError", SetInputVel(3, -0.25)]
            assert [x if isinstance(x, str) else x[0] for x in python_can] == \
                [x if isinstance(x, str) else x[0] for x in quick]
            for q, p in zip(quick, python_can, strict=True):
                if not isinstance(q, str):
                    assert abs(q[1] - p[1]) < 0.05 and q[1] > 0.0  # both stamped on arrival (Unix time)
        finally:
            for bus in (a, fast, slow):
                bus.shutdown()


def test_robots_have_separate_buses(udp_channel) -> None:
    port = udp_channel().rpartition(":")[2]
    config = CanConfig("zswarm_udp", f"239.74.163.{{id}}:{port}")  # the launcher's template: a group per robot
    a, b = open_bus(config, 201), open_bus(config, 202)
    try:
        a.send(to_message(SetInputVel(0, 1.0)))
        assert b.recv(0.2) is None
    finally:
        a.shutdown()
        b.shutdown()


def test_malformed_datagrams_are_counted_and_dropped(udp_channel) -> None:
    bus = can.Bus(interface="zswarm_udp", channel=udp_channel())
    try:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
        good = encode_datagram(can.Message(arbitration_id=0x2D, data=bytes(8), is_extended_id=False), 7)
        for junk in [b"", b"garbage", good[:-1], b"XX" + good[2:]]:
            sock.sendto(junk, (bus.group, bus.port))
        sock.sendto(good, (bus.group, bus.port))
        msg = bus.recv(1.0)
        assert msg is not None and msg.arbitration_id == 0x2D
        assert bus.dropped == 4
        sock.close()
    finally:
        bus.shutdown()
    assert decode_datagram(good)[0] == 7


SENDER = textwrap.dedent("""
    import sys, time, can
    from zswarm.protocol.canbus import CanConfig, open_bus, to_message
    from zswarm.protocol.odrive import SetInputVel
    bus = open_bus(CanConfig("zswarm_udp", sys.argv[1]), 1)
    time.sleep(0.3)
    for i in range(200):
        bus.send(to_message(SetInputVel(1, i / 10.0)))
        time.sleep(0.001)
    bus.shutdown()
""")


def _sniff(stop: threading.Event, seen: dict[str, int], port: int) -> None:
    """Count UDP datagrams to our port per interface with an AF_PACKET socket (root)."""
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x0003))
    s.settimeout(0.1)
    try:
        while not stop.is_set():
            try:
                pkt, addr = s.recvfrom(65535)
            except TimeoutError:
                continue
            ifname = addr[0]
            off = 14 if ifname != "lo" or pkt[12:14] == b"\x08\x00" else 0
            ip = pkt[off:]
            if len(ip) < 28 or ip[0] >> 4 != 4 or ip[9] != 17:
                continue
            ihl = (ip[0] & 0xF) * 4
            if int.from_bytes(ip[ihl + 2 : ihl + 4], "big") == port:
                seen[ifname] = seen.get(ifname, 0) + 1
    finally:
        s.close()


def test_two_processes_exchange_frames_and_nothing_leaves_the_machine(udp_channel) -> None:
    channel = udp_channel()
    port = int(channel.rpartition(":")[2])
    seen: dict[str, int] = {}
    stop = threading.Event()
    sniffer = None
    if os.geteuid() == 0:
        sniffer = threading.Thread(target=_sniff, args=(stop, seen, port), daemon=True)
        sniffer.start()
    bus = open_bus(CanConfig("zswarm_udp", channel), 1)
    try:
        proc = subprocess.Popen([sys.executable, "-c", SENDER, channel])
        got = []
        deadline = time.monotonic() + 15
        while len(got) < 200 and time.monotonic() < deadline:
            msg = bus.recv(0.5)
            if msg is not None:
                got.append(from_message(msg).velocity)
        assert proc.wait(10) == 0
    finally:
        bus.shutdown()
        stop.set()
        if sniffer:
            sniffer.join(2)
    assert got == pytest.approx([i / 10.0 for i in range(200)], abs=1e-6)
    if sniffer is None:
        pytest.skip("frames crossed between processes; proving none left the machine needs root (AF_PACKET)")
    assert seen.get("lo", 0) >= 200, f"the sniffer saw {seen}"
    assert set(seen) == {"lo"}, f"datagrams left through {set(seen) - {'lo'}}"


def _lateness_of_stamp(a: can.BusABC, b: can.BusABC, late: float) -> float:
    """Send a frame on a, read it on b ``late`` seconds later; how far its stamp is from the send time."""
    a.send(to_message(SetInputVel(1, 1.0)))
    sent = time.time()
    time.sleep(late)  # the reader is late, as a stalled world is
    msg = b.recv(1.0)
    assert msg is not None
    return abs(msg.timestamp - sent)


def test_zswarm_udp_stamps_frames_when_they_reach_the_host_not_when_they_are_read(udp_channel) -> None:
    config = CanConfig("zswarm_udp", udp_channel())
    a, b = open_bus(config, 1), open_bus(config, 1)
    try:
        # Linux turns receive timestamping on for the whole host from a deferred work item when the
        # first socket asks (net_enable_timestamp); until it has run, frames are stamped when read.
        deadline = time.monotonic() + 5.0
        while _lateness_of_stamp(a, b, 0.05) > 0.03 and time.monotonic() < deadline:
            pass
        assert _lateness_of_stamp(a, b, 0.3) < 0.05
    finally:
        a.shutdown()
        b.shutdown()
