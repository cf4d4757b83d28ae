"""The world's CAN side: each robot's two emulated axes on that robot's own bus (adapter: python-can).

Incoming frames are decoded strictly; malformed or unknown frames are counted and ignored, frames
for other node ids are counted as foreign, and frames only axes send (heartbeat, encoder) are ignored.

Commands take effect at their *arrival* time on the mission clock (the bus's receive timestamp), not
at the physics step that happens to read them: when the world falls behind the wall clock (a stalled
machine) and catches up, each command is applied at the simulated instant it really arrived, as on a
real axis that runs in real time. Otherwise the catch-up squeezes the gaps between commands and trips
the emulated watchdog although the controller never stopped sending.
"""

from __future__ import annotations

import select
from collections import deque
from collections.abc import Callable, Sequence

import can

from zswarm.errors import ProtocolError
from zswarm.mission.clock import MissionClock
from zswarm.protocol.canbus import recv_frame, send_frame
from zswarm.protocol.odrive import EncoderEstimates, Frame, Heartbeat
from zswarm.sim_bridge.world import Robot

MAX_FRAMES_PER_POLL = 256


class RobotCanPort:
    """``on_apply(robot, frame, t)``, if given, sees every command as it takes effect (benchmarks, experiments)."""

    def __init__(self, robot: Robot, bus: can.BusABC,
                 on_apply: Callable[[Robot, Frame, float], None] | None = None) -> None:
        self.robot, self.bus, self.on_apply = robot, bus, on_apply
        self.received = 0
        self.malformed = 0
        self.foreign = 0
        self.sent = 0
        self.send_errors = 0
        self._pending: deque[tuple[float, Frame]] = deque()

    def poll(self, now: float, clock: MissionClock | None = None, step: float = 0.0, readable: bool = True) -> None:
        """Take every frame waiting on the bus; apply those that arrive before the coming step ends.

        The coming physics step covers mission time (``now``, ``now + step``]; a command that arrived in
        it or before takes effect at the step's start (a zero-order hold, as before any catch-up), later
        ones wait for their step. ``clock`` (the mission's) turns receive timestamps into
        arrival times; without it (unit tests
        stepping faster than real time) every frame applies now. ``readable`` False: the bus is known to hold
        nothing new (:class:`ReadablePorts`), so only the frames already waiting for their step are applied.
        """
        for _ in range(MAX_FRAMES_PER_POLL if readable else 0):
            try:
                got = recv_frame(self.bus)
            except ProtocolError:
                self.received += 1
                self.malformed += 1
                continue
            if got is None:
                break
            self.received += 1
            frame, stamp = got
            if self.robot.axes.get(frame.node_id) is None or isinstance(frame, Heartbeat | EncoderEstimates):
                self.foreign += 1
                continue
            arrival = now if clock is None or not stamp else clock.at(stamp)
            self._pending.append((arrival, frame))
        while self._pending and self._pending[0][0] <= now + step:
            arrival, frame = self._pending.popleft()
            at = min(arrival, now + step)
            self.robot.axes[frame.node_id].handle(frame, at)
            if self.on_apply is not None:
                self.on_apply(self.robot, frame, at)

    def publish(self, now: float) -> None:
        """Send the heartbeats and encoder estimates that are due."""
        for axis in (self.robot.right, self.robot.left):
            for frame in axis.due_frames(now):
                try:
                    send_frame(self.bus, frame)
                    self.sent += 1
                except can.CanError:
                    self.send_errors += 1


# buses whose file descriptor is readable exactly when a frame waits: one datagram or CAN frame per read, nothing
# buffered in userspace (an adapter such as slcan keeps a partly read frame in its own buffer, its fd then empty)
EPOLL_BUSES = frozenset({"LoopbackMulticastBus", "SocketcanBus"})


class ReadablePorts:
    """Which ports' buses hold frames, in one ``epoll_wait`` for them all instead of a read attempt per bus
    (the world polls its 32 buses 200 times a second; most polls find nothing). Only buses of ``EPOLL_BUSES``
    are asked this way; any other (python-can's ``virtual``, a USB adapter) is always taken as readable.
    Closed with :meth:`close`."""

    def __init__(self, ports: Sequence[RobotCanPort]) -> None:
        self.ports = list(ports)
        self._always: list[int] = []
        self._by_fd: dict[int, int] = {}
        self._epoll = select.epoll() if hasattr(select, "epoll") else None
        for k, port in enumerate(self.ports):
            try:
                fd = port.bus.fileno() if type(port.bus).__name__ in EPOLL_BUSES else -1
            except (NotImplementedError, AttributeError, OSError, ValueError):
                fd = -1
            if self._epoll is None or not isinstance(fd, int) or fd < 0:
                self._always.append(k)
                continue
            self._epoll.register(fd, select.EPOLLIN)
            self._by_fd[fd] = k

    def readable(self) -> list[bool]:
        """Per port, whether its bus may hold a frame now (never blocks)."""
        out = [False] * len(self.ports)
        for k in self._always:
            out[k] = True
        if self._epoll is not None and self._by_fd:
            for fd, _ in self._epoll.poll(0):
                out[self._by_fd[fd]] = True
        return out

    def poll(self, now: float, clock: MissionClock | None = None) -> None:
        """Every port's :meth:`RobotCanPort.poll` at ``now``, reading only the buses that hold frames."""
        for port, ready in zip(self.ports, self.readable(), strict=True):
            port.poll(now, clock, readable=ready)

    def close(self) -> None:
        if self._epoll is not None:
            self._epoll.close()
