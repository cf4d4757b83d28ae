"""``zswarm launch``: the embedded router, the world and one OS process per agent, as one run.

Order: a Python-hosted Zenoh router on 127.0.0.1 (no zenohd), the launcher's own client session, its
recorders, then the world and the agents, which all wait for the mission; once each has declared its
liveliness token (however long a loaded machine takes to start them), the mission goes out (put +
queryable) with its t = 0 ``lead`` seconds ahead. CAN stays on this machine (``zswarm_udp``:
loopback-only multicast, one group per robot). Children are supervised: one that exits unexpectedly
is reported with its exit code and last log lines. At the end, and on Ctrl-C, agents stop first (they
zero their wheels), then the world, then the router -- the parts of :mod:`.parts`, unwound in reverse
from one ``ExitStack``. Faults for experiments: ``--kill-agent ID@T`` (SIGKILL), ``--restart-agent ID@T``
and ``--join-agent ID@T`` (started only then).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from zswarm.analysis import disturbances
from zswarm.analysis.outputs import write_scenario
from zswarm.analysis.overload import overload_warnings
from zswarm.deploy.launch import cpu
from zswarm.deploy.launch.parts import Capture, ChildGroup, RouterProcess, wait_until_ready
from zswarm.deploy.launch.plan import Fault, LaunchOptions, LaunchPlan
from zswarm.deploy.launch.processes import Child
from zswarm.deploy.launch.revisions import RevisionFollower
from zswarm.mission.clock import MissionClock
from zswarm.protocol.messages import Mission
from zswarm.protocol.mission_service import MissionServer
from zswarm.protocol.odrive import HEARTBEAT_PERIOD
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.recording.recorder import STATES_FILE, Recorder
from zswarm.records.exits import AgentExit, WorldExit, read_exit
from zswarm.records.npylog import read_log
from zswarm.results.compute import compute_results
from zswarm.results.sources import assemble, network_facts, truth_facts
from zswarm.results.stream import poses_on_disk
from zswarm.runtime.machine import usable_cores
from zswarm.scenarios.loader import scenario_to_toml
from zswarm.scenarios.model import Scenario
from zswarm.sim_bridge.truth import read_truth

log = logging.getLogger("zswarm.launch")
BAR_FORMAT = "{l_bar}{bar}| {n:.1f}/{total:.1f} s mission [{elapsed}<{remaining}]"
ROS2_SESSION_FILE = "ros2-session.json5"  # with --ros2: a ROS 2 node's Zenoh config for this run's router


@dataclass(frozen=True)
class Crash:
    """A child that exited on its own, with its code, when, and its log's last lines."""

    name: str
    exit_code: int | None
    mission_time: float
    last_lines: list[str]


@dataclass
class Supervision:
    """What happened to the children while the mission ran."""

    world: Child
    agents: dict[int, Child]
    router: Child | None  # None: a router the launch did not start (--router)
    pending: list[Fault]
    ros2: Child | None = None  # the ROS 2 bridge (--ros2)
    crashes: list[Crash] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    end_time: float = 0.0
    cost_from: float = 2.0  # mission s: the CPU window opens here (after the start transient) ...
    cost_first: cpu.Sample | None = None
    cost_last: cpu.Sample | None = None  # ... and closes at the end, before anything is stopped
    memories: dict[str, Any] = field(default_factory=dict)

    def _pids(self) -> dict[str, int | None]:
        children = {"world": self.world, **{f"agent{r}": c for r, c in self.agents.items()}}
        for name, child in (("router", self.router), ("ros2", self.ros2)):
            if child is not None:
                children[name] = child
        pids = {name: c.proc.pid if c.proc is not None and c.running else None for name, c in children.items()}
        return {**pids, "launcher": os.getpid()}

    def measure_cost(self, now: float, last: bool = False) -> None:
        """Sample every process's CPU time when the window opens and when the run ends (memory then too)."""
        if last:
            pids = self._pids()
            self.cost_last = cpu.sample(pids)
            self.memories = {name: cpu.memory(pid) for name, pid in pids.items() if pid is not None}
        elif self.cost_first is None and now >= self.cost_from:
            self.cost_first = cpu.sample(self._pids())

    def event(self, text: str) -> None:
        self.events.append(text)
        log.info(text)

    def apply_faults(self, now: float) -> None:
        while self.pending and now >= self.pending[0].at:
            fault = self.pending.pop(0)
            child = self.agents.get(fault.robot_id)
            if child is None:
                self.event(f"t={now:.2f}: fault {fault} names a robot without an agent")
            elif fault.kind == "kill":
                child.kill9()
                self.event(f"t={now:.2f}: SIGKILL agent {fault.robot_id}")
            else:
                child.collect()
                child.start()
                self.event(f"t={now:.2f}: {'restarted' if fault.kind == 'restart' else 'started late'} agent "
                           f"{fault.robot_id}")

    def check_children(self, now: float, write: Callable[[str], None]) -> bool:
        """Report children that exited unexpectedly; False when the run cannot go on (world or router gone)."""
        for child in [self.world, *self.agents.values()]:
            if child.running or child.reported:
                continue
            code = child.collect()
            if code is not None and not child.expected_exit:
                crash = Crash(child.name, code, round(now, 3), child.last_lines())
                self.crashes.append(crash)
                write(f"{child.name} exited with code {code} at t={now:.2f} s:\n" + "".join(crash.last_lines))
        if self.world.proc is not None and self.world.proc.poll() is not None:
            return False  # without the world there is nothing left to run
        if self.router is not None and not self.router.running:
            self.crashes.append(Crash("router", self.router.collect(), round(now, 3), self.router.last_lines()))
            return False
        return True


