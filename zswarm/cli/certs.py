"""``zswarm certs DIR``: a swarm's CA, a certificate per identity and its router's config (mutual TLS)."""

from __future__ import annotations

import argparse

from zswarm.cli.options import SWARM
from zswarm.protocol.zenoh_session import PORT
from zswarm.runtime.arguments import OUT_FOLDER, ROBOTS, TEXT

HELP = "make a swarm's CA and certificates (router, world, operator, recorder, robot-<id>) and its router config"
EXTRAS = ()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", type=OUT_FOLDER, help="where the certificates go (made 0700; private keys 0600)")
    parser.add_argument("--swarm", type=SWARM, required=True,
                        help="the swarm's name (its key prefix; the router's access control)")
    parser.add_argument("--robots", type=ROBOTS, required=True, help="how many robots (identities robot-1..robot-N)")
    parser.add_argument("--router-name", action="append", type=TEXT, default=[], metavar="NAME",
                        help="another name or address clients reach the router by (repeatable; always: localhost, "
                             "127.0.0.1, router)")
    parser.add_argument("--listen", type=TEXT, default=f"tls/127.0.0.1:{PORT}",
                        help=f"the router config's endpoints, comma-separated (default tls/127.0.0.1:{PORT})")
    parser.add_argument("--rotate", action="store_true", help="issue every identity anew (the CA stays)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from zswarm.deploy.certs.make import make_certs, write_ros2_session_config, write_router_config
    from zswarm.errors import ZswarmError
    from zswarm.protocol.keys import KeySpace

    KeySpace(args.swarm)  # a bad swarm name is refused before anything is written
    if args.robots < 1:
        raise ZswarmError(f"--robots must be >= 1, got {args.robots}")
    directory = Path(args.directory)
    issued = make_certs(directory, args.swarm, args.robots, args.router_name, rotate=args.rotate)
    listen = [e.strip() for e in args.listen.split(",")]
    config = write_router_config(directory, args.swarm, args.robots, listen)
    local = listen[0].replace("0.0.0.0", "127.0.0.1").replace("[::]", "127.0.0.1")
    ros2 = write_ros2_session_config(directory / "ros2-session.json5", local, directory)
    print(f"zswarm certs: {directory}: issued {', '.join(issued.created) or 'none'}; "
          f"kept {len(issued.kept)} still good; router config {config}; a ROS 2 node's session config {ros2}",
          flush=True)
    return 0
