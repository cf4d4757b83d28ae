"""``zswarm replay FILE``: a recording re-published on its Zenoh keys at the recorded pace."""

from __future__ import annotations

import argparse

from zswarm.cli.options import add_swarm_argument, add_zenoh_arguments
from zswarm.runtime.arguments import IN_FILE, number

SPEED = number(0.0, 1000.0, lo_open=True, unit="(times the recorded pace)")

HELP = "re-publish a recording on Zenoh at recorded pace"
EXTRAS = ("record",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=IN_FILE, help="a recording.mcap")
    parser.add_argument("--speed", type=SPEED, default=1.0, help="pace factor (2 = twice as fast)")
    add_swarm_argument(parser, default=None, help_text="publish under this swarm name instead of the recorded one")
    add_zenoh_arguments(parser, identity="operator")


def run(args: argparse.Namespace) -> int:
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings
    from zswarm.recording.replay import replay

    with open_session(zenoh_settings(args, identity="operator")) as session:
        n = replay(args.file, session, speed=args.speed, swarm=args.swarm)
    print(f"replayed {n} messages from {args.file}")
    return 0
