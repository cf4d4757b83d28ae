"""``zswarm ros2``: a running swarm as a ROS 2 node (rmw_zenoh's wire format), until stopped.

For a swarm started piece by piece, or one launched without ``--ros2``: it joins the swarm's router like the
recorder and publishes each robot's pose, odometry, wheel speeds, the formation, ``/tf`` and ``/diagnostics``, and
takes a mission a ROS 2 node asks for while the swarm has none (docs/ros2.md).
"""

from __future__ import annotations

import argparse

from zswarm.cli.options import add_ros2_arguments, add_swarm_argument, add_zenoh_arguments
from zswarm.runtime.arguments import MAX_ROBOTS, SECONDS, SECONDS_OR_ZERO, integer

HELP = "a running swarm as a ROS 2 node (rmw_zenoh's keys, tokens and CDR), until stopped"
EXTRAS = ("ros2",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_swarm_argument(parser)
    add_ros2_arguments(parser)
    parser.add_argument("--robots", type=integer(1, MAX_ROBOTS, "a robot count"), default=64, metavar="N",
                        help="the swarm's size at most, which sizes the receive queues (default 64)")
    parser.add_argument("--lead", type=SECONDS_OR_ZERO, default=5.0,
                        help="seconds from an accepted ROS 2 mission request to its t = 0 (default 5)")
    parser.add_argument("--duration", type=SECONDS, default=None,
                        help="stop after this many seconds (default: when stopped, SIGINT or SIGTERM)")
    add_zenoh_arguments(parser, identity="ros2-bridge")


def run(args: argparse.Namespace) -> int:
    from zswarm.cli.options import ros2_options, stop_on_signals
    from zswarm.protocol.keys import KeySpace
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings
    from zswarm.ros2.bridge import Ros2Bridge

    stop = stop_on_signals()
    options = ros2_options(args)
    with open_session(zenoh_settings(args, identity="ros2-bridge")) as session, \
            Ros2Bridge(session, KeySpace(args.swarm), options, robots=args.robots, lead=args.lead) as bridge:
        print(f"zswarm ros2: swarm {args.swarm!r} as node {options.topic(options.node)} on ROS domain "
              f"{options.domain} ({options.distro})", flush=True)
        stop.wait(args.duration)
    counts = bridge.counts()
    print(f"zswarm ros2: {sum(counts['published'].values())} messages on {len(counts['published'])} topics, "
          f"{sum(counts['malformed'].values())} malformed dropped, {counts['errors']} errors"
          + (f" (last: {counts['last_error']})" if counts["errors"] else ""), flush=True)
    return 0
