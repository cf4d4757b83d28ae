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
SENDER_OFFSET = 4  # of the u64 sender (a bus's random id)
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
Labelled = tuple[int, str | int, str | int, int]  # an instruction with its jumps as labels, before the layout


def _swap32(x: int) -> int:
    return int.from_bytes((x & 0xFFFFFFFF).to_bytes(4, "little"), "big")


def compile_filters(filters: Sequence[dict[str, Any]], exclude_sender: int | None = None) -> list[Insn]:
    """The BPF program (a list of ``(code, jt, jf, k)``) that keeps what ``filters`` pass (none: everything)
    and, with ``exclude_sender``, drops every datagram that sender (a bus's own 64-bit id) sent: the kernel
    loops a multicast datagram back to its own socket, and a bus that wants none of its own frames should not
    wake for them (the world sends 7,000 frames a second at 32 robots). At least one of the two."""
    if not filters and exclude_sender is None:
        raise ValueError("no filters: a bus without filters receives everything and needs no program")
    # each instruction's jumps as labels: "keep", "drop", "next" (the next filter's block, or DROP after the last)
    # or "+n" (n instructions on); resolved once the program is laid out
    body: list[Labelled] = []
    if exclude_sender is not None:
        lo, hi = exclude_sender & 0xFFFFFFFF, (exclude_sender >> 32) & 0xFFFFFFFF
        body += [(LD_W_ABS, 0, 0, UDP_HEADER + SENDER_OFFSET), (JMP_JEQ_K, "+0", "filters", _swap32(lo)),
                 (LD_W_ABS, 0, 0, UDP_HEADER + SENDER_OFFSET + 4), (JMP_JEQ_K, "drop", "filters", _swap32(hi))]
    blocks: list[list[Labelled]] = []
    for f in filters:
        block: list[Labelled] = []
        if "extended" in f:
            block += [(LD_B_ABS, 0, 0, UDP_HEADER + FLAGS_OFFSET), (ALU_AND_K, 0, 0, 1),
                      (JMP_JEQ_K, "+0", "next", 1 if f["extended"] else 0)]
        mask = int(f["can_mask"])
        block += [(LD_W_ABS, 0, 0, UDP_HEADER + ID_OFFSET), (ALU_AND_K, 0, 0, _swap32(mask)),
                  (JMP_JEQ_K, "keep", "next", _swap32(int(f["can_id"]) & mask))]
        blocks.append(block)
    # too short: kept, to count
    head: list[Labelled] = [(LD_W_LEN, 0, 0, 0), (JMP_JGE_K, "+0", "keep", UDP_HEADER + HEAD_SIZE)]
    filters_at = len(head) + len(body)
    total = filters_at + sum(len(b) for b in blocks)
    drop_at, keep_at = total, total + 1
    if not blocks:  # only the sender's exclusion: whatever it does not drop is kept
        drop_at, keep_at = total + 1, total
    laid: list[tuple[Labelled, int]] = [(insn, keep_at) for insn in head + body]
    at = filters_at
    for block in blocks:
        next_at = at + len(block)
        laid += [(insn, next_at) for insn in block]
        at = next_at
    def target(label: str | int, here: int, next_at: int) -> int:
        if isinstance(label, int):
            return label
        if label.startswith("+"):
            return int(label[1:])
        where = {"keep": keep_at, "drop": drop_at, "next": next_at, "filters": filters_at}[label]
        return where - here - 1
    program: list[Insn] = []
    for here, ((code, jt, jf, k), next_at) in enumerate(laid):
        program.append((code, target(jt, here, next_at), target(jf, here, next_at), k))
    tail = [(RET_K, 0, 0, DROP), (RET_K, 0, 0, KEEP)] if blocks else [(RET_K, 0, 0, KEEP), (RET_K, 0, 0, DROP)]
    program += tail
    assert program[drop_at][3] == DROP and program[keep_at][3] == KEEP
    if any(not 0 <= jt <= 255 or not 0 <= jf <= 255 for _, jt, jf, _ in program):
        raise ValueError(f"{len(filters)} filters are too many for one BPF program's 8-bit jumps")
    return program


def pack_program(program: Sequence[Insn]) -> bytes:
    """The program as the kernel's array of ``struct sock_filter``."""
    return b"".join(_INSN.pack(*insn) for insn in program)
