"""``zswarm demo`` (``make demo``): the whole system on embedded defaults -- ``zswarm launch paper-unicycle``.

An embedded Zenoh router, the pymunk world and four agent processes, all on loopback, CAN on the
loopback-only multi-process bus; results (and the comparison with the reference with robot limits)
in ``results/demo`` under the current directory.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from zswarm.runtime.arguments import OUT_FOLDER

HELP = "run the main demonstration on embedded defaults (zswarm launch paper-unicycle)"
EXTRAS = ("sim", "viz")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=OUT_FOLDER, default=Path("results") / "demo",
                        help="results folder (default results/demo under the current directory)")


def run(args: argparse.Namespace) -> int:
    from zswarm.cli.options import stop_on_signals
    from zswarm.deploy.launch.launcher import launch
    from zswarm.deploy.launch.plan import LaunchOptions
    from zswarm.results.describe import describe_launch
    from zswarm.scenarios.loader import load_scenario

    scenario = load_scenario("paper-unicycle")
    print("zswarm demo: the paper's unicycle formation (section 5.2) as a networked swarm -- an embedded Zenoh\n"
          "router, the pymunk world and one OS process per agent, wheels driven over ODrive CAN frames.")
    out: Path = args.out
    summary = launch(scenario, LaunchOptions(out=out, stop=stop_on_signals()))
    print(describe_launch(summary, out))
    print(f"Open {out}/paths.png and {out}/formation_error.png (the run against the limited reference).")
    return 0
