"""``zswarm_udp``: a python-can interface that is a CAN bus between processes on one machine.

For kernels without CAN (this one). Frames travel as UDP multicast datagrams that never leave the
host: the socket sends with ``IP_MULTICAST_IF = 127.0.0.1`` and TTL 0 and joins its group on
127.0.0.1, so the kernel routes the group over loopback, needs no root and no route, and nothing goes
out of eth0 (python-can's own ``udp_multicast`` exposes none of these options and uses eth0 by default).
Registered through python-can's ``can.interface`` entry point, so ``can.Bus(interface="zswarm_udp")``
works like any other interface.

Channel: ``"N"`` (bus number N, port 47400 + N on group 239.74.163.1) or ``"GROUP:PORT"``, optionally
``"...@ADDR"``: send and join on the interface with IPv4 address ADDR instead of loopback (TTL 1), for
hosts on one link such as the project's own network namespaces over a bridge.
Every process on the same channel sees every frame (a broadcast bus, like CAN); a bus does not
receive its own frames unless ``receive_own_messages=True``.

Datagram (little-endian, 27 + n bytes): ``0 2s magic b"ZC" | 2 u8 version 1 | 3 u8 flags (bit 0
extended id, bit 1 remote, bit 2 error frame) | 4 u64 sender | 12 f64 timestamp | 20 u32 arbitration
id | 24 u8 dlc | 25 u8 n | 26 u8[n] data | 26+n u8 0``: classic CAN, a data frame's dlc equal to its
n <= 8 data bytes, a remote frame without data. Malformed datagrams are counted in ``bus.dropped``
and ignored; a socket error while receiving is counted in ``bus.receive_errors`` (the world and the
agents report both).

Filters (``can_filters``) are applied in the kernel, as SocketCAN applies them: compiled to a BPF socket
filter (:mod:`zswarm.protocol.udp_filter`, Linux), so a reader never wakes for a datagram it does not want
(``bus.kernel_filter``); the same program drops the bus's own datagrams, which multicast loops back to it,
unless it receives its own messages (``bus.kernel_own_drop``). They are checked again on each datagram's id before a Message is made (the only
check where the platform has no socket filters); what that check drops -- with the kernel filter, only
datagrams queued before the filters were set -- is counted in ``bus.filtered``.

Received frames carry the kernel's receive time (SO_TIMESTAMP), as socketcan's do, so a reader that
was stalled still knows when each frame arrived. Linux switches receive timestamping on for the host
from a deferred work item when the first socket asks for it; frames that arrive before it has run are
stamped when read (the first milliseconds after the first bus on an otherwise idle host opens).
"""

from __future__ import annotations

import ctypes
import os
import select
import socket
import struct
import sys
import time
from typing import Any

import can

from zswarm.protocol.udp_filter import compile_filters, pack_program

DEFAULT_GROUP = "239.74.163.1"
BASE_PORT = 47400
_HEAD = struct.Struct("<2sBBQdIBB")
_ID = struct.Struct("<I")
MAGIC = b"ZC"
VERSION = 1


# Linux's SO_TIMESTAMP (29; Python's socket module does not export it): a struct timeval per datagram
SO_TIMESTAMP = getattr(socket, "SO_TIMESTAMP", 29 if sys.platform.startswith("linux") else None)
_ANCILLARY = socket.CMSG_SPACE(16)
SO_ATTACH_FILTER, SO_DETACH_FILTER = (26, 27) if sys.platform.startswith("linux") else (None, None)
_TIMEVAL = struct.Struct("@ll")


