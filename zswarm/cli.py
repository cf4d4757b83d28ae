"""The ``zswarm`` command line: one sub-command per job, each with its own small module."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path


def _cmd_demo(args: argparse.Namespace) -> int:
    from zswarm.demo import run_demo

    return run_demo()


def _cmd_reference(args: argparse.Namespace) -> int:
    from zswarm.reference.run import describe, run_reference
    from zswarm.scenarios.loader import load_scenario

    scenario = load_scenario(args.scenario)
    summary = run_reference(scenario, args.out, robot_limits=args.robot_limits, progress=not args.quiet)
    print(describe(summary, args.out))
    return 0


def _cmd_sim(args: argparse.Namespace) -> int:
    import json
    import logging

    from zswarm.lifecycle import install_signal_handlers
    from zswarm.protocol.canbus import can_config
    from zswarm.protocol.zenoh_session import zenoh_settings
    from zswarm.scenarios.loader import load_scenario
    from zswarm.sim_bridge.runner import SimOptions, run_sim

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    scenario = load_scenario(args.scenario)
    options = SimOptions(rate=args.rate, pose_rate=args.pose_rate, duration=args.duration,
                         start_epoch=args.start_epoch, swarm=args.swarm, view=args.view)
    install_signal_handlers(options.stop)
    if args.mission and options.start_epoch is None:
        from zswarm.protocol.keys import KeySpace
        from zswarm.protocol.messages import Mission
        from zswarm.protocol.mission_service import wait_for_mission
        from zswarm.protocol.zenoh_session import open_session

        def take(mission: Mission) -> bool:
            nonlocal scenario
            scenario, options.start_epoch = mission.scenario(), mission.start_epoch
            return True

        keys = KeySpace(args.swarm)
        with open_session(zenoh_settings(args)) as session:
            token = session.liveliness().declare_token(keys.world_alive)  # ready: launchers wait for it
            taken = wait_for_mission(session, keys, options.stop, take)
            token.undeclare()
        if not taken:
            return 0  # stopped while waiting
    result = run_sim(scenario, can_config(args), zenoh_settings(args), options)
    print(json.dumps(result), flush=True)
    return 0


def _cmd_agent(args: argparse.Namespace) -> int:
    import logging

    from zswarm.agent.core import AgentSettings
    from zswarm.agent.neighbours import NeighbourPolicy
    from zswarm.agent.process import AgentOptions, AgentProcess
    from zswarm.lifecycle import install_signal_handlers
    from zswarm.protocol.canbus import can_config
    from zswarm.protocol.zenoh_session import zenoh_settings
    from zswarm.scenarios.loader import load_scenario

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    settings = AgentSettings(rate=args.rate, pose_timeout=args.pose_timeout, alpha_dot=args.alpha_dot,
                             policy=NeighbourPolicy(stale_after=args.stale_after, horizon=args.horizon))
    options = AgentOptions(robot_id=args.id, swarm=args.swarm, start_epoch=args.start_epoch, settings=settings,
                           duration=args.duration)
    install_signal_handlers(options.stop)
    agent = AgentProcess(load_scenario(args.scenario), options, can_config(args), zenoh_settings(args))
    return agent.run()


def _cmd_router(args: argparse.Namespace) -> int:
    import threading

    from zswarm.lifecycle import install_signal_handlers
    from zswarm.protocol.zenoh_session import ZenohSettings, open_session

    stop = threading.Event()
    install_signal_handlers(stop)
    settings = ZenohSettings(config_file=Path(args.zenoh_config) if args.zenoh_config else None, mode="router",
                             listen=tuple(args.listen.split(",")) if args.listen else None)
    with open_session(settings):
        print(f"zswarm router listening on {args.listen or '(config file endpoints)'}", flush=True)
        stop.wait()
    return 0


def _cmd_launch(args: argparse.Namespace) -> int:
    import logging

    from zswarm.deploy.launcher import Fault, LaunchOptions, describe_launch, launch
    from zswarm.lifecycle import install_signal_handlers
    from zswarm.scenarios.loader import load_scenario

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(message)s")
    scenario = load_scenario(args.scenario)
    agents = list(range(1, args.agents + 1)) if args.agents else None
    faults = [Fault.parse("kill", f) for f in args.kill_agent] + [Fault.parse("restart", f) for f in args.restart_agent]
    agent_args = ["--alpha-dot", args.alpha_dot, "--rate", str(args.rate)]
    options = LaunchOptions(out=args.out, duration=args.duration, agents=agents, swarm=args.swarm, faults=faults,
                            agent_args=agent_args, progress=not args.quiet, record=args.record, view=args.view,
                            netns=args.netns, live_port=args.live)
    install_signal_handlers(options.stop)
    summary = launch(scenario, options)
    print(describe_launch(summary, args.out))
    return 0


def _cmd_live(args: argparse.Namespace) -> int:
    import threading

    from zswarm.deploy.recording import FoxgloveBridge
    from zswarm.lifecycle import install_signal_handlers
    from zswarm.protocol.keys import KeySpace
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings

    stop = threading.Event()
    install_signal_handlers(stop)
    with open_session(zenoh_settings(args)) as session:
        bridge = FoxgloveBridge(session, KeySpace(args.swarm), live_port=args.port, mcap=args.mcap)
        try:
            where = f"ws://127.0.0.1:{bridge.live_port}"
            print(f"zswarm live: swarm {args.swarm!r} on {where} (Foxglove: Open connection)", flush=True)
            stop.wait()
        finally:
            bridge.close()
    print(f"zswarm live: {sum(bridge.counts.values())} messages bridged, {bridge.dropped} malformed dropped")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from zswarm.deploy.launcher import describe_launch
    from zswarm.deploy.replay import plot_results

    out = args.out or args.folder
    summary = plot_results(args.folder, out)
    print(describe_launch(summary, out) if "agents" in summary else json.dumps(summary, indent=2))
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from zswarm.deploy.replay import replay
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings

    with open_session(zenoh_settings(args)) as session:
        n = replay(args.file, session, speed=args.speed, swarm=args.swarm)
    print(f"replayed {n} messages from {args.file}")
    return 0


def _cmd_netns(args: argparse.Namespace) -> int:
    from zswarm.deploy import netns

    topo = netns.Topology(args.prefix, args.agents)
    if args.action == "up":
        netns.up(topo)
        print(f"namespaces {', '.join(topo.namespaces())} are up; router at {topo.router_endpoint}.\n"
              f"Run: ip netns exec {topo.ns('ctl')} zswarm launch SCENARIO --netns {args.prefix}")
    else:
        netns.down(topo)
        print(f"namespaces of {args.prefix} removed")
    return 0


def _cmd_mission(args: argparse.Namespace) -> int:
    import threading
    import time

    from zswarm.lifecycle import install_signal_handlers
    from zswarm.protocol.keys import KeySpace
    from zswarm.protocol.messages import Mission
    from zswarm.protocol.mission_service import MissionServer
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings
    from zswarm.scenarios.loader import load_scenario, scenario_to_toml

    stop = threading.Event()
    install_signal_handlers(stop)
    scenario = load_scenario(args.scenario)
    epoch = args.start_epoch if args.start_epoch is not None else time.time() + args.lead
    with open_session(zenoh_settings(args)) as session:
        server = MissionServer(session, KeySpace(args.swarm), Mission(epoch, args.seq, scenario_to_toml(scenario)))
        print(f"mission {args.seq} ({scenario.name}) on swarm {args.swarm!r} starts at epoch {epoch:.3f}", flush=True)
        stop.wait()
        server.close()
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.what == "law":
        from zswarm.bench_law import run_bench_law

        return run_bench_law(repeats=args.repeats)
    if args.what == "protocol":
        from zswarm.bench_protocol import run_bench_protocol

        return run_bench_protocol()
    if args.what == "latency":
        from zswarm.bench_latency import run_bench_latency

        return run_bench_latency()
    if args.what == "swarm":
        from zswarm.bench_swarm import run_bench_swarm

        return run_bench_swarm()
    if args.what == "alpha-dot":
        from zswarm.bench_alpha_dot import run_bench_alpha_dot

        return run_bench_alpha_dot()
    if args.what == "agent":
        from zswarm.bench_agent import run_bench_agent

        return run_bench_agent()
    if args.what == "world":
        from zswarm.bench_world import run_bench_world

        return run_bench_world()
    if args.what == "reference":
        from zswarm.bench_reference import run_bench_reference

        return run_bench_reference()
    raise AssertionError(args.what)


def build_parser() -> argparse.ArgumentParser:
    from zswarm.protocol.canbus import add_can_arguments
    from zswarm.protocol.zenoh_session import add_zenoh_arguments

    parser = argparse.ArgumentParser(prog="zswarm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="run the main demonstration on embedded defaults")
    demo.set_defaults(func=_cmd_demo)

    ref = sub.add_parser("reference", help="integrate the paper's ideal closed loop of a scenario")
    ref.add_argument("scenario", help="a preset name (e.g. paper-unicycle) or a scenario .toml file")
    ref.add_argument("--out", type=Path, required=True, help="results folder")
    ref.add_argument("--robot-limits", action="store_true",
                     help="add the scenario robot's wheel speed limit and motor lag")
    ref.add_argument("--quiet", action="store_true", help="no progress bar")
    ref.set_defaults(func=_cmd_reference)

    sim = sub.add_parser("sim", help="run the pymunk world: CAN wheel commands in, poses out over Zenoh")
    sim.add_argument("scenario", help="a preset name or a scenario .toml file")
    sim.add_argument("--rate", type=float, default=200.0, help="physics rate in Hz (default 200)")
    sim.add_argument("--pose-rate", type=float, default=100.0, help="pose publication rate in Hz (default 100)")
    sim.add_argument("--duration", type=float, default=None, help="mission seconds to run (default: scenario's)")
    sim.add_argument("--start-epoch", type=float, default=None, help="Unix time of mission t = 0 (default: now)")
    sim.add_argument("--swarm", default="default", help="swarm name (the Zenoh key prefix)")
    sim.add_argument("--view", action="store_true", help="live window of robots and desired formation")
    sim.add_argument("--mission", action="store_true",
                     help="take the scenario and start epoch from the mission on Zenoh (waits for it)")
    add_can_arguments(sim)
    add_zenoh_arguments(sim)
    sim.set_defaults(func=_cmd_sim)

    agent = sub.add_parser("agent", help="run one robot's decentralised agent")
    agent.add_argument("--id", type=int, required=True, help="robot id (from 1)")
    agent.add_argument("scenario", help="a preset name or a scenario .toml file (the mission on Zenoh wins)")
    agent.add_argument("--rate", type=float, default=50.0, help="control rate in Hz (default 50)")
    agent.add_argument("--alpha-dot", choices=["analytic", "numerical"], default="analytic",
                       help="analytic from shared terms (default) or filtered numerical derivative")
    agent.add_argument("--start-epoch", type=float, default=None,
                       help="Unix time of mission t = 0 (default: from the mission on Zenoh)")
    agent.add_argument("--duration", type=float, default=None, help="stop at this mission time")
    agent.add_argument("--pose-timeout", type=float, default=0.2, help="own pose age before fail-safe (s)")
    agent.add_argument("--stale-after", type=float, default=0.1, help="neighbour state age counted stale (s)")
    agent.add_argument("--horizon", type=float, default=0.5, help="neighbour state age counted lost (s)")
    agent.add_argument("--swarm", default="default", help="swarm name (the Zenoh key prefix)")
    add_can_arguments(agent)
    add_zenoh_arguments(agent)
    agent.set_defaults(func=_cmd_agent)

    router = sub.add_parser("router", help="a Python-hosted Zenoh router (no zenohd needed)")
    router.add_argument("--listen", default="tcp/127.0.0.1:7447", help="endpoints, comma-separated")
    router.add_argument("--zenoh-config", default=None, help="router config file (json5)")
    router.set_defaults(func=_cmd_router)

    launch = sub.add_parser("launch", help="run the whole swarm: router, world, one process per agent")
    launch.add_argument("scenario", help="a preset name, ring-N, or a scenario .toml file")
    launch.add_argument("--duration", type=float, default=None, help="mission seconds (default: scenario's)")
    launch.add_argument("--out", type=Path, default=Path("results") / "launch", help="results folder")
    launch.add_argument("--agents", type=int, default=None, help="agent processes for robots 1..N only")
    launch.add_argument("--swarm", default=None, help="swarm name (default: unique per run)")
    launch.add_argument("--rate", type=float, default=50.0, help="agents' control rate in Hz")
    launch.add_argument("--alpha-dot", choices=["analytic", "numerical"], default="analytic")
    launch.add_argument("--kill-agent", action="append", default=[], metavar="ID@T",
                        help="SIGKILL agent ID at mission time T (repeatable)")
    launch.add_argument("--restart-agent", action="append", default=[], metavar="ID@T",
                        help="restart agent ID at mission time T (repeatable)")
    launch.add_argument("--record", action="store_true",
                        help="MCAP of everything on Zenoh (Foxglove) and a candump log of every robot's bus")
    launch.add_argument("--view", action="store_true",
                        help="the world's live window: robots, headings, desired formation, contacts (needs a display)")
    launch.add_argument("--live", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                        help="Foxglove live WebSocket on 127.0.0.1:PORT (default 8765; 0 picks a free port)")
    launch.add_argument("--netns", default=None, metavar="PREFIX",
                        help="each process in its own network namespace PREFIX-* (zswarm netns up); "
                             "run the launcher itself in PREFIX-ctl")
    launch.add_argument("--quiet", action="store_true", help="no progress bar")
    launch.set_defaults(func=_cmd_launch)

    plot = sub.add_parser("plot", help="redraw a results folder's figures and summary from its recording")
    plot.add_argument("folder", type=Path, help="a launch results folder (poses.csv or recording.mcap)")
    plot.add_argument("--out", type=Path, default=None, help="write there instead of into the folder")
    plot.set_defaults(func=_cmd_plot)

    live = sub.add_parser("live", help="a running swarm, live in Foxglove (WebSocket on 127.0.0.1), until stopped")
    live.add_argument("--swarm", default="default", help="swarm name (the Zenoh key prefix)")
    live.add_argument("--port", type=int, default=8765, help="WebSocket port on 127.0.0.1 (0: any free port)")
    live.add_argument("--mcap", type=Path, default=None, help="also record what is bridged into this MCAP file")
    add_zenoh_arguments(live)
    live.set_defaults(func=_cmd_live)

    rep = sub.add_parser("replay", help="re-publish a recording on Zenoh at recorded pace")
    rep.add_argument("file", type=Path, help="a recording.mcap")
    rep.add_argument("--speed", type=float, default=1.0, help="pace factor (2 = twice as fast)")
    rep.add_argument("--swarm", default=None, help="publish under this swarm name instead of the recorded one")
    add_zenoh_arguments(rep)
    rep.set_defaults(func=_cmd_replay)

    mission = sub.add_parser("mission", help="publish a mission (put + queryable) until stopped")
    mission.add_argument("scenario", help="a preset name, ring-N, or a scenario .toml file")
    mission.add_argument("--swarm", default="default", help="swarm name (the Zenoh key prefix)")
    mission.add_argument("--lead", type=float, default=5.0, help="seconds from now to mission t = 0 (default 5)")
    mission.add_argument("--start-epoch", type=float, default=None, help="Unix time of mission t = 0")
    mission.add_argument("--seq", type=int, default=1, help="mission sequence number (a higher one replaces)")
    add_zenoh_arguments(mission)
    mission.set_defaults(func=_cmd_mission)

    ns = sub.add_parser("netns", help="create or remove the multi-host topology in network namespaces (root)")
    ns.add_argument("action", choices=["up", "down"])
    ns.add_argument("--prefix", default="zsw", help="namespace name prefix (default zsw)")
    ns.add_argument("--agents", type=int, default=4, help="agent hosts (default 4)")
    ns.set_defaults(func=_cmd_netns)

    bench = sub.add_parser("bench", help="benchmarks (speed is measured here, never in tests)")
    benches = ["law", "reference", "protocol", "world", "agent", "alpha-dot", "latency", "swarm"]
    bench.add_argument("what", choices=benches,
                       help="law: per-agent unicycle command time vs neighbours; "
                            "reference: real-time factor of the reference for 4, 16, 64 unicycles; "
                            "protocol: codec time per message and CAN frame vs plain struct; "
                            "world: physics steps/s with axes and CAN vs bare pymunk; "
                            "agent: tick cost vs neighbours, state latency vs raw Zenoh; "
                            "alpha-dot: analytic vs numerical alpha_dot against the limited reference; "
                            "latency: pose-to-wheel latency with 4 agents; swarm: agents sustained at 50 Hz")
    bench.add_argument("--repeats", type=int, default=2000, help="timed calls per point (default 2000)")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand; a deliberate zswarm error is one line on stderr and exit status 2."""
    from zswarm.errors import ZswarmError
    from zswarm.lifecycle import finished

    args = build_parser().parse_args(argv)
    try:
        code = int(args.func(args))
    except ZswarmError as err:
        print(f"zswarm: error: {err}", file=sys.stderr)
        code = 2
    if argv is None:  # a zswarm process, not a caller's: see lifecycle.finished
        finished()
    return code


if __name__ == "__main__":
    sys.exit(main())
