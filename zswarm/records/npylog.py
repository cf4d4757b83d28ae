"""A record log that is a valid ``.npy`` file at every moment while it grows: cheap to write, exact, crash-safe.

Rows are packed with :mod:`struct` (no float formatting: a 32-robot pose instant costs ~10 us, where CSV's
``repr`` of the same floats costs ~100 us) and appended every ``flush_period`` seconds; after each append the
fixed-size header is rewritten with the new row count. The data is always written before the header that
counts it, so a reader -- ``numpy.load`` included -- sees whole rows only, at most one flush period behind,
also after a SIGKILL. :func:`read_log` also takes the whole rows written after the last header update.

Open one with numpy or pandas: ``pandas.DataFrame(numpy.load("truth.npy"))`` has one named column per field.
"""

from __future__ import annotations

import os
import struct
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from zswarm.runtime.closing import Closing

MAGIC = b"\x93NUMPY\x01\x00"
HEADER_SIZE = 512  # bytes, magic included: room for the dtype and a row count of any size, 64-byte aligned
_STRUCT_CODES = {"f8": "d", "f4": "f", "u1": "B", "u2": "H", "u4": "I", "u8": "Q", "i1": "b", "i2": "h", "i4": "i",
                 "i8": "q"}

Row = tuple[float, ...]  # one record's fields in its dtype's order (ints and bools are numbers too)
FLUSH_PERIOD = 0.5  # s between appends to disk: what a killed process loses at most, of every log a run writes


def row_struct(dtype: np.dtype) -> struct.Struct:
    """The :class:`struct.Struct` that packs one record of a packed little-endian structured ``dtype``."""
    fields = dtype.fields
    if dtype.names is None or fields is None:
        raise TypeError(f"{dtype}: not a structured dtype")
    codes = []
    for name in dtype.names:
        field = fields[name][0]
        code = _STRUCT_CODES.get(field.str[1:])
        if code is None or field.byteorder == ">":
            raise TypeError(f"{dtype}: field {name!r} of type {field.str} has no little-endian struct code")
        codes.append(code)
    packer = struct.Struct("<" + "".join(codes))
    if packer.size != dtype.itemsize:
        raise TypeError(f"{dtype}: not packed ({dtype.itemsize} bytes per record, {packer.size} in its fields)")
    return packer


def _header(dtype: np.dtype, rows: int) -> bytes:
    descr = np.lib.format.dtype_to_descr(dtype)
    text = f"{{'descr': {descr!r}, 'fortran_order': False, 'shape': ({rows},), }}"
    room = HEADER_SIZE - len(MAGIC) - 2 - 1
    if len(text) > room:
        raise ValueError(f"{dtype}: the .npy header needs {len(text)} bytes, {room} are reserved")
    body = (text.ljust(room) + "\n").encode("latin1")
    return MAGIC + struct.pack("<H", len(body)) + body


class NpyLog(Closing):
    """Rows of ``dtype`` appended to ``path`` (created, replacing an old file), flushed every ``flush_period`` s."""

    def __init__(self, path: Path, dtype: np.dtype, flush_period: float = FLUSH_PERIOD,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.path, self.dtype = path, np.dtype(dtype)
        self._pack = row_struct(self.dtype).pack
        self.flush_period, self._clock = flush_period, clock
        path.parent.mkdir(parents=True, exist_ok=True)
        # a new file put in the old one's place, never the old one cut: a reader's map of the old one stays whole,
        # and a reader always finds a file with a header there
        fresh = path.with_name(path.name + ".new")
        fresh.unlink(missing_ok=True)
        self._fd: int | None = os.open(fresh, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        os.write(self._fd, _header(self.dtype, 0))
        os.replace(fresh, path)
        self._buffer = bytearray()
        self.rows = 0  # rows appended (flushed or not)
        self.flushed_rows = 0
        self._last_flush = clock()

    def append(self, row: Row) -> None:
        self._buffer += self._pack(*row)
        self.rows += 1

    def extend(self, rows: Iterable[Row]) -> None:
        pack = self._pack
        before = len(self._buffer)
        self._buffer += b"".join([pack(*row) for row in rows])
        self.rows += (len(self._buffer) - before) // self.dtype.itemsize

    def due(self) -> bool:
        return self._clock() - self._last_flush >= self.flush_period

    def flush(self) -> None:
        """Append the buffered rows, then count them in the header (data first: the header never overcounts)."""
        self._last_flush = self._clock()
        if self._fd is None or not self._buffer:
            return
        data, self._buffer = bytes(self._buffer), bytearray()
        written = 0
        while written < len(data):
            written += os.write(self._fd, data[written:])
        self.flushed_rows = self.rows
        os.pwrite(self._fd, _header(self.dtype, self.flushed_rows), 0)

    def close(self) -> None:
        if self._fd is not None:
            self.flush()
            os.close(self._fd)
            self._fd = None


def read_log(path: Path) -> np.ndarray:
    """Every whole row of an :class:`NpyLog` (or any 1-D structured ``.npy``), also rows written after the
    last header update; a cut last row is left out. The rows are mapped from the file copy-on-write, not read
    into memory: a run of hours is read back in the page cache's clean pages, never as a copy (a caller may
    still change the array: its own pages then, never the file's). NpyLog replaces a file, never cuts it; a
    file cut in place by something else while mapped would end this process with SIGBUS."""
    with path.open("rb") as fh:
        version = np.lib.format.read_magic(fh)
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else \
            np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read_header(fh)
        if fortran or len(shape) != 1:
            raise ValueError(f"{path}: not a 1-D record log (shape {shape})")
        offset = fh.tell()
        whole = (os.fstat(fh.fileno()).st_size - offset) // dtype.itemsize
        if whole == 0:
            return np.zeros(0, dtype=dtype)
        # (the file measured is the file mapped: the open one, whatever replaces its name meanwhile)
        return np.memmap(fh, dtype=dtype, mode="c", offset=offset, shape=(whole,)).view(np.ndarray)
