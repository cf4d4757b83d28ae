"""``zswarm plot DIR``: a results folder's summary and figures again, from what the run left behind."""

from __future__ import annotations

import argparse

from zswarm.runtime.arguments import IN_FOLDER, OUT_FOLDER

HELP = "recompute a results folder's summary and figures from the world's ground truth"
EXTRAS = ("sim", "viz")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=IN_FOLDER,
                        help="a results folder: zswarm launch --out, or zswarm sim --out (truth.npy; "
                             "without one, recording.mcap)")
    parser.add_argument("--out", type=OUT_FOLDER, default=None, help="write there instead of into the folder")


def run(args: argparse.Namespace) -> int:
    from zswarm.results.describe import describe_launch
    from zswarm.results.replot import plot_results

    out = args.out or args.folder
    summary = plot_results(args.folder, out)
    print(describe_launch(summary, out))
    return 0
