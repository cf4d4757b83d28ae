"""``zswarm bench NAME``: the benchmarks of :mod:`zswarm.bench`, each with only the options it uses."""

from __future__ import annotations

import argparse

HELP = "benchmarks (speed is measured here, never in tests)"
EXTRAS = ()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from zswarm.bench.registry import BENCHMARKS

    sub = parser.add_subparsers(dest="benchmark", required=True, metavar="NAME")
    for bench in BENCHMARKS:
        bench.add_parser(sub)


def run(args: argparse.Namespace) -> int:
    from zswarm.bench.registry import by_name
    from zswarm.extras import require

    bench = by_name(args.benchmark)
    require(f"zswarm bench {bench.name}", *bench.extras)
    return bench.run(args)
