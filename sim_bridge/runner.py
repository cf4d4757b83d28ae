"""``zswarm sim``: the world in real time on the mission clock, CAN in, poses out over Zenoh.

Physics at ``rate`` Hz (default 200) on absolute deadlines; poses at ``pose_rate`` Hz (default 100)
stamped with mission time; world diagnostics once a second. A step computes the world at t + dt;
its poses, encoder estimates and heartbeats go out once the clock has reached t + dt, never ahead of
it. SIGINT/SIGTERM stop the loop; buses and the Zenoh session are always closed.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from zswarm.mission.clock import MissionClock
from zswarm.mission.gate import MissionGate
from zswarm.protocol.canbus import CanConfig, open_bus
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission, RobotPose, WorldDiagnostics, next_seq, u32
from zswarm.protocol.mission_service import wait_for_mission
from zswarm.protocol.odrive import Frame
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.records.exits import WorldExit
from zswarm.runtime.health import health_file
from zswarm.runtime.pacer import Pacer, mission_pacer
from zswarm.scenarios.model import Scenario
from zswarm.sim_bridge import POSE_RATE, WORLD_RATE
from zswarm.sim_bridge.can_side import ReadablePorts, RobotCanPort
from zswarm.sim_bridge.truth import TruthRecord, TruthRow, truth_rows
from zswarm.sim_bridge.world import Robot, World

log = logging.getLogger("zswarm.sim")


@dataclass
class SimHooks:
    """Where a benchmark or an experiment looks into (or pokes) the running world; all optional.

    ``before_step(world)`` runs before each physics step, ``after_poses(world)`` after each pose
    publication, ``on_apply(robot, frame, t)`` as each CAN command takes effect.
    """

    before_step: Callable[[World], None] | None = None
    after_poses: Callable[[World], None] | None = None
    on_apply: Callable[[Robot, Frame, float], None] | None = None


@dataclass
class SimOptions:
    rate: float = WORLD_RATE
    pose_rate: float = POSE_RATE
    duration: float | None = None  # mission seconds; default: the scenario's
    start_epoch: float | None = None  # Unix time of mission t = 0; default: now
    swarm: str = "default"
    view: bool = False
    out: Path | None = None  # folder of the world's ground-truth record (truth.npy, events, meta); None: none
    health_file: Path | None = None  # rewritten with the loop's diagnostics every second (zswarm/runtime/health.py)
    stop: threading.Event = field(default_factory=threading.Event)
    hooks: SimHooks = field(default_factory=SimHooks)


def await_mission(zenoh: ZenohSettings, swarm: str, stop: threading.Event) -> tuple[Mission, Scenario] | None:
    """``zswarm sim --mission``: declare ``world/alive`` (launchers wait for it) and wait for the mission.

    The first mission the gate accepts (for this swarm, its scenario valid) is the world's; refusals are
    logged. Returns None when stopped while waiting.
    """
    keys = KeySpace(swarm)
    gate = MissionGate(swarm)
    taken: list[tuple[Mission, Scenario]] = []

    def take(mission: Mission) -> bool:
        verdict = gate.offer(mission)
        if verdict.refused is not None:
            log.warning("mission refused: %s", verdict.refused)
        elif verdict.scenario is not None:
            taken.append((mission, verdict.scenario))
        return bool(taken)

    with open_session(zenoh) as session:
        token = session.liveliness().declare_token(keys.world_alive)
        wait_for_mission(session, keys, stop, take)
        token.undeclare()
    return taken[-1] if taken else None


class _Publisher:
    """The world's Zenoh side: its liveliness token, every robot's pose, its diagnostics once a second."""

    def __init__(self, session: zenoh.Session, keys: KeySpace, world: World) -> None:
        self.world = world
        self.token = session.liveliness().declare_token(keys.world_alive)
        self.pose_pubs = [session.declare_publisher(keys.pose(r.id)) for r in world.robots]
        self.diag_pub = session.declare_publisher(keys.world_diag)
        self.seq = 0

    def poses(self) -> list[TruthRow]:
        """Publish every robot's pose now; returns the rows the truth record keeps (see ``TRUTH_DTYPE``)."""
        self.seq = next_seq(self.seq)
        rows = truth_rows(self.world, self.seq)
        for (t, seq, rid, x, y, th, v, r, _, _), pub in zip(rows, self.pose_pubs, strict=True):
            pub.put(RobotPose(rid, seq, t, x, y, th, v, r).encode())
        return rows

    def diagnostics(self, rtf: float, overruns: int) -> None:
        w = self.world
        recent = tuple((c.a, c.b, c.start, c.peak_impulse) for c in w.log.contacts.recent)
        self.diag_pub.put(WorldDiagnostics(u32(w.steps), w.time, rtf, u32(w.steps), u32(overruns),
                                           u32(len(w.log.contacts)), recent).encode())
        log.info("t=%.1f s rtf=%.3f overruns=%d contacts=%d", w.time, rtf, overruns, len(w.log.contacts))

    def close(self) -> None:
        self.token.undeclare()