def _supervise(sup: Supervision, clock: MissionClock, plan: LaunchPlan) -> None:
    from tqdm import tqdm

    options, duration = plan.options, plan.duration
    bar = tqdm(total=duration, unit="s", disable=not options.progress, desc=f"launch {plan.scenario.name}",
               mininterval=1.0, bar_format=BAR_FORMAT)
    shown = 0.0
    try:
        while not options.stop.is_set():
            now = clock.now()
            if now >= duration:
                break
            sup.apply_faults(now)
            sup.measure_cost(now)
            if not sup.check_children(now, tqdm.write):
                break
            if now > shown:
                bar.update(min(duration, now) - shown)
                shown = min(duration, now)
            time.sleep(0.1)
    finally:
        bar.close()
        sup.end_time = min(duration, clock.now())
        sup.measure_cost(sup.end_time, last=True)


def _prepare(plan: LaunchPlan) -> None:
    plan.out.mkdir(parents=True, exist_ok=True)
    if plan.options.ros2 is not None:  # where a ROS 2 node joins this run (docs/ros2.md)
        from zswarm.deploy.certs.make import write_ros2_session_config

        write_ros2_session_config(plan.out / ROS2_SESSION_FILE, plan.endpoint, plan.certs)
    for old in plan.logs.glob("*.log"):  # a reused results folder starts with fresh logs (a restart appends)
        old.unlink()
    write_scenario(plan.scenario_file, plan.scenario)


def launch(scenario: Scenario, options: LaunchOptions) -> dict[str, Any]:
    """Run the swarm for the mission's duration (or until ``options.stop``); returns ``summary.json``'s content."""
    plan = LaunchPlan.make(scenario, options)
    _prepare(plan)
    world = Child("world", plan.world_command(), plan.logs / "world.log")
    agents = {rid: Child(f"agent{rid}", plan.agent_command(rid), plan.logs / f"agent{rid}.log") for rid in plan.agents}
    bridge = None if options.ros2 is None else Child("ros2", plan.ros2_command(), plan.logs / "ros2.log")
    keys = plan.keys
    with ExitStack() as stack:
        router = None
        if options.router is None:
            router = stack.enter_context(RouterProcess(plan.router_command(), plan.router_host, plan.port,
                                                       plan.logs / "router.log")).child
        sup = Supervision(world, agents, router, sorted(options.faults, key=lambda f: f.at), ros2=bridge)
        session = stack.enter_context(open_session(ZenohSettings(
            mode="client", connect=(plan.endpoint,), certs=plan.certs, identity="operator" if plan.certs else None)))
        recorder = stack.enter_context(Recorder(session, keys, plan.out, loss=options.recorder_loss,
                                                robots=scenario.n_robots))
        capture = stack.enter_context(Capture(session, keys, plan.out, options.record, options.live_port,
                                              plan.can_config_for("ctl"),
                                              range(1, scenario.n_robots + 1)))
        late = {f.robot_id for f in options.faults if f.kind == "join"}
        # the world outlives the agents by two heartbeat periods: its axes report the state the agents left them in
        # (a real axis keeps reporting; a bus log of the run ends with that report, which zswarm hil checks)
        linger = 2 * HEARTBEAT_PERIOD * scenario.time_scale
        extra = [] if bridge is None else [bridge]
        stack.enter_context(ChildGroup([world, *(c for rid, c in agents.items() if rid not in late), *extra],
                                       [list(agents.values()) + extra, [world]], pause=linger))
        expected = {keys.world_alive: world, **{keys.alive(rid): c for rid, c in agents.items()}}
        missing = wait_until_ready(session, keys, expected, options.ready_timeout, options.stop)
        if missing:
            sup.event(f"the mission started without {', '.join(missing)}: not ready after "
                      f"{options.ready_timeout:g} s")
            log.warning(sup.events[-1])
        clock = MissionClock(time.time() + options.lead * scenario.time_scale, scenario.time_scale)
        mission = Mission(clock.epoch, 1, scenario_to_toml(scenario), plan.swarm)
        server = stack.enter_context(MissionServer(session, keys, mission))
        follower = stack.enter_context(RevisionFollower(session, keys, server, mission, scenario))
        _supervise(sup, clock, plan)
    if follower.revisions:  # the run's results on its newest revision (its schedule's past is the run's)
        scenario = follower.scenario
        write_scenario(plan.scenario_file, scenario)
    truth = read_truth(plan.out)  # the world's own record of the run, once every process has stopped
    facts = truth_facts(truth)
    launch_facts = {**_run_facts(plan, sup, recorder, capture, facts), "revisions": follower.revisions}
    network = network_facts(plan.out, truth, sup.end_time, launch_facts["agents"])
    with poses_on_disk(truth.rows, plan.out) as poses:
        return compute_results(plan.out, scenario, poses, sup.end_time, assemble(facts, launch_facts, network),
                               reference=options.reference)


