"""``zswarm sim SCENARIO``: the pymunk world in real time -- CAN wheel commands in, poses out over Zenoh."""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING

from zswarm.cli.options import (
    add_can_arguments,
    add_health_argument,
    add_logging_arguments,
    add_realtime_argument,
    add_scenario_argument,
    add_swarm_argument,
    add_zenoh_arguments,
)
from zswarm.runtime.arguments import CHILD_SECONDS, HZ, OUT_FOLDER, UNIX_TIME
from zswarm.runtime.priority import WORLD_REALTIME
from zswarm.sim_bridge import POSE_RATE, WORLD_RATE

if TYPE_CHECKING:
    from zswarm.protocol.canbus import CanConfig
    from zswarm.protocol.zenoh_session import ZenohSettings
    from zswarm.scenarios.model import Scenario
    from zswarm.sim_bridge.runner import SimOptions

HELP = "run the pymunk world: CAN wheel commands in, poses out over Zenoh"
EXTRAS = ("sim",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--rate", type=HZ, default=WORLD_RATE, help=f"physics rate in Hz (default {WORLD_RATE:g})")
    parser.add_argument("--pose-rate", type=HZ, default=POSE_RATE,
                        help=f"pose publication rate in Hz (default {POSE_RATE:g})")
    parser.add_argument("--duration", type=CHILD_SECONDS, default=None,
                        help="mission seconds to run (default: scenario's)")
    parser.add_argument("--start-epoch", type=UNIX_TIME, default=None, help="Unix time of mission t = 0 (default: now)")
    add_swarm_argument(parser)
    parser.add_argument("--view", action="store_true", help="live window of robots and desired formation")
    parser.add_argument("--out", type=OUT_FOLDER, default=None,
                        help="folder for the world's ground-truth record (truth.npy: every pose it publishes, "
                             "truth_events.jsonl: contacts, wall touches, watchdog trips, stalls; truth.json)")
    add_realtime_argument(parser, "the world (every thread)", launch_asks=WORLD_REALTIME)
    add_health_argument(parser)
    parser.add_argument("--mission", action="store_true",
                        help="take the scenario and start epoch from the mission on Zenoh (waits for it)")
    add_can_arguments(parser)
    add_zenoh_arguments(parser, identity="world")
    add_logging_arguments(parser)


def prepare(args: argparse.Namespace) -> tuple[Scenario, SimOptions, CanConfig, ZenohSettings]:
    """The world's scenario and options, built and checked from the options; nothing is started."""
    from zswarm.protocol.canbus import can_config
    from zswarm.protocol.zenoh_session import zenoh_settings
    from zswarm.runtime.arguments import UsageError
    from zswarm.scenarios.loader import load_scenario
    from zswarm.sim_bridge.runner import SimOptions

    if args.pose_rate > args.rate:
        raise UsageError("--pose-rate", f"{args.pose_rate:g} Hz is faster than the physics (--rate {args.rate:g} Hz)")
    scenario = load_scenario(args.scenario)
    options = SimOptions(rate=args.rate, pose_rate=args.pose_rate, duration=args.duration,
                         start_epoch=args.start_epoch, swarm=args.swarm, view=args.view, out=args.out,
                         health_file=args.health_file)
    return scenario, options, can_config(args), zenoh_settings(args, identity="world")


def run(args: argparse.Namespace) -> int:
    from zswarm.cli.options import setup_logging, stop_on_signals
    from zswarm.extras import require
    from zswarm.records.exits import exit_line
    from zswarm.runtime.priority import request_realtime
    from zswarm.sim_bridge.runner import await_mission, run_sim

    if args.view:
        require("zswarm sim --view", "viz")
    setup_logging(args)
    scheduling = request_realtime(args.realtime)  # first: the threads started later inherit it
    logging.getLogger("zswarm.sim").info("scheduling: %s", scheduling)
    scenario, options, can, zenoh = prepare(args)
    options.stop = stop_on_signals()
    if args.mission and options.start_epoch is None:
        taken = await_mission(zenoh, args.swarm, options.stop)
        if taken is None:
            return 0  # stopped while waiting
        mission, scenario = taken
        options.start_epoch = mission.start_epoch
    result = run_sim(scenario, can, zenoh, options)
    result.scheduling = scheduling
    print(exit_line(result), flush=True)
    return 0
