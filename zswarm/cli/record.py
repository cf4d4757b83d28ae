"""``zswarm record DIR``: the network's view of a running swarm into a results folder, until stopped.

For a deployment started piece by piece: run the world with ``zswarm sim --mission --out DIR`` (its
ground truth) and this with the same ``DIR`` (what crossed the network), then ``zswarm plot DIR``
computes the results from the truth and reports what the network lost, duplicated or carried that the
world never sent -- what ``zswarm launch`` does by itself.
"""

from __future__ import annotations

import argparse

from zswarm.cli.options import add_swarm_argument, add_zenoh_arguments
from zswarm.runtime.arguments import MAX_ROBOTS, OUT_FOLDER, SECONDS, integer

HELP = "record what reaches this process over Zenoh (poses, states, diagnostics) into a results folder"
EXTRAS = ()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=OUT_FOLDER, help="results folder (the world's --out, to compare with its truth)")
    add_swarm_argument(parser)
    parser.add_argument("--duration", type=SECONDS, default=None, help="stop after this many seconds (default: when "
                        "stopped, SIGINT or SIGTERM)")
    parser.add_argument("--mcap", action="store_true", help="also everything on Zenoh into DIR/recording.mcap")
    parser.add_argument("--robots", type=integer(1, MAX_ROBOTS, "a robot count"), default=64, metavar="N",
                        help="the swarm's size at most, which sizes the receive queues (2 s of its traffic; "
                             "default 64)")
    add_zenoh_arguments(parser, identity="recorder")


def run(args: argparse.Namespace) -> int:
    from contextlib import ExitStack

    from zswarm.cli.options import stop_on_signals
    from zswarm.extras import require
    from zswarm.protocol.keys import KeySpace
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings
    from zswarm.recording.recorder import Recorder

    if args.mcap:
        require("zswarm record --mcap", "record")
    stop = stop_on_signals()
    keys = KeySpace(args.swarm)
    args.folder.mkdir(parents=True, exist_ok=True)
    with ExitStack() as stack:
        session = stack.enter_context(open_session(zenoh_settings(args, identity="recorder")))
        recorder = stack.enter_context(Recorder(session, keys, args.folder, robots=args.robots))
        if args.mcap:
            from zswarm.recording.foxglove import FoxgloveBridge

            stack.enter_context(FoxgloveBridge(session, keys, mcap=args.folder / "recording.mcap"))
        print(f"zswarm record: swarm {args.swarm!r} into {args.folder}/", flush=True)
        stop.wait(args.duration)
    print(f"zswarm record: {recorder.poses_log.rows} poses, {recorder.states_log.rows} states, "
          f"{recorder.dropped} malformed dropped", flush=True)
    return 0