def _kernel_time(ancillary: list[tuple[int, int, bytes]]) -> float:
    """The kernel's SO_TIMESTAMP of a datagram (time.time() when the platform gives none)."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMP and len(data) >= _TIMEVAL.size:
            sec, usec = _TIMEVAL.unpack_from(data)
            return float(sec + usec * 1e-6)
    return time.time()


def parse_channel(channel: Any) -> tuple[str, int, str]:
    text, _, address = str(channel).partition("@")
    address = address or "127.0.0.1"
    if ":" in text:
        group, _, port = text.rpartition(":")
    else:
        group, port = DEFAULT_GROUP, str(BASE_PORT + int(text)) if text.isdigit() else ""
    try:
        port_n = int(port)
        packed = socket.inet_aton(group)
        socket.inet_aton(address)
    except (ValueError, OSError):
        raise can.CanInterfaceNotImplementedError(
            f"zswarm_udp channel {channel!r}: expected a bus number or GROUP:PORT, optionally @ADDR") from None
    if not (224 <= packed[0] <= 239) or not 0 < port_n < 65536:
        raise can.CanInterfaceNotImplementedError(
            f"zswarm_udp channel {text!r}: group must be IPv4 multicast, port 1..65535")
    return group, port_n, address


def encode_datagram(msg: can.Message, sender: int) -> bytes:
    data = bytes(msg.data or b"")
    flags = (1 if msg.is_extended_id else 0) | (2 if msg.is_remote_frame else 0) | (4 if msg.is_error_frame else 0)
    return _HEAD.pack(MAGIC, VERSION, flags, sender, msg.timestamp or time.time(), msg.arbitration_id,
                      msg.dlc, len(data)) + data + b"\x00"


def parse_datagram(raw: bytes) -> tuple[int, int, int, int, bytes] | None:
    """A datagram's (sender, flags, arbitration id, dlc, data), or None if it is not a well-formed classic CAN frame
    (module docstring)."""
    if len(raw) < _HEAD.size + 1:
        return None
    magic, version, flags, sender, _, arb, dlc, n = _HEAD.unpack_from(raw)
    if magic != MAGIC or version != VERSION or flags & ~7 or n > 64 or len(raw) != _HEAD.size + n + 1:
        return None
    if raw[-1] != 0 or arb > 0x1FFFFFFF or (not flags & 1 and arb > 0x7FF) or dlc > 8 or n > 8:
        return None  # classic CAN: at most 8 data bytes
    if (flags & 2 and n != 0) or (not flags & 6 and dlc != n):
        return None  # a remote frame carries no data; a data frame's dlc is its data's length
    return sender, flags, arb, dlc, raw[_HEAD.size : _HEAD.size + n]


def decode_datagram(raw: bytes) -> tuple[int, can.Message] | None:
    parsed = parse_datagram(raw)
    if parsed is None:
        return None
    sender, flags, arb, dlc, data = parsed
    msg = can.Message(timestamp=_HEAD.unpack_from(raw)[4], arbitration_id=arb, is_extended_id=bool(flags & 1),
                      is_remote_frame=bool(flags & 2), is_error_frame=bool(flags & 4), dlc=dlc, data=data,
                      check=False)
    return sender, msg


class LoopbackMulticastBus(can.BusABC):
    """A CAN bus over loopback-only UDP multicast (see the module docstring)."""

    def __init__(self, channel: Any = 0, receive_own_messages: bool = False, **kwargs: Any) -> None:
        self.group, self.port, self.address = parse_channel(channel)
        loopback = self.address == "127.0.0.1"
        where = "loopback only" if loopback else f"on the link of {self.address}"
        self.channel_info = f"zswarm_udp {self.group}:{self.port} ({where})"
        self.receive_own_messages = receive_own_messages
        self._sender = int.from_bytes(os.urandom(8), "little")
        self.dropped = 0  # malformed datagrams
        self.receive_errors = 0  # OSErrors from the socket while open (reported by the bus's users)
        self.filtered = 0  # datagrams the filters dropped in userspace
        self.kernel_filter = False  # the filters run in the kernel (a BPF socket filter)
        self.kernel_own_drop = False  # the kernel drops this bus's own datagrams (receive_own_messages off)
        self.last_receive_error: str | None = None
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if hasattr(socket, "SO_REUSEPORT"):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            sock.bind((self.group, self.port))
            iface = socket.inet_aton(self.address)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(self.group) + iface)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, iface)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0 if loopback else 1)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            if SO_TIMESTAMP is not None:  # kernel receive timestamps, as socketcan gives
                sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMP, 1)
            sock.setblocking(False)
        except OSError as err:
            sock.close()
            raise can.CanInitializationError(f"zswarm_udp {self.group}:{self.port}: {err}") from err
        self._sock = sock
        super().__init__(channel=channel, **kwargs)

    def fileno(self) -> int:
        return self._sock.fileno()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        try:
            self._sock.sendto(encode_datagram(msg, self._sender), (self.group, self.port))
        except OSError as err:
            raise can.CanOperationError(f"zswarm_udp send failed: {err}") from err

    def send_data(self, arbitration_id: int, data: bytes) -> None:
        """A classic data frame with an 11-bit id, sent as :meth:`send` sends ``can.Message(arbitration_id=...,
        data=data, is_extended_id=False)``, the same datagram, without making the message (the world sends
        7,000 frames a second at 32 robots: :func:`zswarm.protocol.canbus.send_frame`)."""
        if not 0 <= arbitration_id <= 0x7FF or len(data) > 8:
            raise can.CanOperationError(f"zswarm_udp: frame 0x{arbitration_id:X} with {len(data)} bytes is not "
                                        "a classic 11-bit data frame")
        n = len(data)
        try:
            self._sock.sendto(_HEAD.pack(MAGIC, VERSION, 0, self._sender, time.time(), arbitration_id, n, n)
                              + data + b"\x00", (self.group, self.port))
        except OSError as err:
            raise can.CanOperationError(f"zswarm_udp send failed: {err}") from err

    def _read(self) -> tuple[bytes, list[tuple[int, int, bytes]]] | None:
        """One datagram and its ancillary data, without waiting; None: nothing waiting, or a socket error (counted
        in ``receive_errors``, never mistaken for "no frame" silently)."""
        try:
            raw, ancillary, _, _ = self._sock.recvmsg(256, _ANCILLARY)
        except BlockingIOError:
            return None
        except OSError as err:
            if not self._is_shutdown:
                self.receive_errors += 1
                self.last_receive_error = str(err)
            return None
        return raw, ancillary

    def _wanted(self, raw: bytes) -> tuple[int, int, int, int, bytes] | None:
        """A datagram parsed, if it passes the filters, is well formed and is not this bus's own (unless it
        receives its own messages); each refusal counted as the module docstring says."""
        if self._filters is not None and not self._id_passes(raw):
            self.filtered += 1  # as a kernel filter would: never made into a frame
            return None
        parsed = parse_datagram(raw)
        if parsed is None:
            self.dropped += 1
            return None
        if parsed[0] == self._sender and not self.receive_own_messages:
            return None
        return parsed

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            if remaining != 0.0:  # a poll (timeout 0) goes straight to the non-blocking read: one syscall
                try:
                    ready, _, _ = select.select([self._sock], [], [], remaining)
                except (OSError, ValueError):  # closed underneath us during shutdown
                    return None, False
                if not ready:
                    return None, False
            errors = self.receive_errors
            got = self._read()
            if got is None:
                if self.receive_errors != errors:
                    # a socket that keeps failing stays readable: back off instead of spinning until the timeout
                    time.sleep(0.1 if remaining is None else min(remaining, 0.1))
                    return None, False
                if remaining == 0.0 or self._is_shutdown:
                    return None, False
                continue
            raw, ancillary = got
            parsed = self._wanted(raw)
            if parsed is None:
                continue
            _, flags, arb, dlc, data = parsed
            msg = can.Message(timestamp=_kernel_time(ancillary), arbitration_id=arb, is_extended_id=bool(flags & 1),
                              is_remote_frame=bool(flags & 2), is_error_frame=bool(flags & 4), dlc=dlc, data=data,
                              check=False, channel=self.channel_info)  # stamped when it reached this host
            return msg, self._filters is not None

    def recv_data(self) -> tuple[int, bytes, float, int] | None:
        """The next frame waiting, without waiting and without a ``can.Message``: ``(arbitration_id, data,
        timestamp, flags)`` (flags as in the datagram: bit 0 extended id, bit 1 remote, bit 2 error frame), the
        same frames :meth:`recv` gives, filtered and counted alike; None: none waiting (the agents read 200
        encoder frames a second each while predict's odometry runs, the world 2 commands per robot per tick:
        :func:`zswarm.protocol.canbus.recv_frame`)."""
        while True:
            got = self._read()
            if got is None:
                return None
            raw, ancillary = got
            parsed = self._wanted(raw)
            if parsed is not None:
                return parsed[2], parsed[4], _kernel_time(ancillary), parsed[1]

    def _apply_filters(self, filters: Any) -> None:
        """Attach the filters to the socket as a BPF program (python-can calls this from ``set_filters``, also
        with none at start); unless the bus receives its own messages, the program also drops the datagrams
        this bus sent, which the kernel loops back to it (``bus.kernel_own_drop``)."""
        if SO_ATTACH_FILTER is None or SO_DETACH_FILTER is None:  # (both or neither)
            raise NotImplementedError  # python-can then filters every Message; ours filter the datagrams
        exclude = None if self.receive_own_messages else self._sender
        if not filters and exclude is None:
            if self.kernel_filter or self.kernel_own_drop:
                self._sock.setsockopt(socket.SOL_SOCKET, SO_DETACH_FILTER, 0)
            self.kernel_filter = self.kernel_own_drop = False
            return
        program = compile_filters(filters or (), exclude)
        code = ctypes.create_string_buffer(pack_program(program))  # the kernel copies it during the call
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, SO_ATTACH_FILTER,
                                  struct.pack("@HP", len(program), ctypes.addressof(code)))
        except OSError as err:
            if not filters:  # only the own-frame drop: the userspace sender check does the same, a little dearer
                self.kernel_filter = self.kernel_own_drop = False
                return
            raise can.CanOperationError(f"zswarm_udp: the kernel refused the filters {filters}: {err}") from err
        self.kernel_filter = bool(filters)
        self.kernel_own_drop = exclude is not None

    def _id_passes(self, raw: bytes) -> bool:
        """python-can's filter rule (``BusABC._matches_filters``) on a datagram's id, before any decoding; a
        datagram too short to hold one passes, to be counted as malformed."""
        if len(raw) < _HEAD.size:
            return True
        arb, extended = _ID.unpack_from(raw, 20)[0], bool(raw[3] & 1)
        for f in self._filters or ():
            if "extended" in f and f["extended"] != extended:
                continue
            if (f["can_id"] ^ arb) & f["can_mask"] == 0:
                return True
        return False

    def shutdown(self) -> None:
        if not self._is_shutdown:
            self._sock.close()
        super().shutdown()
