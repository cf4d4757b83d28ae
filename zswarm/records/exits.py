"""What the world and each agent print as their last line at a clean exit: a typed record, one JSON object.

The process writes :func:`exit_line`; the launcher, the benchmarks and the tests read it back with
:func:`read_exit` -- the same fields by the same code both ways. A killed process prints none (its counts then
come from its last diagnostics). Reading is strict: a line with a field missing, unknown or of the wrong kind
is not this record (the last line that is one wins), so a changed record cannot be half read.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

from zswarm.errors import ZswarmError

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


log = logging.getLogger(__name__)


class RecordError(ZswarmError, ValueError):
    """A record's JSON lacks a field, has one it does not know, or one of the wrong kind."""


def _is(value: object, hint: Any) -> bool:
    """Whether a JSON value has the kind a field's type hint names (its outer kind: int, float, str, list, dict)."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_is(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is Any:
        return True
    if hint is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    kind = origin or hint
    return isinstance(value, kind)


@dataclass
class AgentExit:
    """An agent's own counts, which no network can alter (``zswarm agent``'s last line)."""

    KIND: ClassVar[str] = "agent"
    robot: int
    mission: int | None  # the mission's sequence number it ran (None: none adopted)
    ticks: int
    missed: int  # ticks that started a period late
    stalls: list[list[float]]  # [mission time, lateness] of every loop stall over 0.1 s (the first 1000)
    states_sent: int
    frames_sent: int
    received: dict[str, int]  # samples taken from each kind of receive queue
    dropped: dict[str, int]  # messages and frames dropped, by reason
    can_receive_errors: int
    can_malformed: int
    joined_without: list[int]  # robots still never heard when the join timeout ran out
    scheduling: str
    ages: dict[str, dict[str, float]]  # per sender: states taken, their mean and largest age (s)
    command_latency: dict[str, float] | None  # pose sample time to its command's send: n, p50, p99, max, mean (s)
    compensation: dict[str, Any]  # the mode, and what the model and the guard did
    impairment: dict[str, Any] | None  # what an impaired agent applied and its links did (None: not impaired)
    stall_count: int = 0  # every loop stall over 0.1 s (``stalls`` lists the first 1000)
    held: dict[str, int] = field(default_factory=dict)  # ticks held at zero, by hold (agent.holds.Hold, lower case)


@dataclass
class WorldExit:
    """The world's own account of its run (``zswarm sim``'s last line); its physics is in its truth record."""

    KIND: ClassVar[str] = "world"
    steps: int
    mission_time: float
    real_time_factor: float
    overruns: int  # physics steps that started late
    max_lateness: float  # s
    stalls: list[list[float]]  # [mission time, lateness] of every loop stall over 0.1 s (the first 1000)
    watchdog_trips: dict[str, list[float]]  # per robot: the mission times its axes' watchdogs tripped
    contacts: list[dict[str, Any]]  # the first 1000 (``contact_count``: all)
    wall_touches: int
    can: dict[str, dict[str, int]]  # per robot's bus: frames received, malformed, foreign, sent, dropped, errors
    scheduling: str = field(default="")
    contact_count: int = 0
    stall_count: int = 0  # every loop stall over 0.1 s (``stalls`` lists the first 1000)


R = TypeVar("R", bound="DataclassInstance")


def exit_line(record: DataclassInstance) -> str:
    """The record as the one JSON line its process prints last."""
    return json.dumps(dataclasses.asdict(record))


def parse_record(kind: type[R], obj: object) -> R:
    """A ``kind`` record (any of these dataclasses, or another with a ``KIND``) from its JSON form, strictly: every
    field there, no other, each of its kind (:class:`RecordError` names what is wrong)."""
    what = getattr(kind, "KIND", kind.__name__)
    if not isinstance(obj, dict):
        raise RecordError(f"{what} record: expected a JSON object, got {type(obj).__name__}")
    fields = dataclasses.fields(kind)
    required = {f.name for f in fields if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
    if missing := sorted(required - obj.keys()):
        raise RecordError(f"{what} record: missing {', '.join(missing)}")
    if unknown := sorted(obj.keys() - {f.name for f in fields}):
        raise RecordError(f"{what} record: unknown {', '.join(unknown)}")
    hints = typing.get_type_hints(kind)
    for name, value in obj.items():
        if not _is(value, hints[name]):
            raise RecordError(f"{what} record: {name} = {value!r} is not a {hints[name]}")
    return kind(**obj)


def lines_from_end(path: Path, block: int = 1 << 18) -> Iterator[str]:
    """The lines of ``path``, last first, read a ``block`` at a time from its end (a service's log of days is
    never read whole for its last lines). Raises OSError."""
    with path.open("rb") as fh:
        pos = fh.seek(0, 2)
        head = b""
        while pos > 0:
            step = min(block, pos)
            pos -= step
            fh.seek(pos)
            lines = (fh.read(step) + head).split(b"\n")
            head = lines[0]  # (maybe the end of a line that starts in the block before)
            for line in reversed(lines[1:]):
                yield line.decode("utf-8", errors="replace")
        yield head.decode("utf-8", errors="replace")


def read_exit(path: Path, kind: type[R]) -> R | None:
    """The last line of ``path`` (a process's log) that is a ``kind`` record; None if there is none (the process
    was killed, or its log cannot be read)."""
    try:
        for line in lines_from_end(path):
            if not line.startswith("{"):
                continue
            try:
                return parse_record(kind, json.loads(line))
            except json.JSONDecodeError:
                continue
            except RecordError as err:  # a line of the process's own, not this record: said, then skipped
                log.warning("%s: %s", path, err)
                continue
    except OSError:
        return None
    return None
