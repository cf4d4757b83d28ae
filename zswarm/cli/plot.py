"""``zswarm plot DIR``: a results folder's summary and figures again, from what the run left behind."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "redraw a results folder's figures and summary from its recording"
EXTRAS = ("sim", "viz")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=Path, help="a launch results folder (poses.csv or recording.mcap)")
    parser.add_argument("--out", type=Path, default=None, help="write there instead of into the folder")


def run(args: argparse.Namespace) -> int:
    import json

    from zswarm.results.describe import describe_launch
    from zswarm.results.replot import plot_results

    out = args.out or args.folder
    summary = plot_results(args.folder, out)
    print(describe_launch(summary, out) if "agents" in summary else json.dumps(summary, indent=2))
    return 0
