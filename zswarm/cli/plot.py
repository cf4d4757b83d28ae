"""``zswarm plot DIR``: a results folder's summary and figures again, from what the run left behind."""

from __future__ import annotations

import argparse

from zswarm.cli.options import ROS_DISTRO
from zswarm.runtime.arguments import IN_FOLDER, OUT_FOLDER

HELP = "recompute a results folder's summary and figures from the world's ground truth"
EXTRAS = ("sim", "viz")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=IN_FOLDER,
                        help="a results folder: zswarm launch --out, or zswarm sim --out (truth.npy; "
                             "without one, recording.mcap)")
    parser.add_argument("--out", type=OUT_FOLDER, default=None, help="write there instead of into the folder")
    parser.add_argument("--rosbag", action="store_true",
                        help="also the run as a rosbag2 (MCAP storage, ROS 2 types) in OUT/rosbag, which ros2 bag "
                             "play replays (docs/ros2.md)")
    parser.add_argument("--ros-distro", type=ROS_DISTRO, default="jazzy",
                        help="with --rosbag: whose type hashes the bag records (default jazzy)")


def run(args: argparse.Namespace) -> int:
    from zswarm.results.describe import describe_launch
    from zswarm.results.replot import plot_results

    out = args.out or args.folder
    if args.rosbag:
        from zswarm.extras import require

        require("zswarm plot --rosbag", "ros2")
    summary = plot_results(args.folder, out)
    print(describe_launch(summary, out))
    if args.rosbag:
        from zswarm.results.rosbag import BAG_FOLDER, export_rosbag

        counts = export_rosbag(args.folder, out / BAG_FOLDER, args.ros_distro)
        print(f"rosbag2: {out / BAG_FOLDER} ({sum(counts.values())} messages on {len(counts)} topics; "
              f"ros2 bag play {out / BAG_FOLDER})")
    return 0
