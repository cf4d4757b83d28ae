"""The ``zswarm`` command line: one sub-command per job, each with its own small module."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path


def _cmd_demo(args: argparse.Namespace) -> int:
    from zswarm.demo import run_demo

    return run_demo()


def _cmd_reference(args: argparse.Namespace) -> int:
    from zswarm.reference.run import describe, run_reference
    from zswarm.scenarios.loader import load_scenario

    scenario = load_scenario(args.scenario)
    summary = run_reference(scenario, args.out, robot_limits=args.robot_limits, progress=not args.quiet)
    print(describe(summary, args.out))
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.what == "law":
        from zswarm.bench_law import run_bench_law

        return run_bench_law(repeats=args.repeats)
    if args.what == "protocol":
        from zswarm.bench_protocol import run_bench_protocol

        return run_bench_protocol()
    if args.what == "reference":
        from zswarm.bench_reference import run_bench_reference

        return run_bench_reference()
    raise AssertionError(args.what)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="zswarm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="run the main demonstration on embedded defaults")
    demo.set_defaults(func=_cmd_demo)

    ref = sub.add_parser("reference", help="integrate the paper's ideal closed loop of a scenario")
    ref.add_argument("scenario", help="a preset name (e.g. paper-unicycle) or a scenario .toml file")
    ref.add_argument("--out", type=Path, required=True, help="results folder")
    ref.add_argument("--robot-limits", action="store_true",
                     help="add the scenario robot's wheel speed limit and motor lag")
    ref.add_argument("--quiet", action="store_true", help="no progress bar")
    ref.set_defaults(func=_cmd_reference)

    bench = sub.add_parser("bench", help="benchmarks (speed is measured here, never in tests)")
    bench.add_argument("what", choices=["law", "reference", "protocol"],
                       help="law: per-agent unicycle command time vs neighbours; "
                            "reference: real-time factor of the reference for 4, 16, 64 unicycles; "
                            "protocol: codec time per message and CAN frame vs plain struct")
    bench.add_argument("--repeats", type=int, default=2000, help="timed calls per point (default 2000)")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
