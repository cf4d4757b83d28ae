"""The command an agent gave its robot, on Zenoh for whoever watches (adapter; the ROS 2 bridge's ``cmd_vel``).

The tick's :class:`~zswarm.protocol.command_message.AgentCommand` goes on ``agent/<id>/command`` at most
``REPORT_HZ`` times a mission second (the ROS 2 bridge publishes at 20 Hz by default; at 50 Hz every tick's
report cost a 32-robot swarm 12 % of a core, ``zswarm bench ros2``), and only while a subscriber matches the key
(Zenoh's matching status, looked at once a second): the swarm itself never needs it, and an agent nobody watches
pays one clock read a tick for it.
"""

from __future__ import annotations

import math
import time

import zenoh

from zswarm.agent.core import TickOutput
from zswarm.errors import ProtocolError
from zswarm.protocol.command_message import COMMAND_FAILSAFE, COMMAND_NO_LAW, AgentCommand
from zswarm.protocol.messages import next_seq

RECHECK = 1.0  # s between looks at the publisher's matching status
REPORT_HZ = 25.0  # reports a mission second at most: the bridge's default rate (20 Hz) and some


class CommandReport:
    def __init__(self, session: zenoh.Session, key: str, robot_id: int) -> None:
        self.robot_id = robot_id
        self._pub = session.declare_publisher(key, express=False)
        self._wanted, self._next_look, self.seq, self.sent, self.failed = False, 0.0, 0, 0, 0
        self._next_report = float("-inf")  # mission time of the next report
        self.last_error = ""

    def report(self, out: TickOutput) -> None:
        """Publish the tick's command if anyone listens."""
        now = time.monotonic()
        if now >= self._next_look:
            # (zenoh's stub says bool; it returns a MatchingStatus, whose .matching is the bool)
            self._wanted, self._next_look = self._pub.matching_status.matching, now + RECHECK  # type: ignore[attr-defined]
        if not self._wanted or out.now < self._next_report:
            return
        self._next_report = out.now + 1.0 / REPORT_HZ - 1e-9  # (a tick a hair early still reports)
        c, sp = out.command, out.setpoints
        flags = (COMMAND_FAILSAFE if out.failsafe else 0) | (COMMAND_NO_LAW if c is None else 0)
        v, r = (0.0, 0.0) if c is None or not (math.isfinite(c.v) and math.isfinite(c.r)) else (c.v, c.r)
        self.seq = next_seq(self.seq)
        try:
            self._pub.put(AgentCommand(self.robot_id, self.seq, out.now, v, r, sp.omega_right, sp.omega_left,
                                       flags).encode())
        except (ProtocolError, zenoh.ZError) as err:  # (a non-finite setpoint, a closed session): counted, never
            self.failed += 1                          # the tick's concern
            self.last_error = str(err)
            return
        self.sent += 1

    def close(self) -> None:
        self._pub.undeclare()
