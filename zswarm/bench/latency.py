"""``zswarm bench latency``: pose sampled in the world -> wheel speed applied in the world, 4 agents.

The world runs in this process (instrumented) with the router and four ``zswarm agent`` processes as
in a launch. Every second, after the formation has settled, one robot's heading is kicked by 0.6 rad
at a known physics step. Its agent sees the kick in its next pose and answers with a heading-rate
change of about d * 0.6 = 3 rad/s, i.e. a Set_Input_Vel jump of about 1 rev/s at each wheel. The latency
is the time from the first pose publication that carries the kick to the physics step at which the
world applies the first Set_Input_Vel reflecting it (its arrival on the world's bus): pose publication,
Zenoh via the router, the wait for the agent's next tick (0-20 ms at 50 Hz, ``--tick-offsets``: side by
side), the law, CAN over the loopback bus.
The world is ``zswarm sim``'s own loop (``run_sim``), watched and kicked through its ``SimHooks``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from zswarm.agent.modes import TICK_TRIGGERS
from zswarm.analysis.outputs import write_scenario
from zswarm.bench.agent import ping_latency
from zswarm.bench.tools import jsonable, machine_line, write_results
from zswarm.deploy.launch.parts import ChildGroup, RouterProcess
from zswarm.deploy.launch.plan import LaunchOptions, LaunchPlan
from zswarm.deploy.launch.processes import Child, zswarm_command
from zswarm.protocol.canbus import CanConfig
from zswarm.protocol.messages import Mission
from zswarm.protocol.mission_service import MissionServer
from zswarm.protocol.odrive import Frame, SetInputVel
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.runtime.arguments import OUT_FILE, SECONDS, TICK_OFFSET, choice_list, number_list
from zswarm.runtime.priority import WORLD_REALTIME, request_realtime
from zswarm.scenarios.loader import load_scenario, scenario_to_toml

if TYPE_CHECKING:
    from zswarm.records.exits import WorldExit
    from zswarm.sim_bridge.world import Robot, World

HELP = "pose-to-wheel latency with 4 agent processes, the world instrumented in this process"
EXTRAS = ("sim",)
SCENARIO = "square-constant"
ROW = "bench-latency-row: "  # a run's figures, on its process's stdout
KICK = 0.6
THRESHOLD = 0.4  # rev/s


class KickWatch:
    """Kicks one robot's heading about every second after ``settle``; times the first wheel command answering it.

    Each kick lands at a random phase of the agents' 20 ms tick grid (seeded), so the tick phase is
    sampled uniformly instead of at one phase locked to the mission clock.
    """

    def __init__(self, settle: float, seed: int = 1) -> None:
        self.rng = np.random.default_rng(seed)
        self.next_kick, self.k = settle + self.rng.uniform(0.0, 0.02), 0
        self.kick: dict | None = None
        self.last_cmd: dict[int, float] = {}
        self.samples: list[float] = []

    def before_step(self, world: World) -> None:
        if world.time >= self.next_kick and self.kick is None:
            robot = world.robots[self.k % len(world.robots)]
            robot.body.angle += KICK
            self.kick = {"robot": robot.id, "published": None}
            self.k += 1
            self.next_kick = float(np.floor(self.next_kick)) + 1.0 + self.rng.uniform(0.0, 0.02)

    def after_poses(self, world: World) -> None:
        if self.kick is not None and self.kick["published"] is None:
            self.kick["published"] = world.time

    def on_apply(self, robot: Robot, frame: Frame, t: float) -> None:
        if not isinstance(frame, SetInputVel) or frame.node_id != robot.right.node_id:
            return
        kick = self.kick
        if (kick is not None and kick["robot"] == robot.id and kick["published"] is not None
                and abs(frame.velocity - self.last_cmd.get(robot.id, 0.0)) > THRESHOLD):
            self.samples.append(t - kick["published"])
            self.kick = None
        self.last_cmd[robot.id] = frame.velocity


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=SECONDS, default=40.0, help="mission seconds (default 40)")
    parser.add_argument("--tick-offsets", type=number_list(TICK_OFFSET), default=(0.003,),
                        help="the agents' tick offsets after the pose instants to run, side by side, comma-separated "
                             "(default 0.003 s: the agents' default)")
    parser.add_argument("--tick-triggers", type=choice_list("tick trigger", TICK_TRIGGERS), default=("clock",),
                        help="the agents' tick triggers to run, side by side, comma-separated (clock, pose; "
                             "default clock)")
    parser.add_argument("--results", type=OUT_FILE, default=None, metavar="FILE",
                        help="write every run's figures and the machine as JSON to FILE, after every run (the "
                             "repository keeps the file the docs quote: experiments/results/bench-latency.json)")
    parser.add_argument("--one-run", default=None, help=argparse.SUPPRESS)  # a run in its own process (below)


def run(args: argparse.Namespace) -> int:
    """Each run in a process of its own: its world takes SCHED_FIFO for every thread, as a launch's does, and a
    later run's router and agents must not inherit it from this process."""
    if args.one_run is not None:
        trigger, offset = args.one_run.split(",")
        code, row = run_bench_latency(duration=args.duration, tick_offset=float(offset), tick_trigger=trigger)
        print(ROW + json.dumps(jsonable(row)), flush=True)
        return code
    rows: list[dict[str, Any]] = []
    worst = 0
    for trig in args.tick_triggers:
        for off in args.tick_offsets:
            done = subprocess.run(zswarm_command("bench", "latency", "--duration", str(args.duration),
                                                 "--one-run", f"{trig},{off}"), stdout=subprocess.PIPE, text=True)
            lines = done.stdout.splitlines()
            print("\n".join(line for line in lines if not line.startswith(ROW)), flush=True)
            worst = max(worst, done.returncode)
            for row in (json.loads(line.removeprefix(ROW)) for line in lines if line.startswith(ROW)):
                # from here, at normal scheduling (the run's process gave every thread SCHED_FIFO)
                raw = ping_latency(500)["tcp/raw"]
                row.update(ping_p50=raw[0] / 1e3, ping_p99=raw[1] / 1e3)
                print(f"  a raw 64-byte Zenoh ping after the run: p50 {raw[0] / 1e3:.3f} ms, "
                      f"p99 {raw[1] / 1e3:.3f} ms one-way", flush=True)
                rows.append(row)
            if args.results is not None:  # after every run: an interrupted benchmark keeps what it measured
                write_results(args.results, {"benchmark": "zswarm bench latency", "duration_s": args.duration,
                                             "scenario": SCENARIO, "rows": rows})
    return worst


