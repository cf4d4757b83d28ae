"""``zswarm hil``: hardware-in-the-loop on Linux SocketCAN (vcan), natively or in a QEMU VM, then checked."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from zswarm.runtime.arguments import IN_FOLDER, OUT_FOLDER, PRIORITY, SECONDS, TEXT, TIME_SCALE

HELP = "run the swarm on a real SocketCAN bus (vcan; a QEMU VM where this kernel has no CAN) and check it"
EXTRAS = ("sim", "viz")
VM_TIME_SCALE = 10.0  # measured (docs/hil.md): the VM carries the swarm at a tenth of real time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=OUT_FOLDER, default=Path("results") / "hil",
                        help="results folder (default results/hil)")
    parser.add_argument("--where", choices=["auto", "native", "vm"], default="auto",
                        help="native (this kernel's vcan: needs root), vm (QEMU), auto: native when vcan works")
    parser.add_argument("--cache", type=OUT_FOLDER, default=Path.home() / ".cache" / "zswarm" / "hil",
                        help="the VM's kernel and initramfs (default ~/.cache/zswarm/hil)")
    parser.add_argument("--time-scale", type=TIME_SCALE, default=None, metavar="S",
                        help=f"the mission clock S times slower than the wall clock (default: 1 native, "
                             f"{VM_TIME_SCALE:g} in the VM)")
    parser.add_argument("--scenario", type=TEXT, default="paper-unicycle", help="scenario (default paper-unicycle)")
    parser.add_argument("--duration", type=SECONDS, default=28.0, help="mission seconds (default 28)")
    parser.add_argument("--kill", type=SECONDS, default=20.0, help="mission time of agent 2's SIGKILL (default 20)")
    parser.add_argument("--restart", type=SECONDS, default=21.0, help="mission time of its restart (default 21)")
    parser.add_argument("--timeout", type=SECONDS, default=2400.0, help="wall seconds the VM may take (default 2400)")
    parser.add_argument("--ready-timeout", type=SECONDS, default=600.0, help=argparse.SUPPRESS)
    parser.add_argument("--router", type=TEXT, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--certs", type=IN_FOLDER, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)  # the part that runs on vcan
    parser.add_argument("--softirq-realtime", type=PRIORITY, default=0, help=argparse.SUPPRESS)  # (the VM sets it)


def run(args: argparse.Namespace) -> int:
    from zswarm.analysis.hil import Check, evaluate, network_check
    from zswarm.deploy.hil.run import HilOptions, in_vm, inside, vcan_unavailable_reason
    from zswarm.errors import ZswarmError

    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    opts = HilOptions(out=out, scenario=args.scenario, duration=args.duration, kill=args.kill, restart=args.restart,
                      time_scale=args.time_scale or 1.0, router=args.router, certs=args.certs,
                      ready_timeout=args.ready_timeout, softirq_realtime=args.softirq_realtime)
    if args.inside:
        inside(opts)
        return 0
    reason = vcan_unavailable_reason()
    where = ("native" if reason is None else "vm") if args.where == "auto" else args.where
    if where == "native":
        if reason is not None:
            raise ZswarmError(f"--where native: {reason}")
        facts: dict[str, Any] = {"where": "native"}
        inside(opts)
    else:
        print(f"zswarm hil: no vcan here ({reason}): booting the VM", flush=True)
        opts = HilOptions(**{**vars(opts), "time_scale": args.time_scale or VM_TIME_SCALE})
        facts = in_vm(opts, args.cache.resolve(), args.timeout)
    checks = evaluate(out)
    if where == "vm":
        checks.append(network_check(facts["network"]))
        checks.append(Check("every process stopped", not facts["leftovers"], "inside: the guest powered off; "
                            f"outside: QEMU and its relays gone ({', '.join(facts['leftovers']) or 'none left'})"))
    report = {"where": facts, "passed": all(c.ok for c in checks), "checks": [vars(c) for c in checks]}
    (out / "hil.json").write_text(json.dumps(report, indent=1, default=str) + "\n", encoding="utf-8")
    for c in checks:
        print(c.line())
    failed = [c.name for c in checks if not c.ok]
    print(f"zswarm hil: {len(checks) - len(failed)} of {len(checks)} checks passed ({where}); "
          f"report {out / 'hil.json'}")
    return 1 if failed else 0