WORLD_FACTS = ("real_time_factor", "overruns", "steps", "max_lateness", "scheduling")  # its summary's


def _logged(warnings: list[str]) -> list[str]:
    for text in warnings:
        log.warning(text)
    return warnings


def _agent_counts(own: AgentExit | None, recorder: Recorder, rid: int) -> dict[str, Any]:
    """An agent's ticks, missed ticks and drops: its own exit summary when it printed one (a killed agent did
    not), else its last diagnostics as the recorder received them."""
    if own is None:
        return {**recorder.agent_counts(rid), "source": "diagnostics"}
    return {"missed_ticks": own.missed, "ticks": own.ticks, "dropped_messages": sum(own.dropped.values()),
            "dropped": own.dropped, "states_sent": own.states_sent,
            "stalls": max(own.stall_count, len(own.stalls)), "held": own.held,
            "received": own.received, "scheduling": own.scheduling, "ages": own.ages,
            "impairment": own.impairment, "source": "exit summary"}


def _failsafe(out: Path) -> dict[int, list[list[float]]]:
    """The agents' fail-safe episodes, from the states the recorder wrote (none without its file)."""
    path = out / STATES_FILE
    return disturbances.failsafe_episodes(read_log(path)) if path.is_file() else {}


def _run_facts(plan: LaunchPlan, sup: Supervision, recorder: Recorder, capture: Capture,
               truth: dict[str, Any]) -> dict[str, Any]:
    """What the summary reports besides the truth: the world's and agents' own summaries, the children, the run.

    The world's loop stalls and watchdog trips come from its ground truth (``truth``: also there when the
    world was killed); its timing from its exit summary.
    """
    world_summary = read_exit(plan.logs / "world.log", WorldExit)
    agent_summaries = {rid: read_exit(plan.logs / f"agent{rid}.log", AgentExit) for rid in sup.agents}
    ws = world_summary
    world_truth = {"stalls": truth["world_stalls"], "watchdog_trips": truth["watchdog_trips"]}
    agents = {str(rid): {"exit_codes": c.exit_codes, **_agent_counts(agent_summaries[rid], recorder, rid)}
              for rid, c in sup.agents.items()}
    cost = cpu.report(sup.cost_first, sup.cost_last, sup.memories)
    return {
        "world": None if world_summary is None else {k: getattr(world_summary, k) for k in WORLD_FACTS},
        "disturbances": disturbances.collect(world_truth["stalls"],
                                             {rid: s.stalls for rid, s in agent_summaries.items() if s is not None}),
        "reactions": disturbances.reactions(world_truth, _failsafe(plan.out),
                                            plan.scenario.robot.watchdog_timeout),
        "agents": agents,
        "overload": _logged(overload_warnings(agents, ws.steps if ws else None, ws.overruns if ws else None,
                                              cost["total_cpu"] if cost else None, usable_cores())),
        "exit_codes": {"router": None if sup.router is None else sup.router.exit_codes,
                       **({} if sup.ros2 is None else {"ros2": sup.ros2.exit_codes}),
                       "world": sup.world.exit_codes,
                       **{f"agent{rid}": c.exit_codes for rid, c in sup.agents.items()}},
        "crashes": [vars(c) for c in sup.crashes],
        "events": sup.events,
        "interrupted": plan.options.stop.is_set(),
        "zenoh": {"router": plan.endpoint, "swarm": plan.swarm, "security": plan.security},
        "impairment": plan.options.impair,
        "can": {"interface": plan.options.can_interface, "channel": plan.can_channel_for("world")},
        "recording": capture.summary(),
        "cost": cost,
        "end_time": sup.end_time,
    }
