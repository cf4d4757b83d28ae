"""``zswarm agent --id I SCENARIO``: one robot's decentralised agent as its own OS process."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from zswarm.agent.modes import MAX_STATE_AGE
from zswarm.agent.settings import AgentSettings
from zswarm.cli.options import (
    add_can_arguments,
    add_control_arguments,
    add_health_argument,
    add_logging_arguments,
    add_realtime_argument,
    add_scenario_argument,
    add_swarm_argument,
    add_zenoh_arguments,
)
from zswarm.runtime.arguments import CHILD_SECONDS, OUT_FILE, ROBOT_ID, SECONDS, SECONDS_OR_ZERO, UNIX_TIME
from zswarm.runtime.priority import AGENT_REALTIME

if TYPE_CHECKING:
    from zswarm.agent.options import AgentOptions
    from zswarm.protocol.canbus import CanConfig
    from zswarm.protocol.zenoh_session import ZenohSettings
    from zswarm.scenarios.model import Scenario

HELP = "run one robot's decentralised agent"
EXTRAS = ()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = AgentSettings()  # every default from the settings themselves
    parser.add_argument("--id", type=ROBOT_ID, required=True, help="robot id (from 1)")
    add_scenario_argument(parser, " (the mission on Zenoh wins)")
    add_control_arguments(parser)
    parser.add_argument("--start-epoch", type=UNIX_TIME, default=None,
                        help="Unix time of mission t = 0 (default: from the mission on Zenoh)")
    parser.add_argument("--duration", type=CHILD_SECONDS, default=None, help="stop at this mission time")
    parser.add_argument("--pose-timeout", type=SECONDS, default=d.pose_timeout,
                        help=f"own pose age before fail-safe (s; default {d.pose_timeout:g})")
    parser.add_argument("--pose-resume", type=SECONDS_OR_ZERO, default=d.pose_resume,
                        help="s the own poses must be on time again before a robot held for their timeout drives "
                             f"(default {d.pose_resume:g})")
    parser.add_argument("--stale-after", type=SECONDS, default=d.policy.stale_after,
                        help=f"neighbour state age counted stale (s; default {d.policy.stale_after:g})")
    parser.add_argument("--horizon", type=SECONDS, default=d.policy.horizon,
                        help=f"neighbour state age counted lost (s; default {d.policy.horizon:g})")
    parser.add_argument("--max-state-age", type=SECONDS_OR_ZERO, default=d.max_state_age,
                        help="hold the robot (fail-safe) while a graph neighbour's states are, on average over the "
                             "last 2 s, older than this when used (s; default by compensation, measured: "
                             + ", ".join(f"{c} {a:g}" for c, a in MAX_STATE_AGE.items()) + "; 0: never)")
    parser.add_argument("--join-timeout", type=SECONDS_OR_ZERO, default=d.join_timeout,
                        help="hold the wheels at zero, from the first mission tick, until every robot has been heard "
                             f"or this many seconds have passed (default {d.join_timeout:g})")
    parser.add_argument("--tick-log", type=OUT_FILE, default=None, metavar="PATH",
                        help="append a line per tick: mission time, the law's (v, r), the wheel setpoints sent "
                             "(rev/s), fail-safe; '{id}' becomes the robot id")
    add_health_argument(parser)
    add_realtime_argument(parser, "the control loop's thread", launch_asks=AGENT_REALTIME)
    add_swarm_argument(parser)
    add_can_arguments(parser)
    add_zenoh_arguments(parser, identity="robot-<id>")
    add_logging_arguments(parser)


def prepare(args: argparse.Namespace) -> tuple[Scenario, AgentOptions, CanConfig, ZenohSettings]:
    """What the agent runs with, built and checked from the options; nothing is started (``run`` starts it; the
    option fuzz of the tests calls this alone). A setting out of range names its option."""
    from zswarm.agent.impairment import for_robot
    from zswarm.agent.neighbours import NeighbourPolicy
    from zswarm.agent.options import AgentOptions
    from zswarm.agent.settings import SettingsError
    from zswarm.protocol.access import robot_identity
    from zswarm.protocol.canbus import can_config
    from zswarm.protocol.zenoh_session import zenoh_settings
    from zswarm.runtime.arguments import UsageError, writable_file
    from zswarm.scenarios.loader import load_scenario

    try:
        settings = AgentSettings(rate=args.rate, pose_timeout=args.pose_timeout, pose_resume=args.pose_resume,
                                 alpha_dot=args.alpha_dot, join_timeout=args.join_timeout, share_rate=args.share_rate,
                                 tick_phase=args.tick_phase, tick_offset=args.tick_offset,
                                 compensation=args.compensation, adaptive_timeouts=args.adaptive_timeouts,
                                 guard=args.guard, tick_trigger=args.tick_trigger, max_state_age=args.max_state_age,
                                 policy=NeighbourPolicy(stale_after=args.stale_after, horizon=args.horizon))
    except SettingsError as err:
        raise UsageError("--" + err.field.replace("_", "-"), err.reason) from err
    options = AgentOptions(robot_id=args.id, swarm=args.swarm, start_epoch=args.start_epoch, settings=settings,
                           duration=args.duration, realtime=args.realtime, tick_log=args.tick_log,
                           health_file=args.health_file, impairment=for_robot(args.impair or [], args.id))
    if args.tick_log is not None and not writable_file(Path(str(args.tick_log).replace("{id}", str(args.id)))):
        raise UsageError("--tick-log", f"{args.tick_log}: expected a path to write a file at (absent, or a regular "
                                       "file), for this robot")
    scenario = load_scenario(args.scenario)
    if args.id > scenario.n_robots:
        raise UsageError("--id", f"robot {args.id} is not in scenario {scenario.name}'s robots 1..{scenario.n_robots}")
    return scenario, options, can_config(args), zenoh_settings(args, identity=robot_identity(args.id))


def run(args: argparse.Namespace) -> int:
    from zswarm.agent.process import AgentProcess
    from zswarm.cli.options import setup_logging, stop_on_signals
    from zswarm.records.exits import exit_line

    setup_logging(args)
    scenario, options, can, zenoh = prepare(args)
    options.stop = stop_on_signals()
    agent = AgentProcess(scenario, options, can, zenoh)
    code = agent.run()
    print(exit_line(agent.summary()), flush=True)  # the launcher reads the agent's own counts from this line
    return code