def run_sim(scenario: Scenario, can_config: CanConfig, zenoh: ZenohSettings, options: SimOptions) -> WorldExit:
    """Run the world until the mission's duration or ``options.stop``; returns its exit record (printed last)."""
    world = World(scenario, options.rate)
    duration = scenario.duration if options.duration is None else options.duration
    with ExitStack() as stack:
        ports = []
        for robot in world.robots:
            bus = open_bus(can_config, robot.id)
            stack.callback(bus.shutdown)
            ports.append(RobotCanPort(robot, bus, options.hooks.on_apply))
        session = stack.enter_context(open_session(zenoh))
        publisher = _Publisher(session, KeySpace(options.swarm), world)
        stack.callback(publisher.close)
        view = None
        if options.view:
            from zswarm.sim_bridge.view import LiveView

            view = LiveView(world)
        # mission time now (negative before the start); by default the mission starts as the loop does,
        # after the buses and the session are open
        clock = MissionClock(time.time() if options.start_epoch is None else options.start_epoch, scenario.time_scale)
        truth = None
        if options.out is not None:
            truth = stack.enter_context(TruthRecord(options.out, world, _truth_meta(scenario, options, clock.epoch)))
        # steps on the mission clock's grid: the poses describe the instants j / pose_rate, on which the agents'
        # ticks fall too (a little after them: AgentSettings.tick_offset), whenever each process started
        pacer = _start_on_grid(world, clock)
        sim_start = world.time
        _loop(world, ports, publisher, truth, view, options, clock, duration, pacer)
        wall = pacer.elapsed()
    return _summary(world, ports, pacer, sim_start, wall)


def _truth_meta(scenario: Scenario, options: SimOptions, start_epoch: float) -> dict[str, Any]:
    from zswarm.scenarios.loader import scenario_to_toml

    return {"swarm": options.swarm, "start_epoch": start_epoch, "time_scale": scenario.time_scale,
            "rate": options.rate, "pose_rate": options.pose_rate,
            "robots": list(range(1, scenario.n_robots + 1)), "scenario_name": scenario.name,
            "scenario": scenario_to_toml(scenario)}


def _start_on_grid(world: World, clock: MissionClock) -> Pacer:
    """The world's pacer, its steps due at the mission instants ``k * dt`` (its elapsed time, lateness and
    stalls in mission seconds), and ``world.time`` one step before the first: each step's results go out at
    the instant they describe, on the grid the agents tick on, however late this process got here (a start
    late by some milliseconds made every pose of a run that much late: the pose-triggered agents of one run
    took their poses 14-17 ms old, of another 3-5 ms)."""
    pacer = mission_pacer(world.dt, clock.time_scale, grid=(0.0, clock.now))
    first = clock.now() + (pacer.deadline(1) - pacer.clock())  # the first step's mission instant, on the grid
    world.time = round(first / world.dt) * world.dt - world.dt
    return pacer


def _loop(world: World, ports: list[RobotCanPort], publisher: _Publisher, truth: TruthRecord | None, view: Any,
          options: SimOptions, clock: MissionClock, duration: float, pacer: Pacer) -> None:
    readable = ReadablePorts(ports)
    try:
        _steps(world, ports, readable, publisher, truth, view, options, clock, duration, pacer)
    finally:
        readable.close()


def _steps(world: World, ports: list[RobotCanPort], readable: ReadablePorts, publisher: _Publisher,
           truth: TruthRecord | None, view: Any, options: SimOptions, clock: MissionClock, duration: float,
           pacer: Pacer) -> None:
    pose_every = max(1, round(options.rate / options.pose_rate))
    diag_every = max(1, round(options.rate))
    view_every = max(1, round(options.rate / 20))
    sim_start = world.time
    hooks = options.hooks
    health = health_file(options.health_file)
    stalls = 0
    readable.poll(world.time, clock)
    while not options.stop.is_set() and world.time < duration:
        if hooks.before_step is not None:
            hooks.before_step(world)
        world.step()
        pacer.wait()  # the step's results go out at the time they describe, never ahead of it
        if truth is not None and stalls != pacer.stall_count and pacer.last_stall is not None:  # (one per wait)
            stalls = pacer.stall_count
            truth.stall(sim_start + pacer.last_stall[0], pacer.last_stall[1])
        # the commands that came by this instant, before its heartbeats: an axis told IDLE during the step says so
        # in the heartbeat at its end, as a real axis (acting on a command within its control cycle) does; taken
        # before the step instead, that heartbeat reported the state before the command
        readable.poll(world.time, clock)
        for port in ports:
            port.publish(world.time)
        if round(world.time / world.dt) % pose_every == 0:  # the pose instants j / pose_rate of the mission clock
            rows = publisher.poses()
            if truth is not None:
                truth.poses(rows)
            if hooks.after_poses is not None:
                hooks.after_poses(world)
        if world.steps % diag_every == 0:
            rtf = (world.time - sim_start) / max(pacer.elapsed(), 1e-9)
            publisher.diagnostics(rtf, pacer.overruns)
            if health is not None:
                health.beat({"world": True, "t": world.time, "real_time_factor": rtf, "overruns": pacer.overruns})
        if view is not None and world.steps % view_every == 0:
            view.update()


def _summary(world: World, ports: list[RobotCanPort], pacer: Pacer, sim_start: float, wall: float) -> WorldExit:
    return WorldExit(
        steps=world.steps,
        mission_time=world.time,
        real_time_factor=(world.time - sim_start) / max(wall, 1e-9),
        overruns=pacer.overruns,
        max_lateness=pacer.max_lateness,
        stalls=[[sim_start + since, late] for since, late in pacer.stalls],
        stall_count=pacer.stall_count,
        watchdog_trips={str(r.id): sorted({t for axis in r.axes.values() for t in axis.watchdog_trips.first})
                        for r in world.robots},
        contacts=[dict(vars(c)) for c in world.log.contacts.first],
        contact_count=world.log.contacts.count,
        wall_touches=world.log.wall_touches,
        can={f"robot{p.robot.id}": {"received": p.received, "malformed": p.malformed, "foreign": p.foreign,
                                     "sent": p.sent, "bus_dropped": getattr(p.bus, "dropped", 0),
                                     "receive_errors": getattr(p.bus, "receive_errors", 0)} for p in ports},
    )
