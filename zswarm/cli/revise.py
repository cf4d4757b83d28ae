"""``zswarm revise --eta-f V[,V...]``: revise the running mission's eta_f from one instant on, and hold it."""

from __future__ import annotations

import argparse

from zswarm.cli.options import add_swarm_argument, add_zenoh_arguments
from zswarm.runtime.arguments import SECONDS, SECONDS_OR_ZERO, number, number_list

HELP = "give the running mission a new eta_f from one mission instant on (zswarm.mission.revision), until stopped"
EXTRAS = ()
ETA = number(-1e6, 1e6, unit="(an eta_f component)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--eta-f", type=number_list(ETA), required=True, metavar="V[,V...]",
                        help="the new eta_f, one value per component of the formation's eta")
    parser.add_argument("--at", type=SECONDS, default=None, metavar="T",
                        help="mission time it takes effect (at least --lead ahead; default: --lead ahead)")
    parser.add_argument("--lead", type=SECONDS_OR_ZERO, default=2.0,
                        help="wall seconds a revision must be ahead of now, to reach every agent first "
                             "(default 2; never under 0.5: zswarm.mission.revision.MIN_LEAD)")
    add_swarm_argument(parser)
    add_zenoh_arguments(parser, identity="operator")


def run(args: argparse.Namespace) -> int:
    import time

    from zswarm.cli.options import stop_on_signals
    from zswarm.errors import ScenarioError
    from zswarm.mission.gate import MissionGate
    from zswarm.mission.revision import revision_mission
    from zswarm.protocol.keys import KeySpace
    from zswarm.protocol.mission_service import MissionServer, fetch_mission
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings

    stop = stop_on_signals()
    keys = KeySpace(args.swarm)
    with open_session(zenoh_settings(args, identity="operator")) as session:
        running = fetch_mission(session, keys).mission
        gate = MissionGate(args.swarm)
        if running is None or gate.offer(running).scenario is None or gate.scenario is None:
            raise ScenarioError(f"swarm {args.swarm!r}: no valid mission answers on {keys.mission}, so none to "
                                "revise")
        mission = revision_mission(running, gate.scenario, args.eta_f, args.at, args.lead, time.time())
        verdict = gate.offer(mission)
        if verdict.revised_at is None:
            raise ScenarioError(verdict.refused or "the revision was refused")
        with MissionServer(session, keys, mission):
            print(f"mission {mission.mission_seq} revises mission {running.mission_seq} of swarm {args.swarm!r}: "
                  f"eta_f = {list(args.eta_f)} from t = {verdict.revised_at:.3f} s; held until stopped", flush=True)
            stop.wait()
    return 0
