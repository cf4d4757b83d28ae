"""``zswarm reference SCENARIO --out DIR [--robot-limits]``: the paper's ideal closed loop, integrated."""

from __future__ import annotations

import argparse

from zswarm.cli.options import add_scenario_argument
from zswarm.runtime.arguments import OUT_FOLDER

HELP = "integrate the paper's ideal closed loop of a scenario"
EXTRAS = ("sim", "viz")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--out", type=OUT_FOLDER, required=True, help="results folder")
    parser.add_argument("--robot-limits", action="store_true",
                        help="add the scenario robot's wheel speed limit and motor lag")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from zswarm.reference.run import describe, run_reference
    from zswarm.scenarios.loader import load_scenario

    summary = run_reference(load_scenario(args.scenario), args.out, robot_limits=args.robot_limits,
                            progress=not args.quiet)
    print(describe(summary, args.out))
    return 0
