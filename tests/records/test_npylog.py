"""The growing .npy log: valid for numpy at every moment, exact, and whole rows only after a crash."""

from __future__ import annotations

import numpy as np
import pytest

from zswarm.records.npylog import HEADER_SIZE, NpyLog, read_log, row_struct

DTYPE = np.dtype([("t", "<f8"), ("seq", "<u4"), ("robot", "<u2"), ("x", "<f8")])


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_every_flush_leaves_a_file_numpy_loads_with_the_rows_so_far(tmp_path) -> None:
    clock = Clock()
    path = tmp_path / "log.npy"
    log = NpyLog(path, DTYPE, flush_period=0.5, clock=clock)
    assert len(np.load(path)) == 0  # valid from the start
    expected = []
    for k in range(1, 2001):
        row = (k * 0.01, k, k % 7, np.pi * k / 3)  # floats that CSV would have to round-trip
        expected.append(row)
        log.append(row)
        clock.t = k * 0.01
        if log.due():
            log.flush()
            assert len(np.load(path)) == k
    log.extend([(99.0, 9, 9, 9.5), (99.5, 10, 9, -1.0)])
    log.close()
    got = np.load(path)
    assert len(got) == 2002 == log.rows
    assert [tuple(r) for r in got[:2000].tolist()] == expected  # exact: the same floats, bit for bit
    assert np.array_equal(read_log(path), got)
    assert path.stat().st_size == HEADER_SIZE + 2002 * DTYPE.itemsize


def test_the_reader_keeps_whole_rows_written_after_the_last_header_and_drops_a_cut_one(tmp_path) -> None:
    path = tmp_path / "log.npy"
    log = NpyLog(path, DTYPE)
    log.extend([(0.1, 1, 1, 1.0), (0.2, 2, 1, 2.0)])
    log.flush()
    log.close()
    extra = np.array([(0.3, 3, 1, 3.0)], dtype=DTYPE).tobytes()
    with path.open("ab") as fh:  # as if killed between appending the data and counting it in the header
        fh.write(extra + extra[:7])
    assert len(np.load(path)) == 2  # numpy trusts the header
    got = read_log(path)
    assert got["seq"].tolist() == [1, 2, 3]


@pytest.mark.parametrize("dtype", [np.dtype([("a", ">f8")]), np.dtype([("a", "<f8"), ("b", "<u2")], align=True),
                                   np.dtype("<f8"), np.dtype([("s", "S4")])])
def test_a_dtype_without_a_packed_little_endian_layout_is_refused(dtype) -> None:
    with pytest.raises(TypeError):
        row_struct(dtype)


def test_a_log_read_back_survives_its_file_being_written_again(tmp_path) -> None:
    """read_log maps the file; a new log on the same path is a new file, so what was read stays whole."""
    import numpy as np

    from zswarm.records.npylog import NpyLog, read_log

    dtype = np.dtype([("t", "<f8"), ("robot", "<u2")])
    path = tmp_path / "truth.npy"
    with NpyLog(path, dtype) as log:
        log.extend([(0.01 * k, k % 4) for k in range(10_000)])
    first = read_log(path)
    first["robot"][:3] = 9  # a caller may change what it read: its own pages, never the file
    with NpyLog(path, dtype) as log:
        log.extend([(1.0, 1)])
    assert len(first) == 10_000 and first["t"][-1] == 0.01 * 9999 and list(first["robot"][:4]) == [9, 9, 9, 3]
    assert len(read_log(path)) == 1
