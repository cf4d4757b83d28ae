"""What every Zenoh message codec (:mod:`zswarm.protocol.messages`) shares: the header, the strict checks, the fast path.

Header (4 bytes, the table in :mod:`zswarm.protocol.messages`): ``u8 magic 0x5A, u8 version, u8 type, u8 reserved``.
A decoder takes a well-formed ``bytes`` payload in one unpack (:func:`fast_fields`, :func:`built`); anything else
goes the strict way (:func:`body_of` and the checks), which raises :class:`~zswarm.errors.ProtocolError` naming what
is wrong. Encoders run the same checks, so nothing that would not decode is ever sent.
"""

from __future__ import annotations

import math
import struct
from typing import Any, TypeVar

from zswarm.errors import ProtocolError

MAGIC = 0x5A
# 2: Mission names its swarm; AgentDiagnostics ages are f64 with each sender's minimum; 3: SLOW_LINKS; 4: LATE_POSES
VERSION = 4
HEADER = struct.Struct("<BBBB")

Bytes = bytes | bytearray | memoryview
Fields = tuple[Any, ...]  # values as struct unpacks them (struct types them no closer)
_M = TypeVar("_M")


def check_finite(name: str, values: tuple[float, ...] | list[float]) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ProtocolError(f"{name}: field is {v!r}, must be finite")


def all_finite(values: tuple[float, ...]) -> bool:
    """True only if every value is finite: a NaN or an infinity makes the sum NaN or infinite. (A sum of finite
    values that overflows says False too, which sends the message to the strict path: it decides.)"""
    return math.isfinite(sum(values))


def built(cls: type[_M], names: tuple[str, ...], values: tuple[object, ...]) -> _M:
    """An instance of the frozen dataclass ``cls`` with its fields ``names`` set to ``values``, as its ``__init__``
    sets them (one dict update instead of a frozen ``__setattr__`` per field: half the cost of a decode)."""
    obj: _M = object.__new__(cls)
    obj.__dict__.update(zip(names, values))  # noqa: B905 (the decoders give every field)
    return obj


def fast_fields(payload: Bytes, whole: struct.Struct, kind: int) -> Fields | None:
    """Header and fixed body of a ``bytes`` payload in one unpack, if its header is exactly ours; else None
    (the caller then takes the strict path, which says what is wrong)."""
    if type(payload) is not bytes or len(payload) < whole.size:
        return None
    fields = whole.unpack_from(payload)
    if fields[0] != MAGIC or fields[1] != VERSION or fields[2] != kind or fields[3]:
        return None
    return fields


def header_bytes(kind: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, kind, 0)


def body_of(payload: Bytes, kind: int, name: str) -> memoryview:
    """The body after a header that is exactly ours for message type ``kind``; ProtocolError naming what is not."""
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


def expect_size(name: str, body: memoryview, size: int) -> None:
    if len(body) != size:
        raise ProtocolError(f"{name}: body is {len(body)} bytes, expected {size}")


def check_robot(name: str, robot_id: int, expected: int | None) -> None:
    if robot_id == 0:
        raise ProtocolError(f"{name}: robot id 0 is not valid (ids start at 1)")
    if expected is not None and robot_id != expected:
        raise ProtocolError(f"{name}: robot id {robot_id} disagrees with the key's id {expected}")


def check_flags(name: str, flags: int, allowed: int) -> None:
    if flags & ~allowed:
        raise ProtocolError(f"{name}: reserved flag bits set (0x{flags:02X})")


def pack_with_items(name: str, kind: int, head: struct.Struct, values: tuple[object, ...], item: struct.Struct,
                    items: tuple[tuple[object, ...], ...], what: str) -> bytes:
    """Header, a fixed head whose last field is the item count, then up to 255 fixed-size items."""
    if len(items) > 255:
        raise ProtocolError(f"{name}: more than 255 {what}")
    try:
        return header_bytes(kind) + head.pack(*values, len(items)) + b"".join(item.pack(*i) for i in items)
    except (struct.error, OverflowError) as err:
        raise ProtocolError(f"{name}: cannot encode: {err}") from err


def unpack_with_items(name: str, body: memoryview, head: struct.Struct, item: struct.Struct
                      ) -> tuple[Fields, tuple[Fields, ...]]:
    """The inverse of :func:`pack_with_items` (after the header): (head fields without the count, items)."""
    if len(body) < head.size:
        raise ProtocolError(f"{name}: body is {len(body)} bytes, shorter than {head.size}")
    *fields, k = head.unpack_from(body)
    expect_size(name, body, head.size + k * item.size)
    return tuple(fields), tuple(item.unpack_from(body, head.size + i * item.size) for i in range(k))