def _run_world(plan: LaunchPlan, watch: KickWatch, duration: float) -> WorldExit:
    """The router and four agents as children, the world here with ``watch``'s hooks; the world's exit record."""
    from zswarm.sim_bridge.runner import SimHooks, SimOptions, run_sim

    agents = [Child(f"agent{rid}", plan.agent_command(rid), plan.logs / f"agent{rid}.log") for rid in plan.agents]
    def client(identity: str) -> ZenohSettings:
        return ZenohSettings(mode="client", connect=(plan.endpoint,), certs=plan.certs,
                             identity=identity if plan.certs else None)

    with ExitStack() as stack:
        stack.enter_context(RouterProcess(plan.router_command(), plan.router_host, plan.port,
                                          plan.logs / "router.log"))
        stack.enter_context(ChildGroup(agents, [agents]))  # (they wait for the mission)
        # the world at the priority a launch gives it, every thread of this process from here on (the children
        # above were started at normal scheduling, as a launch starts them; the agents ask for their own)
        scheduling = request_realtime(WORLD_REALTIME)
        session = stack.enter_context(open_session(client("operator")))
        epoch = time.time() + 4.0
        mission = Mission(epoch, 1, scenario_to_toml(plan.scenario), plan.swarm)
        stack.enter_context(MissionServer(session, plan.keys, mission))
        hooks = SimHooks(before_step=watch.before_step, after_poses=watch.after_poses, on_apply=watch.on_apply)
        summary = run_sim(plan.scenario, CanConfig("zswarm_udp", plan.can_channel), client("world"),
                          SimOptions(duration=duration, start_epoch=epoch, swarm=plan.swarm, hooks=hooks))
        summary.scheduling = scheduling
        return summary


