"""``zswarm bench protocol``: encode/decode time per state message and per CAN frame.

Side by side in one run (interleaved batches) with a plain ``struct`` pack/unpack of the same fields,
the floor any codec of this layout has. Median of batch medians, microseconds per call.
"""

from __future__ import annotations

import argparse
import struct

from zswarm.bench.tools import machine_line, side_by_side
from zswarm.errors import ZswarmError
from zswarm.protocol.message_codec import HEADER, MAGIC, VERSION
from zswarm.protocol.messages import AgentState
from zswarm.protocol.odrive import SetInputVel, decode_frame
from zswarm.runtime.arguments import COUNT

HELP = "codec time per message and CAN frame, side by side with plain struct"
EXTRAS = ()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--calls", type=COUNT, default=2000, help="timed calls per case (default 2000)")


def run(args: argparse.Namespace) -> int:
    return run_bench_protocol(calls=args.calls)


def run_bench_protocol(calls: int = 2000, batches: int = 10) -> int:
    state = AgentState(3, 7, 12.5, 1.0, 2.0, 0.3, 0.4, 0.5, 0.6, 0.7, eta=(0.0,))
    payload = state.encode()
    # the same layout as the codec's (its header and body structs, one eta), at the code's own version
    raw = struct.Struct(HEADER.format + AgentState._S.format.lstrip("<") + "d")
    fields = (MAGIC, VERSION, AgentState.TYPE, 0, 3, 7, 12.5, 1.0, 2.0, 0.3, 0.4, 0.5, 0.6, 0.7, 0, 1, 0.0)
    if raw.pack(*fields) != payload:
        raise ZswarmError("bench protocol: the struct floor's layout is not the codec's")
    frame = SetInputVel(1, -2.5, 0.25)
    arb, data = frame.encode()
    vel = struct.Struct("<ff")
    cases = {
        "AgentState encode": (state.encode, lambda: raw.pack(*fields)),
        "AgentState decode": (lambda: AgentState.decode(payload, 3), lambda: raw.unpack(payload)),
        "Set_Input_Vel encode": (frame.encode, lambda: ((1 << 5) | 0x0D, vel.pack(-2.5, 0.25))),
        "Set_Input_Vel decode": (lambda: decode_frame(arb, data), lambda: vel.unpack(data)),
    }
    print(machine_line())
    print(f"{'operation':<22} {'zswarm us':>10} {'struct us':>10} {'ratio':>6}")
    for name, (ours, floor) in cases.items():
        x, y = side_by_side(ours, floor, calls, batches)
        print(f"{name:<22} {x:>10.2f} {y:>10.2f} {x / y:>6.1f}")
    return 0
