"""The command an agent gave its robot (type 6, pure), for whoever watches (the ROS 2 bridge's ``cmd_vel``).

| type | message | body after the header (offset: field) | size |
|---|---|---|---|
| 6 | AgentCommand | 0 u16 robot_id, 2 u32 seq, 6 f64 mission_time, 14 f64 v (m/s), 22 f64 r (rad/s), 30 f64 omega_right, 38 f64 omega_left (rad/s at the wheels), 46 u8 flags | 51 |

``v``, ``r``: the law's command of the tick, eq. (19) (both 0 with ``NO_LAW``: the law gave none); ``omega_*``: what
the wheels were given, after the collision guard, the fail-safe and the wheels' saturation. Flags: bit 0
``FAILSAFE`` (wheels commanded to zero), bit 4 ``NO_LAW``. An agent publishes it only while someone listens
(:mod:`zswarm.agent.process`): the swarm itself never needs it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import ClassVar

from zswarm.errors import ProtocolError
from zswarm.protocol.message_codec import (
    Bytes,
    body_of,
    check_finite,
    check_flags,
    check_robot,
    expect_size,
    header_bytes,
)

COMMAND_FAILSAFE = 0x01
COMMAND_NO_LAW = 0x10
COMMAND_FLAGS = COMMAND_FAILSAFE | COMMAND_NO_LAW


@dataclass(frozen=True)
class AgentCommand:
    """The command an agent gave its robot at a tick (type 6)."""

    TYPE: ClassVar[int] = 6
    _S: ClassVar[struct.Struct] = struct.Struct("<HIdddddB")
    robot_id: int
    seq: int
    mission_time: float
    v: float
    r: float
    omega_right: float
    omega_left: float
    flags: int = 0

    def encode(self) -> bytes:
        floats = (self.mission_time, self.v, self.r, self.omega_right, self.omega_left)
        check_finite("AgentCommand", floats)
        check_robot("AgentCommand", self.robot_id, None)
        check_flags("AgentCommand", self.flags, COMMAND_FLAGS)
        try:
            return header_bytes(self.TYPE) + self._S.pack(self.robot_id, self.seq, *floats, self.flags)
        except (struct.error, OverflowError) as err:
            raise ProtocolError(f"AgentCommand: cannot encode: {err}") from err

    @classmethod
    def decode(cls, payload: Bytes, robot_id: int | None = None) -> AgentCommand:
        body = body_of(payload, cls.TYPE, "AgentCommand")
        expect_size("AgentCommand", body, cls._S.size)
        rid, seq, *floats, flags = cls._S.unpack_from(body)
        check_finite("AgentCommand", floats)
        check_flags("AgentCommand", flags, COMMAND_FLAGS)
        check_robot("AgentCommand", rid, robot_id)
        t, v, r, w_right, w_left = floats
        return cls(rid, seq, t, v, r, w_right, w_left, flags)
