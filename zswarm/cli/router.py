"""``zswarm router``: a Python-hosted Zenoh router (no zenohd needed), until stopped."""

from __future__ import annotations

import argparse

from zswarm.cli.options import ROS_DOMAIN, SWARM, add_zenoh_arguments
from zswarm.protocol.zenoh_session import PORT
from zswarm.runtime.arguments import ROBOTS

HELP = "a Python-hosted Zenoh router (no zenohd needed)"
EXTRAS = ()
DEFAULT_LISTEN = (f"tcp/127.0.0.1:{PORT}",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_zenoh_arguments(parser, router=True, identity="router")
    group = parser.add_argument_group("access control (with --zenoh-certs)")
    group.add_argument("--swarm", type=SWARM, default=None, help="the swarm whose access control the router enforces")
    group.add_argument("--robots", type=ROBOTS, default=None,
                       help="its robots: agent i may publish only its own keys (docs/security.md)")
    group.add_argument("--ros-domain", type=ROS_DOMAIN, default=0, metavar="N",
                       help="the ROS domain whose topics and tokens identity ros2 may use (default 0; docs/ros2.md)")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from zswarm.cli.options import stop_on_signals
    from zswarm.errors import ZswarmError
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings

    stop = stop_on_signals()
    settings = dataclasses.replace(zenoh_settings(args, identity="router"), mode="router")
    if (args.swarm is None) != (args.robots is None):
        raise ZswarmError("--swarm and --robots go together: the access control of that swarm's robots")
    if args.robots is not None:
        if not settings.secure:
            raise ZswarmError("--swarm/--robots need --zenoh-certs: the access control keys on certificates")
        settings = dataclasses.replace(settings, access=(args.swarm, args.robots), ros_domain=args.ros_domain)
    elif settings.secure and settings.config_file is None:
        raise ZswarmError("a secure router needs the access control of its swarm: --swarm NAME --robots N "
                          "(or a --zenoh-config with access_control, as zswarm certs writes)")
    if settings.listen is None and settings.config_file is None:
        settings = dataclasses.replace(settings, listen=(DEFAULT_LISTEN[0].replace("tcp/", f"{settings.scheme}/"),))
    with open_session(settings):
        where = ", ".join(settings.listen) if settings.listen else "(config file endpoints)"
        guard = (f", mutual TLS, access control of swarm {args.swarm!r} ({args.robots} robots)"
                 if settings.access else ", mutual TLS" if settings.secure else ", insecure (no TLS)")
        print(f"zswarm router listening on {where}{guard}", flush=True)
        stop.wait()
    return 0
