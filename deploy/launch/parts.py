"""The parts a launch is composed of, each a context manager (entered on one ``ExitStack``).

- :class:`RouterProcess`: enter starts ``zswarm router`` and waits until it listens; exit stops it.
- :class:`ChildGroup`: enter starts the world, then the agents; exit stops the agents first (wheels to
  zero), then, a pause later, the world, and SIGKILLs what is left.
- :class:`Capture`: enter opens the MCAP/live bridge and the CAN log, as asked; exit closes them.

The launcher also enters a Zenoh session (:func:`zswarm.protocol.zenoh_session.open_session`), the
:class:`~zswarm.recording.recorder.Recorder` and the :class:`~zswarm.protocol.mission_service.MissionServer`.
An ``ExitStack`` unwinds in reverse, so the order of entering is the order of the guarantees: the
recorders are entered before the children, hence still record the agents' last frames on the way out.
"""

from __future__ import annotations

import signal
import socket
import threading
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import zenoh

from zswarm.deploy.launch.processes import Child, stop_in_order
from zswarm.errors import ZswarmError
from zswarm.protocol.canbus import CanConfig
from zswarm.protocol.keys import KeySpace
from zswarm.runtime.closing import Closing


def wait_for_port(port: int, timeout: float, host: str = "127.0.0.1") -> bool:
    """True once something accepts TCP connections on host:port (False after ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex((host, port)) == 0:
                return True
        time.sleep(0.05)
    return False


class RouterProcess:
    """``zswarm router`` as a child process, listening on ``host:port`` once entered."""

    def __init__(self, command: list[str], host: str, port: int, log_path: Path, timeout: float = 20.0) -> None:
        self.child = Child("router", command, log_path)
        self.host, self.port, self.timeout = host, port, timeout

    def __enter__(self) -> RouterProcess:
        self.child.start()
        if not wait_for_port(self.port, self.timeout, self.host):
            self.child.signal(signal.SIGKILL)
            raise ZswarmError(f"the embedded Zenoh router did not listen on {self.host}:{self.port}: "
                              f"{''.join(self.child.last_lines())}")
        return self

    def __exit__(self, *exc: object) -> None:
        stop_in_order([[self.child]])


class ChildGroup:
    """Children started in ``start`` order and stopped group by group (``stop_groups``, ``pause`` s apart), then
    any left SIGKILLed."""

    def __init__(self, start: list[Child], stop_groups: list[list[Child]], pause: float = 0.0) -> None:
        self.start, self.stop_groups, self.pause = start, stop_groups, pause

    def __enter__(self) -> ChildGroup:
        for child in self.start:
            child.start()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            stop_in_order(self.stop_groups, pause=self.pause)
        finally:
            for child in {id(c): c for c in [*self.start, *(c for g in self.stop_groups for c in g)]}.values():
                if child.running:
                    child.kill9()


def wait_until_ready(session: zenoh.Session, keys: KeySpace, expected: dict[str, Child], timeout: float,
                     stop: threading.Event) -> list[str]:
    """Wait until every still running child in ``expected`` (liveliness key -> child) has declared its token.

    Returns the names of those that were not ready in time (empty: all ready). A child that has already
    exited is not waited for; the supervisor reports it as a crash.
    """
    deadline = time.monotonic() + timeout
    while True:
        present = {str(r.ok.key_expr) for r in session.liveliness().get(f"{keys.prefix}/**", timeout=1.0)
                   if r.ok is not None}
        missing = [child.name for key, child in expected.items() if key not in present and child.running]
        if not missing or stop.is_set() or time.monotonic() > deadline:
            return missing
        stop.wait(0.1)


class Capture(Closing):
    """The optional recordings of a launch: the Foxglove bridge (MCAP and/or live WebSocket) and the CAN log.

    Entered before the mission goes out: the bridge takes the mission's start epoch from the mission itself.
    """

    def __init__(self, session: zenoh.Session, keys: KeySpace, out: Path, record: bool, live_port: int | None,
                 can: CanConfig, robot_ids: Iterable[int]) -> None:
        self.session, self.keys, self.out = session, keys, out
        self.record, self.live_port = record, live_port
        self.can, self.robot_ids = can, list(robot_ids)
        self.bridge: Any = None
        self.can_log: Any = None

    def __enter__(self) -> Capture:
        if self.record or self.live_port is not None:
            from zswarm.recording.foxglove import FoxgloveBridge

            self.bridge = FoxgloveBridge(self.session, self.keys, live_port=self.live_port,
                                         mcap=self.out / "recording.mcap" if self.record else None)
            if self.bridge.live_port is not None:
                print(f"Foxglove live view: open ws://127.0.0.1:{self.bridge.live_port} in the Foxglove app",
                      flush=True)
        if self.record:
            from zswarm.recording.canlog import CanRecording

            self.can_log = CanRecording(self.out / "can.log", self.can, self.robot_ids)
        return self

    def close(self) -> None:
        try:
            if self.bridge is not None:
                self.bridge.close()
        finally:
            if self.can_log is not None:
                self.can_log.close()

    def summary(self) -> dict[str, Any]:
        """What ``summary.json`` says about the recordings (empty without ``--record``)."""
        out: dict[str, Any] = {}
        if self.record and self.bridge is not None:
            out = {"mcap": "recording.mcap", "messages": dict(sorted(self.bridge.counts.items())),
                   "dropped": self.bridge.dropped}
        if self.can_log is not None:
            out.update({"can_log": "can.log", "can_frames": self.can_log.count})
        return out
