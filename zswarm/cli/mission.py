"""``zswarm mission SCENARIO``: publish a mission (put and queryable) until stopped."""

from __future__ import annotations

import argparse

from zswarm.cli.options import add_scenario_argument, add_swarm_argument, add_zenoh_arguments
from zswarm.runtime.arguments import SECONDS_OR_ZERO, U32, UNIX_TIME

HELP = "publish a mission (put + queryable) until stopped"
EXTRAS = ()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    add_swarm_argument(parser)
    parser.add_argument("--lead", type=SECONDS_OR_ZERO, default=5.0,
                        help="seconds from now to mission t = 0 (default 5)")
    parser.add_argument("--start-epoch", type=UNIX_TIME, default=None, help="Unix time of mission t = 0")
    parser.add_argument("--seq", type=U32, default=1, help="mission sequence number (a higher one replaces)")
    add_zenoh_arguments(parser, identity="operator")


def run(args: argparse.Namespace) -> int:
    import time

    from zswarm.cli.options import stop_on_signals
    from zswarm.protocol.keys import KeySpace
    from zswarm.protocol.messages import Mission
    from zswarm.protocol.mission_service import MissionServer
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings
    from zswarm.scenarios.loader import load_scenario, scenario_to_toml

    stop = stop_on_signals()
    scenario = load_scenario(args.scenario)
    epoch = args.start_epoch if args.start_epoch is not None else time.time() + args.lead
    mission = Mission(epoch, args.seq, scenario_to_toml(scenario), args.swarm)
    with open_session(zenoh_settings(args, identity="operator")) as session, \
            MissionServer(session, KeySpace(args.swarm), mission):
        print(f"mission {args.seq} ({scenario.name}) on swarm {args.swarm!r} starts at epoch {epoch:.3f}, "
              f"time scale {scenario.time_scale:g}", flush=True)
        stop.wait()
    return 0
