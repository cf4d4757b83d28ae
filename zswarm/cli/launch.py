"""``zswarm launch SCENARIO``: the whole swarm -- embedded router, world, one OS process per agent."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from zswarm.cli.options import (
    add_can_arguments,
    add_control_arguments,
    add_logging_arguments,
    add_ros2_arguments,
    add_scenario_argument,
    add_swarm_argument,
)
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.runtime.arguments import IN_FOLDER, LIVE_PORT, OUT_FOLDER, PORT, ROBOTS, SECONDS, SHARE, TEXT, TIME_SCALE

if TYPE_CHECKING:
    from zswarm.scenarios.model import Scenario

HELP = "run the whole swarm: router, world, one process per agent"
EXTRAS = ("sim", "viz")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--duration", type=SECONDS, default=None, help="mission seconds (default: scenario's)")
    parser.add_argument("--out", type=OUT_FOLDER, default=Path("results") / "launch", help="results folder")
    parser.add_argument("--agents", type=ROBOTS, default=None, help="agent processes for robots 1..N only")
    add_swarm_argument(parser, default=None, help_text="swarm name (default: unique per run)")
    add_control_arguments(parser)
    parser.add_argument("--kill-agent", action="append", type=TEXT, default=[], metavar="ID@T",
                        help="SIGKILL agent ID at mission time T (repeatable)")
    parser.add_argument("--restart-agent", action="append", type=TEXT, default=[], metavar="ID@T",
                        help="restart agent ID at mission time T (repeatable)")
    parser.add_argument("--join-agent", action="append", type=TEXT, default=[], metavar="ID@T",
                        help="start agent ID only at mission time T, a late joiner (repeatable)")
    parser.add_argument("--record", action="store_true",
                        help="MCAP of everything on Zenoh (Foxglove) and a candump log of every robot's bus")
    parser.add_argument("--view", action="store_true",
                        help="the world's live window: robots, headings, desired formation, contacts (needs a display)")
    parser.add_argument("--live", type=PORT, nargs="?", const=LIVE_PORT, default=None, metavar="PORT",
                        help=f"Foxglove live WebSocket on 127.0.0.1:PORT (default {LIVE_PORT}; 0 picks a free port)")
    parser.add_argument("--netns", type=TEXT, default=None, metavar="PREFIX",
                        help="each process in its own network namespace PREFIX-* (zswarm netns up); "
                             "run the launcher itself in PREFIX-ctl")
    parser.add_argument("--recorder-loss", type=SHARE, default=0.0, metavar="SHARE",
                        help="the recorder drops this share of what it receives (seeded): the results, computed "
                             "from the world's ground truth, stay the same; the summary reports the loss")
    parser.add_argument("--insecure", action="store_true",
                        help="plain TCP and no access control (default: mutual TLS, each process its own identity, "
                             "the router's access control; docs/security.md)")
    parser.add_argument("--certs", type=IN_FOLDER, default=None, metavar="DIR",
                        help="the certificates of zswarm certs to use (default: made for the run, kept in a cache)")
    parser.add_argument("--router", type=TEXT, default=None, metavar="ENDPOINT",
                        help="use the Zenoh router running at tcp/HOST:PORT (with --insecure) or tls/HOST:PORT (with "
                             "--certs and --swarm, the names its access control was made for) instead of starting one")
    parser.add_argument("--time-scale", type=TIME_SCALE, default=None, metavar="S",
                        help="run the mission clock S times slower than the wall clock, every rate, timeout and "
                             "watchdog with it: the same closed loop on a machine that cannot keep real time "
                             "(default: the scenario's time_scale, 1)")
    parser.add_argument("--ready-timeout", type=SECONDS, default=LaunchOptions.ready_timeout, metavar="SECONDS",
                        help="wait this long for every process to be ready before the mission starts (default "
                             f"{LaunchOptions.ready_timeout:g})")
    add_can_arguments(parser)
    parser.add_argument("--ros2", action="store_true",
                        help="the swarm as a ROS 2 node (rmw_zenoh): each robot's pose, odometry and wheels, /tf and "
                             "/diagnostics, from a zswarm ros2 child (docs/ros2.md)")
    add_ros2_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_logging_arguments(parser, default="warning")


def prepare(args: argparse.Namespace) -> tuple[Scenario, LaunchOptions]:
    """The launch's scenario and options, built and checked from the options; nothing is started. The control
    options go to every agent, so they are checked as an agent checks them (:func:`zswarm.cli.agent.prepare`)."""
    from zswarm.agent.impairment import check_specs
    from zswarm.cli import build_parser, command_module
    from zswarm.cli.options import control_args, ros2_options
    from zswarm.deploy.launch.plan import Fault, LaunchOptions, check_router
    from zswarm.protocol.canbus import can_config
    from zswarm.runtime.arguments import UsageError
    from zswarm.scenarios.loader import load_scenario, with_time_scale

    scenario = load_scenario(args.scenario)
    if args.time_scale is not None:
        scenario = with_time_scale(scenario, args.time_scale)
    if args.agents is not None and args.agents > scenario.n_robots:
        raise UsageError("--agents", f"{args.agents} agents, but scenario {scenario.name} has {scenario.n_robots} "
                                     "robots")
    agent_args = control_args(args, exclude=("impair",))  # (the specs: recorded, below)
    command_module("agent").prepare(build_parser("agent").parse_args(["agent", "--id", "1", args.scenario,
                                                                      *agent_args]))
    can = can_config(args)
    ros2 = ros2_options(args)
    if not args.ros2:
        for name, value in vars(ros2).items():
            if value != getattr(type(ros2)(), name):
                raise UsageError(f"--ros-{name}", "goes with --ros2 (the swarm as a ROS 2 node)")
    faults = [Fault.parse(kind, f) for kind, given in (("kill", args.kill_agent), ("restart", args.restart_agent),
                                                       ("join", args.join_agent)) for f in given]
    options = LaunchOptions(out=args.out, duration=args.duration,
                            agents=list(range(1, args.agents + 1)) if args.agents else None, swarm=args.swarm,
                            faults=faults, agent_args=agent_args,
                            impair=check_specs(args.impair or [], scenario.n_robots),
                            progress=not args.quiet, record=args.record, view=args.view, netns=args.netns,
                            live_port=args.live, recorder_loss=args.recorder_loss, insecure=args.insecure,
                            certs=args.certs, router=args.router, ready_timeout=args.ready_timeout,
                            can_interface=can.interface, can_channel=can.channel,
                            ros2=ros2 if args.ros2 else None)
    if options.router is not None:
        check_router(options)
    return scenario, options


def run(args: argparse.Namespace) -> int:
    from zswarm.cli.options import setup_logging, stop_on_signals
    from zswarm.deploy.launch.launcher import launch
    from zswarm.extras import require
    from zswarm.results.describe import describe_launch

    if args.record or args.live is not None:
        require("zswarm launch --record/--live", "record")
    if args.ros2:
        require("zswarm launch --ros2", "ros2")
    setup_logging(args)
    scenario, options = prepare(args)
    options.stop = stop_on_signals()
    summary = launch(scenario, options)
    print(describe_launch(summary, args.out))
    return 0
