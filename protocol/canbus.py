"""The one place that opens a CAN bus, for every interface (adapter: imports python-can).

| interface | where | channel |
|---|---|---|
| ``socketcan`` | a kernel with CAN: a robot's ``can0``, a developer's ``vcan0`` | interface name, may contain ``{id}`` |
| ``zswarm_udp`` | a kernel without CAN (this machine): a bus between processes on loopback | bus number, default ``{id}`` |
| ``virtual`` | inside one process (unit tests) | any name, default ``zswarm{id}`` |
| any other of python-can's | a USB adapter: ``slcan``, ``gs_usb``, ``pcan``, ``kvaser``, ... | the adapter's (its driver's default) |

Every interface python-can knows is accepted: its own list and the ``can.interface`` entry points
(``can.interfaces.VALID_INTERFACES``; ``zswarm_udp`` is one of those). Configuration is layered like
python-can's: CLI flags > environment (``ZSWARM_CAN_INTERFACE``, ``ZSWARM_CAN_CHANNEL``) > defaults.
``{id}`` in a channel is the robot id, so one setting serves every robot of a simulation (each robot has
its own bus). The robot's axes (node ids, direction, gear) are part of its scenario's ``[robot]`` table,
not of the bus. A bus that cannot open -- no device, no driver library, a kernel without CAN -- is one
:class:`CanBusError` line naming the interface and the channel.
"""

from __future__ import annotations

import argparse
import errno
import os
import socket
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import can
import can.interfaces

from zswarm.errors import ZswarmError
from zswarm.protocol.odrive import Frame, decode_frame

INTERFACES: tuple[str, ...] = tuple(sorted(can.interfaces.VALID_INTERFACES))  # python-can's, entry points included
DEFAULT_CHANNELS = {"socketcan": "can0", "zswarm_udp": "{id}", "virtual": "zswarm{id}"}  # others: their driver's


class CanBusError(ZswarmError, OSError):
    """A CAN bus cannot be opened as configured (the message says why and what to use instead)."""


@dataclass(frozen=True)
class CanConfig:
    interface: str = "zswarm_udp"
    channel: str | None = None  # None: the interface's default

    def __post_init__(self) -> None:
        if self.interface not in INTERFACES:
            raise CanBusError(f"CAN interface {self.interface!r} is not one of python-can's: {', '.join(INTERFACES)}")

    def channel_for(self, robot_id: int) -> str | None:
        """Robot ``robot_id``'s channel (None: the driver's own default, for an adapter without one here)."""
        template = self.channel if self.channel is not None else DEFAULT_CHANNELS.get(self.interface)
        return None if template is None else template.replace("{id}", str(robot_id))


def can_config(cli: argparse.Namespace | None = None, env: Mapping[str, str] | None = None) -> CanConfig:
    """CLI (``--can-interface``, ``--can-channel``) > env (``ZSWARM_CAN_INTERFACE``, ``ZSWARM_CAN_CHANNEL``) > defaults."""
    env = os.environ if env is None else env
    interface = getattr(cli, "can_interface", None) or env.get("ZSWARM_CAN_INTERFACE") or CanConfig.interface
    channel = getattr(cli, "can_channel", None) or env.get("ZSWARM_CAN_CHANNEL") or None
    return CanConfig(interface, channel)


def socketcan_unavailable_reason() -> str | None:
    """None when this kernel can open AF_CAN sockets, else why not."""
    family = getattr(socket, "AF_CAN", None)
    if family is None:
        return "this Python has no AF_CAN support"
    try:
        socket.socket(family, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as err:
        if err.errno in (errno.EAFNOSUPPORT, errno.EPROTONOSUPPORT):
            return f"this kernel has no CAN support (AF_CAN: {os.strerror(err.errno)})"
        return f"AF_CAN socket failed: {err}"
    return None


def open_bus(config: CanConfig, robot_id: int, **kwargs: Any) -> can.BusABC:
    """Open robot ``robot_id``'s bus. Raises CanBusError with the reason and the alternatives."""
    channel = config.channel_for(robot_id)
    if config.interface == "socketcan":
        reason = socketcan_unavailable_reason()
        if reason is not None:
            raise CanBusError(
                f"cannot open socketcan channel {channel!r}: {reason}. On this machine use "
                "--can-interface zswarm_udp (between processes, loopback only) or virtual (one process); "
                "a real bus needs a kernel with CAN (see docs: the QEMU VM for hardware-in-the-loop tests)")
    try:
        return can.Bus(interface=config.interface, channel=channel, **kwargs)
    except Exception as err:  # drivers raise anything (CanError, OSError, serial's, even NameError): one line
        reason = " ".join(str(err).split()) or type(err).__name__
        raise CanBusError(f"cannot open CAN interface {config.interface} channel {channel!r}: {reason}") from err


def send_frame(bus: can.BusABC, frame: Frame) -> None:
    """Encode one frame strictly and send it: through the bus's own ``send_data(arbitration_id, data)`` where it
    has one (``zswarm_udp``: the same datagram, without a ``can.Message``), else ``bus.send``. Raises what
    :meth:`Frame.encode` and the bus raise (CanFrameError, can.CanError)."""
    arbitration_id, data = frame.encode()
    send_data = getattr(bus, "send_data", None)
    if send_data is not None:
        send_data(arbitration_id, data)
    else:
        bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))


def recv_frame(bus: can.BusABC) -> tuple[Frame, float] | None:
    """The next frame waiting on the bus, without waiting, decoded strictly, and its receive time (the bus's
    timestamp, Unix seconds; 0.0 where the interface gives none); None: nothing waiting. Through the bus's own
    ``recv_data()`` where it has one (``zswarm_udp``: the same frames, without a ``can.Message``), else
    ``bus.recv(0.0)`` (which, where python-can filters in userspace -- the ``virtual`` bus --, also gives None
    when the frame it read was filtered out: the frames behind it wait for the next call). Raises CanFrameError
    (a ProtocolError) for a frame that is not one of ours (it is consumed: the next call reads the next one), and
    what the bus raises (can.CanError)."""
    recv_data = getattr(bus, "recv_data", None)
    if recv_data is not None:
        got = recv_data()
        if got is None:
            return None
        arbitration_id, data, stamp, flags = got
        return decode_frame(arbitration_id, data, is_extended_id=bool(flags & 1),
                            is_remote_frame=bool(flags & 6)), stamp
    msg = bus.recv(0.0)
    if msg is None:
        return None
    return from_message(msg), msg.timestamp


def to_message(frame: Frame) -> can.Message:
    arbitration_id, data = frame.encode()
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)


def from_message(msg: can.Message) -> Frame:
    """Strict: raises CanFrameError (a ProtocolError) for anything that is not one of our frames."""
    return decode_frame(msg.arbitration_id, bytes(msg.data), is_extended_id=msg.is_extended_id,
                        is_remote_frame=msg.is_remote_frame or msg.is_error_frame)
