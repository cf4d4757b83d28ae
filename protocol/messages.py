"""Binary message codecs for everything that crosses Zenoh (pure: bytes in, dataclasses out).

Every message starts with a 4-byte header; all fields are little-endian, floats are IEEE-754 and
must be finite; reserved bits must be zero. Decoding anything else raises
:class:`~zswarm.errors.ProtocolError` (never another exception).

Header (4 bytes): ``0 u8 magic 0x5A ('Z') | 1 u8 version (3) | 2 u8 type | 3 u8 reserved (0)``

| type | message | body after the header (offset: field) | size |
|---|---|---|---|
| 1 | AgentState | 0 u16 robot_id, 2 u32 seq, 6 f64 mission_time, 14 f64 x, 22 f64 y, 30 f64 theta, 38 f64 vx, 46 f64 vy, 54 f64 s_term = \\|O_i\\|^2, 62 f64 s_rate = d\\|O_i\\|^2/dt, 70 u8 flags, 71 u8 m, 72 f64[m] eta | 76 + 8m |
| 2 | RobotPose | 0 u16 robot_id, 2 u32 seq, 6 f64 stamp (mission time), 14 f64 x, 22 f64 y, 30 f64 theta, 38 f64 v, 46 f64 r, 54 u8 flags | 59 |
| 3 | Mission | 0 f64 start_epoch (Unix s), 8 u32 mission_seq, 12 u8 s, 13 u32 n, 17 u8[s] swarm (ASCII key chunk), 17+s u8[n] scenario TOML (UTF-8) | 21 + s + n |
| 4 | AgentDiagnostics | 0 u16 robot_id, 2 u32 seq, 6 f64 mission_time, 14 f64 tick_mean, 22 f64 tick_max (s), 30 u32 ticks, 34 u32 missed, 38 u32 dropped, 42 f64 formation_error, 50 u8 flags, 51 u8 k, 52 {u16 id, f64 age, f64 min_age}[k] (s; -1: never heard) | 56 + 18k |
| 5 | WorldDiagnostics | 0 u32 seq, 4 f64 mission_time, 12 f64 real_time_factor, 20 u32 steps, 24 u32 overruns, 28 u32 contacts, 32 u8 k, 33 {u16 a, u16 b, f64 t, f64 impulse}[k] | 37 + 20k |

Flags: AgentState bit 0 ``FAILSAFE`` (held: wheels commanded to zero), bit 2 ``SLOW_LINKS`` (with FAILSAFE: held
for its own links being slower than it drives on; every agent that hears it holds too); AgentDiagnostics bit 0
``FAILSAFE``, bit 1 ``UNREACHABLE`` (no axis heartbeat); RobotPose none yet.

Counters and sequence numbers are u32 and wrap (:func:`next_seq`, :func:`seq_after`: serial-number
arithmetic, RFC 1982); a sender never fails because it has run long. Every round trip is exact:
``decode(encode(m)) == m`` for every message that encodes, ``encode(decode(b)) == b`` for every ``b``
that decodes (the tests fuzz both).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, TypeVar

from zswarm.errors import ProtocolError
from zswarm.protocol.keys import valid_swarm_name

MAGIC = 0x5A
VERSION = 3  # 2: Mission names its swarm; AgentDiagnostics ages are f64 with each sender's minimum; 3: SLOW_LINKS
HEADER = struct.Struct("<BBBB")
MAX_ETA = 8
MAX_ROBOT_ID = 65535

FLAG_FAILSAFE = 0x01
FLAG_UNREACHABLE = 0x02  # (AgentDiagnostics)
# (AgentState, with FAILSAFE) the agent holds its robot because its own links are slower than it drives on: every
# agent that hears it holds too (zswarm.agent.core), so a swarm on slow links holds as one
FLAG_SLOW_LINKS = 0x04
STATE_FLAGS = FLAG_FAILSAFE | FLAG_SLOW_LINKS
_STATE_FLAG_VALUES = frozenset({0, FLAG_FAILSAFE, FLAG_FAILSAFE | FLAG_SLOW_LINKS})  # (SLOW_LINKS only when held)

Bytes = bytes | bytearray | memoryview
U32 = 1 << 32
Fields = tuple[Any, ...]  # values as struct unpacks them (struct types them no closer)
_M = TypeVar("_M")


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


def _finite(name: str, values: tuple[float, ...] | list[float]) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ProtocolError(f"{name}: field is {v!r}, must be finite")


def _all_finite(values: tuple[float, ...]) -> bool:
    """True only if every value is finite: a NaN or an infinity makes the sum NaN or infinite. (A sum of finite
    values that overflows says False too, which sends the message to the strict path: it decides.)"""
    return math.isfinite(sum(values))


def _built(cls: type[_M], names: tuple[str, ...], values: tuple[object, ...]) -> _M:
    """An instance of the frozen dataclass ``cls`` with its fields ``names`` set to ``values``, as its ``__init__``
    sets them (one dict update instead of a frozen ``__setattr__`` per field: half the cost of a decode)."""
    obj: _M = object.__new__(cls)
    obj.__dict__.update(zip(names, values))  # noqa: B905 (the decoders give every field)
    return obj


def _fast_fields(payload: Bytes, whole: struct.Struct, kind: int) -> Fields | None:
    """Header and fixed body of a ``bytes`` payload in one unpack, if its header is exactly ours; else None
    (the caller then takes the strict path, which says what is wrong)."""
    if type(payload) is not bytes or len(payload) < whole.size:
        return None
    fields = whole.unpack_from(payload)
    if fields[0] != MAGIC or fields[1] != VERSION or fields[2] != kind or fields[3]:
        return None
    return fields


def _header(kind: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, kind, 0)


def _body(payload: Bytes, kind: int, name: str) -> memoryview:
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise ProtocolError(f"{name}: payload must be bytes, got {type(payload).__name__}")
    view = memoryview(payload).cast("B") if isinstance(payload, memoryview) else memoryview(payload)
    if len(view) < HEADER.size:
        raise ProtocolError(f"{name}: {len(view)} bytes is shorter than the {HEADER.size}-byte header")
    magic, version, got, reserved = HEADER.unpack_from(view)
    if magic != MAGIC:
        raise ProtocolError(f"{name}: bad magic 0x{magic:02X} (expected 0x{MAGIC:02X})")
    if version != VERSION:
        raise ProtocolError(f"{name}: unsupported version {version} (this build speaks {VERSION})")
    if got != kind:
        raise ProtocolError(f"{name}: message type {got}, expected {kind}")
    if reserved:
        raise ProtocolError(f"{name}: reserved header byte is {reserved}, must be 0")
    return view[HEADER.size :]


def _expect_size(name: str, body: memoryview, size: int) -> None:
    if len(body) != size:
        raise ProtocolError(f"{name}: body is {len(body)} bytes, expected {size}")


def _check_robot(name: str, robot_id: int, expected: int | None) -> None:
    if robot_id == 0:
        raise ProtocolError(f"{name}: robot id 0 is not valid (ids start at 1)")
    if expected is not None and robot_id != expected:
        raise ProtocolError(f"{name}: robot id {robot_id} disagrees with the key's id {expected}")


def _swarm_bytes(swarm: str) -> bytes:
    """A swarm name as it is on the wire: one Zenoh key chunk (the key space's rule), at most 255 bytes."""
    if not valid_swarm_name(swarm):
        raise ProtocolError(f"Mission: swarm name {swarm!r} must be one key chunk of letters, digits, '_', '-' or '.'")
    return swarm.encode("ascii")


def _check_contacts(contacts: tuple[tuple[object, ...], ...]) -> None:
    for a, b, *_ in contacts:
        if a == 0 or b == 0:
            raise ProtocolError("WorldDiagnostics: contact names robot 0 (ids start at 1)")


def _check_flags(name: str, flags: int, allowed: int) -> None:
    if flags & ~allowed:
        raise ProtocolError(f"{name}: reserved flag bits set (0x{flags:02X})")


def _check_state_flags(flags: int) -> None:
    _check_flags("AgentState", flags, STATE_FLAGS)
    if flags & FLAG_SLOW_LINKS and not flags & FLAG_FAILSAFE:
        raise ProtocolError(f"AgentState: SLOW_LINKS without FAILSAFE (0x{flags:02X}): only a held robot says so")


def _pack_with_items(name: str, kind: int, head: struct.Struct, values: tuple[object, ...], item: struct.Struct,
                     items: tuple[tuple[object, ...], ...], what: str) -> bytes:
    """Header, a fixed head whose last field is the item count, then up to 255 fixed-size items."""
    if len(items) > 255:
        raise ProtocolError(f"{name}: more than 255 {what}")
    try:
        return _header(kind) + head.pack(*values, len(items)) + b"".join(item.pack(*i) for i in items)
    except (struct.error, OverflowError) as err:
        raise ProtocolError(f"{name}: cannot encode: {err}") from err


def _unpack_with_items(name: str, body: memoryview, head: struct.Struct, item: struct.Struct
                       ) -> tuple[Fields, tuple[Fields, ...]]:
    """The inverse of :func:`_pack_with_items` (after the header): (head fields without the count, items)."""
    if len(body) < head.size:
        raise ProtocolError(f"{name}: body is {len(body)} bytes, shorter than {head.size}")
    *fields, k = head.unpack_from(body)
    _expect_size(name, body, head.size + k * item.size)
    return tuple(fields), tuple(item.unpack_from(body, head.size + i * item.size) for i in range(k))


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
        _finite("AgentState", [*floats, *self.eta])
        _check_robot("AgentState", self.robot_id, None)
        _check_state_flags(self.flags)
        try:
            return (_header(self.TYPE) + self._S.pack(self.robot_id, self.seq, *floats, self.flags, len(self.eta))
                    + struct.pack(f"<{len(self.eta)}d", *self.eta))
        except (struct.error, OverflowError) as err:
            raise ProtocolError(f"AgentState: cannot encode: {err}") from err

    @classmethod
    def decode(cls, payload: Bytes, robot_id: int | None = None) -> AgentState:
        fast = _fast_fields(payload, _STATE_WHOLE, cls.TYPE)  # a well-formed message in one unpack (~2 us) ...
        if fast is not None:
            rid, seq, flags, m = fast[4], fast[5], fast[14], fast[15]
            if m <= MAX_ETA and len(payload) == _STATE_WHOLE.size + 8 * m and flags in _STATE_FLAG_VALUES \
                    and rid and (robot_id is None or rid == robot_id):
                eta = _ETA[m].unpack_from(payload, _STATE_WHOLE.size)
                floats = fast[6:14]
                if _all_finite(floats) and _all_finite(eta):
                    return _built(cls, _STATE_FIELDS, (rid, seq, *floats, eta, flags))
        return cls._decode_strictly(payload, robot_id)  # ... anything else: the checks that name what is wrong

    @classmethod
    def _decode_strictly(cls, payload: Bytes, robot_id: int | None) -> AgentState:
        body = _body(payload, cls.TYPE, "AgentState")
        if len(body) < cls._S.size:
            raise ProtocolError(f"AgentState: body is {len(body)} bytes, shorter than {cls._S.size}")
        rid, seq, *floats, flags, m = cls._S.unpack_from(body)
        if m > MAX_ETA:
            raise ProtocolError(f"AgentState: {m} eta components exceed {MAX_ETA}")
        _expect_size("AgentState", body, cls._S.size + 8 * m)
        eta = struct.unpack_from(f"<{m}d", body, cls._S.size)
        _finite("AgentState", [*floats, *eta])
        _check_state_flags(flags)
        _check_robot("AgentState", rid, robot_id)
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
        _finite("RobotPose", floats)
        _check_robot("RobotPose", self.robot_id, None)
        _check_flags("RobotPose", self.flags, 0)
        try:
            return _header(self.TYPE) + self._S.pack(self.robot_id, self.seq, *floats, self.flags)
        except (struct.error, OverflowError) as err:
            raise ProtocolError(f"RobotPose: cannot encode: {err}") from err

    @classmethod
    def decode(cls, payload: Bytes, robot_id: int | None = None) -> RobotPose:
        fast = _fast_fields(payload, _POSE_WHOLE, cls.TYPE)
        if fast is not None and len(payload) == _POSE_WHOLE.size:
            rid, fixed, flags = fast[4], fast[6:12], fast[12]
            if not flags and rid and (robot_id is None or rid == robot_id) and _all_finite(fixed):
                return _built(cls, _POSE_FIELDS, (rid, fast[5], *fixed, 0))
        body = _body(payload, cls.TYPE, "RobotPose")
        _expect_size("RobotPose", body, cls._S.size)
        rid, seq, *floats, flags = cls._S.unpack_from(body)
        _finite("RobotPose", floats)
        _check_flags("RobotPose", flags, 0)
        _check_robot("RobotPose", rid, robot_id)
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
        _finite("Mission", (self.start_epoch,))
        text = self.scenario_toml.encode("utf-8")
        swarm = _swarm_bytes(self.swarm)
        if len(text) > self.MAX_TEXT:
            raise ProtocolError(f"Mission: scenario of {len(text)} bytes exceeds {self.MAX_TEXT}")
        try:
            head = self._S.pack(self.start_epoch, self.mission_seq, len(swarm), len(text))
        except (struct.error, OverflowError) as err:
            raise ProtocolError(f"Mission: cannot encode: {err}") from err
        return _header(self.TYPE) + head + swarm + text

    @classmethod
    def decode(cls, payload: Bytes) -> Mission:
        body = _body(payload, cls.TYPE, "Mission")
        if len(body) < cls._S.size:
            raise ProtocolError(f"Mission: body is {len(body)} bytes, shorter than {cls._S.size}")
        epoch, seq, n_swarm, n = cls._S.unpack_from(body)
        _finite("Mission", (epoch,))
        if n > cls.MAX_TEXT:
            raise ProtocolError(f"Mission: scenario of {n} bytes exceeds {cls.MAX_TEXT}")
        _expect_size("Mission", body, cls._S.size + n_swarm + n)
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
        _finite("AgentDiagnostics", [*floats, *(a for _, *ages in self.neighbour_ages for a in ages)])
        _check_robot("AgentDiagnostics", self.robot_id, None)
        _check_flags("AgentDiagnostics", self.flags, FLAG_FAILSAFE | FLAG_UNREACHABLE)
        values = (self.robot_id, self.seq, self.mission_time, self.tick_mean, self.tick_max, self.ticks, self.missed,
                  self.dropped, self.formation_error, self.flags)
        return _pack_with_items("AgentDiagnostics", self.TYPE, self._S, values, self._NB, self.neighbour_ages,
                                "neighbours")

    @classmethod
    def decode(cls, payload: Bytes, robot_id: int | None = None) -> AgentDiagnostics:
        body = _body(payload, cls.TYPE, "AgentDiagnostics")
        head, ages = _unpack_with_items("AgentDiagnostics", body, cls._S, cls._NB)
        rid, seq, t, mean, peak, ticks, missed, dropped, err, flags = head
        _finite("AgentDiagnostics", [t, mean, peak, err, *(a for _, *pair in ages for a in pair)])
        _check_flags("AgentDiagnostics", flags, FLAG_FAILSAFE | FLAG_UNREACHABLE)
        _check_robot("AgentDiagnostics", rid, robot_id)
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
        _finite("WorldDiagnostics", [self.mission_time, self.real_time_factor,
                                     *(x for c in self.recent_contacts for x in c[2:])])
        _check_contacts(self.recent_contacts)
        values = (self.seq, self.mission_time, self.real_time_factor, self.steps, self.overruns, self.contacts)
        return _pack_with_items("WorldDiagnostics", self.TYPE, self._S, values, self._C, self.recent_contacts,
                                "recent contacts")

    @classmethod
    def decode(cls, payload: Bytes) -> WorldDiagnostics:
        body = _body(payload, cls.TYPE, "WorldDiagnostics")
        (seq, t, rtf, steps, overruns, contacts), recent = _unpack_with_items("WorldDiagnostics", body, cls._S, cls._C)
        _finite("WorldDiagnostics", [t, rtf, *(x for c in recent for x in c[2:])])
        _check_contacts(recent)
        return cls(seq, t, rtf, steps, overruns, contacts, recent)


AnyMessage = AgentState | RobotPose | Mission | AgentDiagnostics | WorldDiagnostics
MESSAGE_TYPES: dict[int, type[AnyMessage]] = {
    cls.TYPE: cls for cls in (AgentState, RobotPose, Mission, AgentDiagnostics, WorldDiagnostics)}


def message_type(payload: Bytes) -> type[AnyMessage]:
    """The message class a payload's header names (for recorders); ProtocolError if none."""
    if not isinstance(payload, bytes | bytearray | memoryview) or len(payload) < HEADER.size:
        raise ProtocolError("payload is shorter than the header")
    magic, version, kind, _ = HEADER.unpack_from(payload)
    if magic != MAGIC or version != VERSION or kind not in MESSAGE_TYPES:
        raise ProtocolError(f"unknown message header {bytes(payload[:4]).hex()}")
    return MESSAGE_TYPES[kind]
