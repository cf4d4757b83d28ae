"""``zswarm live``: a running swarm, live in Foxglove (the SDK's WebSocket on 127.0.0.1), until stopped."""

from __future__ import annotations

import argparse

from zswarm.cli.options import add_swarm_argument, add_zenoh_arguments
from zswarm.runtime.arguments import LIVE_PORT, OUT_FILE, PORT

HELP = "a running swarm, live in Foxglove (WebSocket on 127.0.0.1), until stopped"
EXTRAS = ("record",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_swarm_argument(parser)
    parser.add_argument("--port", type=PORT, default=LIVE_PORT,
                        help=f"WebSocket port on 127.0.0.1 (default {LIVE_PORT}; 0: any free port)")
    parser.add_argument("--mcap", type=OUT_FILE, default=None, help="also record what is bridged into this MCAP file")
    add_zenoh_arguments(parser, identity="recorder")


def run(args: argparse.Namespace) -> int:
    from zswarm.cli.options import stop_on_signals
    from zswarm.protocol.keys import KeySpace
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings
    from zswarm.recording.foxglove import FoxgloveBridge

    stop = stop_on_signals()
    with open_session(zenoh_settings(args, identity="recorder")) as session, \
            FoxgloveBridge(session, KeySpace(args.swarm), live_port=args.port, mcap=args.mcap) as bridge:
        where = f"ws://127.0.0.1:{bridge.live_port}"
        print(f"zswarm live: swarm {args.swarm!r} on {where} (Foxglove: Open connection)", flush=True)
        stop.wait()
    print(f"zswarm live: {sum(bridge.counts.values())} messages bridged, {bridge.dropped} malformed dropped")
    return 0
