"""The value types of every command's options: each says what it accepts, in one line, when a value is not that.

An option's type is its own validation: argparse calls it with the text given and reports its
:class:`argparse.ArgumentTypeError` as ``zswarm CMD: error: argument --OPTION: MESSAGE`` (exit status 2), so a
hostile value (negative, zero, nan, inf, huge, text, empty) never reaches the code that would use it. What
depends on two options or on the scenario is checked where the settings are built (:class:`UsageError`).

Paths a process writes are written only if they are absent or of the kind named (a regular file, a folder):
never a device, a socket or a folder put where a file was meant, which a rename would have replaced.
"""

from __future__ import annotations

import argparse
import math
import stat
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from zswarm.errors import ZswarmError

T = TypeVar("T")
MAX_UNIX_TIME = 1e11  # s: year 5138; any later start epoch is a typo
MAX_ROBOTS = 65535  # the messages' u16 robot id
LIVE_PORT = 8765  # the Foxglove live view's WebSocket port on 127.0.0.1 (Foxglove's own default)
MAX_SECONDS = 1e12  # s of mission time (a duration past this is a typo; 1e12 itself is valid and simply long)


class UsageError(ZswarmError, ValueError):
    """An option's value, valid alone, is not with the others or the scenario; names the option."""

    def __init__(self, option: str, message: str) -> None:
        super().__init__(f"argument {option}: {message}")
        self.option = option


class Value:
    """An argparse type: ``convert`` the text, then ``check`` it; either failing says ``accepts``."""

    def __init__(self, accepts: str, convert: Callable[[str], T], check: Callable[[T], bool] = lambda _: True) -> None:
        self.accepts, self._convert, self._check = accepts, convert, check
        self.__name__ = accepts  # (argparse names a type by it)

    def __call__(self, text: str) -> object:
        try:
            value = self._convert(text)
            ok = self._check(value)
        except (ValueError, OverflowError, TypeError):
            ok = False
        if not ok:
            raise argparse.ArgumentTypeError(f"expected {self.accepts}, got {text!r}")
        return value

    def __repr__(self) -> str:
        return f"Value({self.accepts!r})"


def _interval(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return "finite"


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False,
           unit: str = "") -> Value:
    """A finite float in the interval given (an open end excludes its bound)."""
    def check(v: float) -> bool:
        return (math.isfinite(v) and (lo is None or (v > lo if lo_open else v >= lo))
                and (hi is None or (v < hi if hi_open else v <= hi)))
    suffix = f" {unit}" if unit else ""
    return Value(f"a number {_interval(lo, hi, lo_open, hi_open)}{suffix}", float, check)


def integer(lo: int, hi: int, what: str = "a whole number") -> Value:
    def convert(text: str) -> int:
        return int(text.strip())
    return Value(f"{what} in {lo}..{hi}", convert, lambda v: lo <= v <= hi)


def number_list(item: Value) -> Value:
    """Comma-separated values, each of ``item``; a refusal names the item that is not."""
    accepts = f"a comma-separated list of {item.accepts}"

    def convert(text: str) -> tuple[object, ...]:
        out = []
        for x in text.split(","):
            try:
                out.append(item(x))
            except argparse.ArgumentTypeError as err:
                raise argparse.ArgumentTypeError(f"expected {accepts}, got {text!r}: {x!r} is not one") from err
        return tuple(out)
    return Value(accepts, convert, lambda v: len(v) > 0)


def choice_list(what: str, allowed: tuple[str, ...]) -> Value:
    """Comma-separated values, each one of ``allowed``."""
    return Value(f"a comma-separated list of {what}s ({', '.join(allowed)})", lambda t: tuple(t.split(",")),
                 lambda v: all(x in allowed for x in v))


AGENT_HZ = number(0.0, 1000.0, lo_open=True, unit="Hz")
SHARE_HZ = number(0.0, 1000.0, unit="Hz (at most --rate; 0: every state to every agent)")
TICK_OFFSET = number(0.0, 1.0, hi_open=True, unit="s (less than a period)")
HZ = number(0.0, 10_000.0, lo_open=True, unit="Hz")
SECONDS = number(0.0, MAX_SECONDS, lo_open=True, unit="s")
# a process's own duration: a launcher gives its children a margin beyond the mission's (the world one more second)
CHILD_SECONDS = number(0.0, 2 * MAX_SECONDS, lo_open=True, unit="s")
SECONDS_OR_ZERO = number(0.0, MAX_SECONDS, unit="s")
UNIX_TIME = number(0.0, MAX_UNIX_TIME, unit="s (a Unix time)")
SHARE = number(0.0, 1.0, unit="(a share of what is received)")
TIME_SCALE = number(0.0, 1e6, lo_open=True, unit="(wall seconds per mission second)")
PORT = integer(0, 65535, "a TCP port")
PRIORITY = integer(0, 99, "a SCHED_FIFO priority (0: normal scheduling)")
ROBOT_ID = integer(1, MAX_ROBOTS, "a robot id")
ROBOTS = integer(1, MAX_ROBOTS, "a number of robots")
COUNT = integer(1, 10**9, "a count")
RING = integer(3, 4096, "a ring's number of robots")
U32 = integer(0, 2**32 - 1, "a 32-bit unsigned number")


def _text(text: str) -> str:
    if not text.strip() or "\x00" in text:
        raise ValueError(text)
    return text


TEXT = Value("a non-empty text", _text)


def _path(text: str) -> Path:
    if not text or "\x00" in text:
        raise ValueError(text)
    return Path(text)


def _kind(path: Path) -> int | None:
    try:
        return path.stat().st_mode
    except FileNotFoundError:
        return None
    except OSError:
        return -1


def writable_file(path: Path) -> bool:
    """``path`` may be written as a file: absent, or a regular file."""
    mode = _kind(path)
    return mode is None or (mode >= 0 and stat.S_ISREG(mode))


def writable_folder(path: Path) -> bool:
    """``path`` may be written into as a folder: absent, or a folder."""
    mode = _kind(path)
    return mode is None or (mode >= 0 and stat.S_ISDIR(mode))


# a path as given, read where it is used (which names it if it is missing: a container's paths are not the host's)
PATH = Value("a path", lambda text: str(_path(text)) and text)
OUT_FILE = Value("a path to write a file at (absent, or a regular file)", _path, writable_file)
OUT_FOLDER = Value("a folder to write into (absent, or a folder)", _path, writable_folder)
IN_FILE = Value("an existing regular file", _path, lambda p: p.is_file())
IN_FOLDER = Value("an existing folder", _path, lambda p: p.is_dir())
