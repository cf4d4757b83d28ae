"""Every robot's CAN bus as one candump log (python-can's own writer), flushed every half second.

Interface names are ``can<i>`` for robot i, so ``python -m cantools decode`` with the project's DBC
(``protocol/odrive_cansimple.dbc``) names every signal of a run's ``can.log``.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Protocol

import can

from zswarm.protocol.canbus import CanConfig, open_bus
from zswarm.records.npylog import FLUSH_PERIOD
from zswarm.runtime.closing import Closing


class _Receiver(Protocol):
    """What takes the named messages: python-can's listeners, and :class:`CanRecording` itself."""

    def on_message_received(self, msg: can.Message) -> None: ...


class _ChannelNamer(can.Listener):
    def __init__(self, writer: _Receiver, name: str) -> None:
        self.writer, self.name = writer, name

    def on_message_received(self, msg: can.Message) -> None:
        msg.channel = self.name
        self.writer.on_message_received(msg)


class CanRecording(Closing):
    """Every robot's bus, logged by python-can's candump writer into one ``can.log``."""

    def __init__(self, path: Path, config: CanConfig, robot_ids: list[int]) -> None:
        self.buses = [open_bus(config, rid, receive_own_messages=False) for rid in robot_ids]
        self.writer = can.CanutilsLogWriter(str(path))  # (what can.Logger opens for a .log)
        self._lock = threading.Lock()
        self.count = 0
        self._last_flush = time.monotonic()
        listeners = [_ChannelNamer(self, f"can{rid}") for rid in robot_ids]
        self.notifiers = [can.Notifier(bus, [lst], timeout=0.1) for bus, lst in zip(self.buses, listeners, strict=True)]

    def on_message_received(self, msg: can.Message) -> None:
        with self._lock:
            self.writer.on_message_received(msg)
            self.count += 1
            if time.monotonic() - self._last_flush > FLUSH_PERIOD:
                self.writer.file.flush()
                self._last_flush = time.monotonic()

    def close(self) -> None:
        for n in self.notifiers:
            n.stop()
        for b in self.buses:
            b.shutdown()
        with self._lock:
            self.writer.stop()