def run_bench_latency(duration: float = 40.0, settle: float = 6.0, out_dir: str = "/tmp/zswarm-bench-latency",
                      tick_offset: float = 0.003, tick_trigger: str = "clock") -> tuple[int, dict[str, Any]]:
    """One run: its exit code and its figures (ms; None where nothing was measured)."""
    out = Path(out_dir)
    scenario = load_scenario(SCENARIO)
    plan = LaunchPlan.make(scenario, LaunchOptions(out=out, agents=[1, 2, 3, 4],
                                                   agent_args=["--tick-offset", str(tick_offset),
                                                               "--tick-trigger", tick_trigger]))
    out.mkdir(parents=True, exist_ok=True)
    write_scenario(plan.scenario_file, scenario)
    watch = KickWatch(settle)
    world = _run_world(plan, watch, duration)
    lat = np.array(watch.samples) * 1e3
    print(machine_line())
    when = (f"on their pose's arrival (at most {tick_offset * 1e3:g} ms after its instant)" if tick_trigger == "pose"
            else f"{tick_offset * 1e3:g} ms after the pose instants")
    print(f"pose-in-world -> wheel-command-in-world latency, 4 agents at 50 Hz ticking {when}, world at 200 Hz, "
          f"via the router ({plan.security}):")
    row: dict[str, Any] = {"tick_trigger": tick_trigger, "tick_offset_ms": tick_offset * 1e3, "kicks": len(lat),
                           "security": plan.security}
    if len(lat) == 0:
        print(f"  no kick was answered (see the agents' logs in {plan.logs})")
        return 1, row
    row.update(kick_p50=float(np.percentile(lat, 50)), kick_p99=float(np.percentile(lat, 99)),
               kick_min=float(lat.min()), kick_max=float(lat.max()))
    print(f"  {len(lat)} kicks: p50 {np.percentile(lat, 50):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms, "
          f"min {lat.min():.1f} ms, max {lat.max():.1f} ms")
    print("  (includes the wait for the agent's next tick: a kick lands in either of the two 100 Hz pose instants "
          "of a 20 ms tick; and the world's next 5 ms step)")
    print(f"  world ({world.scheduling}): real-time factor {world.real_time_factor:.3f}, "
          f"{world.stall_count} stalls over 0.1 s")
    row.update(_print_loop_latency(plan), world_stalls=world.stall_count, world_scheduling=world.scheduling)
    return 0, row


def _print_loop_latency(plan: LaunchPlan) -> dict[str, float]:
    """The loop's own latency, as each agent measured it -- from the sample time of the pose a command was
    computed from to the command's send (the CAN hop after it is the loopback bus, about 0.1 ms)."""
    from zswarm.records.exits import AgentExit, read_exit

    lat = [read_exit(plan.logs / f"agent{rid}.log", AgentExit) for rid in plan.agents]
    got = [s.command_latency for s in lat if s is not None and s.command_latency]
    if not got:
        print("  loop latency: no agent reported one")
        return {}
    p50 = sorted(g["p50"] for g in got)[len(got) // 2] * 1e3
    p99 = max(g["p99"] for g in got) * 1e3
    print(f"  loop latency (pose sample time -> its command sent, each agent's own count): p50 {p50:.2f} ms "
          f"(median of the agents'), p99 {p99:.2f} ms (worst agent's)")
    return {"loop_p50": p50, "loop_p99": p99}
