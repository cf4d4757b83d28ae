"""Binary message codecs for everything that crosses Zenoh (pure: bytes in, dataclasses out).

Every message starts with a 4-byte header; all fields are little-endian, floats are IEEE-754 and
must be finite; reserved bits must be zero. Decoding anything else raises
:class:`~zswarm.errors.ProtocolError` (never another exception).

Header (4 bytes): ``0 u8 magic 0x5A ('Z') | 1 u8 version (4) | 2 u8 type | 3 u8 reserved (0)``

| type | message | body after the header (offset: field) | size |
|---|---|---|---|
| 1 | AgentState | 0 u16 robot_id, 2 u32 seq, 6 f64 mission_time, 14 f64 x, 22 f64 y, 30 f64 theta, 38 f64 vx, 46 f64 vy, 54 f64 s_term = \\|O_i\\|^2, 62 f64 s_rate = d\\|O_i\\|^2/dt, 70 u8 flags, 71 u8 m, 72 f64[m] eta | 76 + 8m |
| 2 | RobotPose | 0 u16 robot_id, 2 u32 seq, 6 f64 stamp (mission time), 14 f64 x, 22 f64 y, 30 f64 theta, 38 f64 v, 46 f64 r, 54 u8 flags | 59 |
| 3 | Mission | 0 f64 start_epoch (Unix s), 8 u32 mission_seq, 12 u8 s, 13 u32 n, 17 u8[s] swarm (ASCII key chunk), 17+s u8[n] scenario TOML (UTF-8) | 21 + s + n |
| 4 | AgentDiagnostics | 0 u16 robot_id, 2 u32 seq, 6 f64 mission_time, 14 f64 tick_mean, 22 f64 tick_max (s), 30 u32 ticks, 34 u32 missed, 38 u32 dropped, 42 f64 formation_error, 50 u8 flags, 51 u8 k, 52 {u16 id, f64 age, f64 min_age}[k] (s; -1: never heard) | 56 + 18k |
| 5 | WorldDiagnostics | 0 u32 seq, 4 f64 mission_time, 12 f64 real_time_factor, 20 u32 steps, 24 u32 overruns, 28 u32 contacts, 32 u8 k, 33 {u16 a, u16 b, f64 t, f64 impulse}[k] | 37 + 20k |
| 6 | AgentCommand | :mod:`zswarm.protocol.command_message` (the command an agent gave its robot) | 51 |

Flags: AgentState bit 0 ``FAILSAFE`` (held: wheels commanded to zero), bit 2 ``SLOW_LINKS`` (with FAILSAFE: held
for its own links being slower than it drives on), bit 3 ``LATE_POSES`` (with FAILSAFE: held for its own poses
coming late); every agent that hears either holds too, at most one of them is set; AgentDiagnostics bit 0
``FAILSAFE``, bit 1 ``UNREACHABLE`` (no axis heartbeat); RobotPose none yet.

Counters and sequence numbers are u32 and wrap (:func:`next_seq`, :func:`seq_after`: serial-number
arithmetic, RFC 1982); a sender never fails because it has run long. Every round trip is exact:
``decode(encode(m)) == m`` for every message that encodes, ``encode(decode(b)) == b`` for every ``b``
that decodes (the tests fuzz both).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field, fields
from typing import ClassVar

from zswarm.errors import ProtocolError
from zswarm.protocol.command_message import AgentCommand
from zswarm.protocol.keys import valid_swarm_name
from zswarm.protocol.message_codec import (
    HEADER,
    MAGIC,
    VERSION,
    Bytes,
    all_finite,
    body_of,
    built,
    check_finite,
    check_flags,
    check_robot,
    expect_size,
    fast_fields,
    header_bytes,
    pack_with_items,
    unpack_with_items,
)

MAX_ETA = 8

FLAG_FAILSAFE = 0x01
FLAG_UNREACHABLE = 0x02  # (AgentDiagnostics)
# (AgentState, with FAILSAFE) the agent holds its robot because its own links are slower than it drives on: every
# agent that hears it holds too (zswarm.agent.holds.held_with), so a swarm on slow links holds as one
FLAG_SLOW_LINKS = 0x04
# (AgentState, with FAILSAFE) the agent holds its robot because its own poses come late (its pose timeout, or
# not yet on time again): every agent that hears it holds too, so a saturated machine holds the swarm as one
FLAG_LATE_POSES = 0x08
HOLDS_SWARM = FLAG_SLOW_LINKS | FLAG_LATE_POSES  # a state with either: every agent that hears it holds
STATE_FLAGS = FLAG_FAILSAFE | HOLDS_SWARM
# (SLOW_LINKS and LATE_POSES only when held, one at a time: a hold has one reason)
_STATE_FLAG_VALUES = frozenset({0, FLAG_FAILSAFE, FLAG_FAILSAFE | FLAG_SLOW_LINKS, FLAG_FAILSAFE | FLAG_LATE_POSES})

U32 = 1 << 32


def next_seq(seq: int) -> int:
    """The sequence number after ``seq``, wrapping at 2**32."""
    return (seq + 1) % U32


def seq_after(a: int, b: int) -> bool:
    """True when ``a`` comes after ``b`` in wrapping u32 sequence space (RFC 1982 serial numbers)."""
    return a != b and (a - b) % U32 < U32 // 2


# a sender that starts again counts from 1: numbers falling back by more than this (half a second of states at
# 50 Hz, far more than any reordering) with a newer stamp are a restart, not a counter gone wrong
RESTART_DROP = 25


def seq_restarted(a: int, b: int) -> bool:
    """True when ``a`` fell back from ``b`` by more than :data:`RESTART_DROP`: its sender started again."""
    return not seq_after(a, b) and (b - a) % U32 > RESTART_DROP


def u32(count: int) -> int:
    """A counter as it goes on the wire: modulo 2**32 (it wraps, it never fails to encode)."""
    return count % U32


def _swarm_bytes(swarm: str) -> bytes:
    """A swarm name as it is on the wire: one Zenoh key chunk (the key space's rule), at most 255 bytes."""
    if not valid_swarm_name(swarm):
        raise ProtocolError(f"Mission: swarm name {swarm!r} must be one key chunk of letters, digits, '_', '-' or '.'")
    return swarm.encode("ascii")


def _check_contacts(contacts: tuple[tuple[object, ...], ...]) -> None:
    for a, b, *_ in contacts:
        if a == 0 or b == 0:
            raise ProtocolError("WorldDiagnostics: contact names robot 0 (ids start at 1)")


def _check_state_flags(flags: int) -> None:
    check_flags("AgentState", flags, STATE_FLAGS)
    if flags & HOLDS_SWARM and not flags & FLAG_FAILSAFE:
        raise ProtocolError(f"AgentState: SLOW_LINKS or LATE_POSES without FAILSAFE (0x{flags:02X}): only a held "
                            f"robot says so")
    if flags & HOLDS_SWARM == HOLDS_SWARM:
        raise ProtocolError(f"AgentState: both SLOW_LINKS and LATE_POSES (0x{flags:02X}): a hold has one reason")


@dataclass(frozen=True)
class AgentState:
    """What an agent shares every tick (type 1)."""

    TYPE: ClassVar[int] = 1
    _S: ClassVar[struct.Struct] = struct.Struct("<HIddddddddBB")
    robot_id: int
    seq: int
    mission_time: float
    x: float
    y: float
    theta: float
    vx: float
    vy: float
    s_term: float
    s_rate: float
    eta: tuple[float, ...] = ()
    flags: int = 0

    def encode(self) -> bytes:
        if len(self.eta) > MAX_ETA:
            raise ProtocolError(f"AgentState: {len(self.eta)} eta components exceed {MAX_ETA}")
        floats = (self.mission_time, self.x, self.y, self.theta, self.vx, self.vy, self.s_term, self.s_rate)
        check_finite("AgentState", [*floats, *self.eta])
        check_robot("AgentState", self.robot_id, None)
        _check_state_flags(self.flags)
        try:
            return (header_bytes(self.TYPE) + self._S.pack(self.robot_id, self.seq, *floats, self.flags, len(self.eta))
                    + struct.pack(f"<{len(self.eta)}d", *self.eta))
        except (struct.error, OverflowError) as err:
            raise ProtocolError(f"AgentState: cannot encode: {err}") from err

    @classmethod
    def decode(cls, payload: Bytes, robot_id: int | None = None) -> AgentState:
        fast = fast_fields(payload, _STATE_WHOLE, cls.TYPE)  # a well-formed message in one unpack (~2 us) ...
        if fast is not None:
            rid, seq, flags, m = fast[4], fast[5], fast[14], fast[15]
            if m <= MAX_ETA and len(payload) == _STATE_WHOLE.size + 8 * m and flags in _STATE_FLAG_VALUES \
                    and rid and (robot_id is None or rid == robot_id):
                eta = _ETA[m].unpack_from(payload, _STATE_WHOLE.size)
                floats = fast[6:14]
                if all_finite(floats) and all_finite(eta):
                    return built(cls, _STATE_FIELDS, (rid, seq, *floats, eta, flags))
        return cls._decode_strictly(payload, robot_id)  # ... anything else: the checks that name what is wrong

    @classmethod
    def _decode_strictly(cls, payload: Bytes, robot_id: int | None) -> AgentState:
        body = body_of(payload, cls.TYPE, "AgentState")
        if len(body) < cls._S.size:
            raise ProtocolError(f"AgentState: body is {len(body)} bytes, shorter than {cls._S.size}")
        rid, seq, *floats, flags, m = cls._S.unpack_from(body)
        if m > MAX_ETA:
            raise ProtocolError(f"AgentState: {m} eta components exceed {MAX_ETA}")
        expect_size("AgentState", body, cls._S.size + 8 * m)
        eta = struct.unpack_from(f"<{m}d", body, cls._S.size)
        check_finite("AgentState", [*floats, *eta])
        _check_state_flags(flags)
        check_robot("AgentState", rid, robot_id)
        mission_time, x, y, theta, vx, vy, s_term, s_rate = floats
        return cls(rid, seq, mission_time, x, y, theta, vx, vy, s_term, s_rate, eta=tuple(eta), flags=flags)


_STATE_WHOLE = struct.Struct("<BBBB" + AgentState._S.format[1:])  # header and fixed body
_ETA = [struct.Struct(f"<{m}d") for m in range(MAX_ETA + 1)]
_STATE_FIELDS = tuple(f.name for f in fields(AgentState))


@dataclass(frozen=True)
class RobotPose:
    """A robot's pose as its localisation publishes it (type 2)."""

    TYPE: ClassVar[int] = 2
    _S: ClassVar[struct.Struct] = struct.Struct("<HIddddddB")
    robot_id: int
    seq: int
    stamp: float
    x: float
    y: float
    theta: float
    v: float = 0.0
    r: float = 0.0
    flags: int = 0

    def encode(self) -> bytes:
        floats = (self.stamp, self.x, self.y, self.theta, self.v, self.r)
        check_finite("RobotPose", floats)
        check_robot("RobotPose", self.robot_id, None)
        check_flags("RobotPose", self.flags, 0)
        try:
            return header_bytes(self.TYPE) + self._S.pack(self.robot_id, self.seq, *floats, self.flags)
        except (struct.error, OverflowError) as err:
            raise ProtocolError(f"RobotPose: cannot encode: {err}") from err

    @classmethod
    def decode(cls, payload: Bytes, robot_id: int | None = None) -> RobotPose:
        fast = fast_fields(payload, _POSE_WHOLE, cls.TYPE)
        if fast is not None and len(payload) == _POSE_WHOLE.size:
            rid, fixed, flags = fast[4], fast[6:12], fast[12]
            if not flags and rid and (robot_id is None or rid == robot_id) and all_finite(fixed):
                return built(cls, _POSE_FIELDS, (rid, fast[5], *fixed, 0))
        body = body_of(payload, cls.TYPE, "RobotPose")
        expect_size("RobotPose", body, cls._S.size)
        rid, seq, *floats, flags = cls._S.unpack_from(body)
        check_finite("RobotPose", floats)
        check_flags("RobotPose", flags, 0)
        check_robot("RobotPose", rid, robot_id)
        stamp, x, y, theta, v, r = floats
        return cls(rid, seq, stamp, x, y, theta, v, r, flags=flags)


_POSE_WHOLE = struct.Struct("<BBBB" + RobotPose._S.format[1:])
_POSE_FIELDS = tuple(f.name for f in fields(RobotPose))


@dataclass(frozen=True)
class Mission:
    """The mission every agent runs (type 3): the swarm it is for, the resolved scenario TOML, the start epoch.

    ``start_epoch`` is the Unix time of mission time 0, on which every agent's clock agrees. Decoding
    decodes (sizes, UTF-8, a valid swarm name); whether the scenario parses and passes the theorem's
    conditions is decided once, where a mission is accepted (:func:`zswarm.scenarios.loader.parse_scenario_text`).
    """

    TYPE: ClassVar[int] = 3
    _S: ClassVar[struct.Struct] = struct.Struct("<dIBI")
    MAX_TEXT: ClassVar[int] = 1 << 20
    start_epoch: float
    mission_seq: int
    scenario_toml: str
    swarm: str

    def encode(self) -> bytes:
        check_finite("Mission", (self.start_epoch,))
        text = self.scenario_toml.encode("utf-8")
        swarm = _swarm_bytes(self.swarm)
        if len(text) > self.MAX_TEXT:
            raise ProtocolError(f"Mission: scenario of {len(text)} bytes exceeds {self.MAX_TEXT}")
        try:
            head = self._S.pack(self.start_epoch, self.mission_seq, len(swarm), len(text))
        except (struct.error, OverflowError) as err:
            raise ProtocolError(f"Mission: cannot encode: {err}") from err
        return header_bytes(self.TYPE) + head + swarm + text

    @classmethod
    def decode(cls, payload: Bytes) -> Mission:
        body = body_of(payload, cls.TYPE, "Mission")
        if len(body) < cls._S.size:
            raise ProtocolError(f"Mission: body is {len(body)} bytes, shorter than {cls._S.size}")
        epoch, seq, n_swarm, n = cls._S.unpack_from(body)
        check_finite("Mission", (epoch,))
        if n > cls.MAX_TEXT:
            raise ProtocolError(f"Mission: scenario of {n} bytes exceeds {cls.MAX_TEXT}")
        expect_size("Mission", body, cls._S.size + n_swarm + n)
        at = cls._S.size + n_swarm
        try:
            swarm = bytes(body[cls._S.size : at]).decode("ascii")
            text = bytes(body[at:]).decode("utf-8")
        except UnicodeDecodeError as err:
            raise ProtocolError(f"Mission: text is not UTF-8: {err}") from err
        _swarm_bytes(swarm)
        return cls(epoch, seq, text, swarm)


@dataclass(frozen=True)
class AgentDiagnostics:
    """An agent's periodic tick statistics (type 4).

    ``neighbour_ages``: (id, age of its latest state, smallest age seen since the agent started), in s; -1 =
    never heard. A negative minimum means that sender's clock runs ahead of this agent's.
    """

    TYPE: ClassVar[int] = 4
    _S: ClassVar[struct.Struct] = struct.Struct("<HIdddIIIdBB")
    _NB: ClassVar[struct.Struct] = struct.Struct("<Hdd")
    robot_id: int
    seq: int
    mission_time: float
    tick_mean: float
    tick_max: float
    ticks: int
    missed: int
    dropped: int
    formation_error: float
    flags: int = 0
    neighbour_ages: tuple[tuple[int, float, float], ...] = field(default=())

    def encode(self) -> bytes:
        floats = (self.mission_time, self.tick_mean, self.tick_max, self.formation_error)
        check_finite("AgentDiagnostics", [*floats, *(a for _, *ages in self.neighbour_ages for a in ages)])
        check_robot("AgentDiagnostics", self.robot_id, None)
        check_flags("AgentDiagnostics", self.flags, FLAG_FAILSAFE | FLAG_UNREACHABLE)
        values = (self.robot_id, self.seq, self.mission_time, self.tick_mean, self.tick_max, self.ticks, self.missed,
                  self.dropped, self.formation_error, self.flags)
        return pack_with_items("AgentDiagnostics", self.TYPE, self._S, values, self._NB, self.neighbour_ages,
                                "neighbours")

    @classmethod
    def decode(cls, payload: Bytes, robot_id: int | None = None) -> AgentDiagnostics:
        body = body_of(payload, cls.TYPE, "AgentDiagnostics")
        head, ages = unpack_with_items("AgentDiagnostics", body, cls._S, cls._NB)
        rid, seq, t, mean, peak, ticks, missed, dropped, err, flags = head
        check_finite("AgentDiagnostics", [t, mean, peak, err, *(a for _, *pair in ages for a in pair)])
        check_flags("AgentDiagnostics", flags, FLAG_FAILSAFE | FLAG_UNREACHABLE)
        check_robot("AgentDiagnostics", rid, robot_id)
        return cls(rid, seq, t, mean, peak, ticks, missed, dropped, err, flags, ages)


@dataclass(frozen=True)
class WorldDiagnostics:
    """The world's periodic report (type 5). ``recent_contacts``: (robot a, robot b, time, impulse)."""

    TYPE: ClassVar[int] = 5
    _S: ClassVar[struct.Struct] = struct.Struct("<IddIIIB")
    _C: ClassVar[struct.Struct] = struct.Struct("<HHdd")
    seq: int
    mission_time: float
    real_time_factor: float
    steps: int
    overruns: int
    contacts: int
    recent_contacts: tuple[tuple[int, int, float, float], ...] = field(default=())

    def encode(self) -> bytes:
        check_finite("WorldDiagnostics", [self.mission_time, self.real_time_factor,
                                     *(x for c in self.recent_contacts for x in c[2:])])
        _check_contacts(self.recent_contacts)
        values = (self.seq, self.mission_time, self.real_time_factor, self.steps, self.overruns, self.contacts)
        return pack_with_items("WorldDiagnostics", self.TYPE, self._S, values, self._C, self.recent_contacts,
                                "recent contacts")

    @classmethod
    def decode(cls, payload: Bytes) -> WorldDiagnostics:
        body = body_of(payload, cls.TYPE, "WorldDiagnostics")
        (seq, t, rtf, steps, overruns, contacts), recent = unpack_with_items("WorldDiagnostics", body, cls._S, cls._C)
        check_finite("WorldDiagnostics", [t, rtf, *(x for c in recent for x in c[2:])])
        _check_contacts(recent)
        return cls(seq, t, rtf, steps, overruns, contacts, recent)


AnyMessage = AgentState | RobotPose | Mission | AgentDiagnostics | WorldDiagnostics | AgentCommand
MESSAGE_TYPES: dict[int, type[AnyMessage]] = {
    cls.TYPE: cls for cls in (AgentState, RobotPose, Mission, AgentDiagnostics, WorldDiagnostics, AgentCommand)}


def message_type(payload: Bytes) -> type[AnyMessage]:
    """The message class a payload's header names (for recorders); ProtocolError if none."""
    if not isinstance(payload, bytes | bytearray | memoryview) or len(payload) < HEADER.size:
        raise ProtocolError("payload is shorter than the header")
    magic, version, kind, _ = HEADER.unpack_from(payload)
    if magic != MAGIC or version != VERSION or kind not in MESSAGE_TYPES:
        raise ProtocolError(f"unknown message header {bytes(payload[:4]).hex()}")
    return MESSAGE_TYPES[kind]
