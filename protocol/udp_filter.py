"""python-can filters compiled to a classic BPF socket filter for ``zswarm_udp`` (pure: bytes out).

SocketCAN applies a bus's ``can_filters`` in the kernel, so a reader never wakes for a frame it does not
want. ``zswarm_udp`` does the same on its UDP socket (``SO_ATTACH_FILTER``): the program reads the
datagram's id and flags where :mod:`zswarm.protocol.udp_bus` puts them and keeps a datagram iff one filter
matches, by python-can's rule ``(id ^ can_id) & can_mask == 0`` and, when a filter says ``extended``, the
id kind. A datagram too short to hold an id is kept, so that the bus counts it as malformed.

A UDP socket's filter sees the datagram from its UDP header (8 bytes) on. Classic BPF loads words
big-endian; the datagram's id is little-endian, so the program compares the byte-swapped id with the
byte-swapped mask and value (a bitwise AND and an equality do not care about byte order).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

UDP_HEADER = 8
ID_OFFSET = 20  # of the u32 arbitration id in the datagram
FLAGS_OFFSET = 3  # bit 0: extended id
HEAD_SIZE = 26  # the datagram's fixed header

# classic BPF opcodes (linux/filter.h)
LD_W_ABS, LD_B_ABS, LD_W_LEN = 0x20, 0x30, 0x80
ALU_AND_K = 0x54
JMP_JEQ_K, JMP_JGE_K = 0x15, 0x35
RET_K = 0x06
KEEP, DROP = 0xFFFFFFFF, 0
_INSN = struct.Struct("=HBBI")  # struct sock_filter: code, jt, jf, k

Insn = tuple[int, int, int, int]


def _swap32(x: int) -> int:
    return int.from_bytes((x & 0xFFFFFFFF).to_bytes(4, "little"), "big")


def compile_filters(filters: Sequence[dict[str, Any]]) -> list[Insn]:
    """The BPF program (a list of ``(code, jt, jf, k)``) that keeps what ``filters`` pass; at least one."""
    if not filters:
        raise ValueError("no filters: a bus without filters receives everything and needs no program")
    blocks: list[list[Insn]] = []
    for f in filters:
        block: list[Insn] = []
        if "extended" in f:  # jf is patched below to jump to the next filter
            block += [(LD_B_ABS, 0, 0, UDP_HEADER + FLAGS_OFFSET), (ALU_AND_K, 0, 0, 1),
                      (JMP_JEQ_K, 0, -1, 1 if f["extended"] else 0)]
        mask = int(f["can_mask"])
        block += [(LD_W_ABS, 0, 0, UDP_HEADER + ID_OFFSET), (ALU_AND_K, 0, 0, _swap32(mask)),
                  (JMP_JEQ_K, -2, -1, _swap32(int(f["can_id"]) & mask))]  # -2: to KEEP
        blocks.append(block)
    body: list[Insn] = []
    total = 2 + sum(len(b) for b in blocks)  # the length check, the blocks, then DROP and KEEP
    drop_at, keep_at = total, total + 1
    for block in blocks:
        start = 2 + len(body)
        next_at = start + len(block)  # the next filter's first instruction (or DROP after the last)
        for k, (code, jt, jf, value) in enumerate(block):
            at = start + k
            jt = keep_at - at - 1 if jt == -2 else jt
            jf = next_at - at - 1 if jf == -1 else jf
            body.append((code, jt, jf, value))
    head = [(LD_W_LEN, 0, 0, 0), (JMP_JGE_K, 0, keep_at - 2, UDP_HEADER + HEAD_SIZE)]
    program = head + body + [(RET_K, 0, 0, DROP), (RET_K, 0, 0, KEEP)]
    assert len(program) == drop_at + 2 and program[drop_at][3] == DROP
    if any(not 0 <= jt <= 255 or not 0 <= jf <= 255 for _, jt, jf, _ in program):
        raise ValueError(f"{len(filters)} filters are too many for one BPF program's 8-bit jumps")
    return program


def pack_program(program: Sequence[Insn]) -> bytes:
    """The program as the kernel's array of ``struct sock_filter``."""
    return b"".join(_INSN.pack(*insn) for insn in program)
