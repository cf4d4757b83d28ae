"""``zswarm netns up|down``: the multi-host topology in network namespaces (needs root)."""

from __future__ import annotations

import argparse

from zswarm.runtime.arguments import ROBOTS, TEXT

HELP = "create or remove the multi-host topology in network namespaces (root)"
EXTRAS = ()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=["up", "down"])
    parser.add_argument("--prefix", type=TEXT, default="zsw", help="namespace name prefix (default zsw)")
    parser.add_argument("--agents", type=ROBOTS, default=4, help="agent hosts (default 4)")


def run(args: argparse.Namespace) -> int:
    from zswarm.deploy.launch import netns

    topo = netns.Topology(args.prefix, args.agents)
    if args.action == "up":
        netns.up(topo)
        where = topo.router_endpoint.split("/", 1)[1]
        print(f"namespaces {', '.join(topo.namespaces())} are up; router at {where} (tls/: mutual TLS, the "
              "launch's default).\n"
              f"Run: ip netns exec {topo.ns('ctl')} zswarm launch SCENARIO --netns {args.prefix}")
    else:
        netns.down(topo)
        print(f"namespaces of {args.prefix} removed")
    return 0
