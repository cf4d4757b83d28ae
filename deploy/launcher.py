"""``zswarm launch``: the embedded router, the world and one OS process per agent, as one run.

Order: a Python-hosted Zenoh router on 127.0.0.1 (no zenohd), the launcher's own client session
(recorder), the world and the agents, which all wait for the mission; once each has declared its
liveliness token (however long a loaded machine takes to start them), the mission goes out (put +
queryable) with its t = 0 ``lead`` seconds ahead. CAN stays on this machine (``zswarm_udp``:
loopback-only multicast, one group per robot). Children are supervised: one that exits unexpectedly
is reported with its exit code and last log lines. At the end, and on Ctrl-C, agents stop first (they
zero their wheels), then the world, then the router. Faults for experiments: ``--kill-agent ID@T``
(SIGKILL) and ``--restart-agent ID@T``.
"""

from __future__ import annotations

import logging
import signal
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh
from tqdm import tqdm

from zswarm.deploy import disturbances
from zswarm.deploy.processes import Child, free_port, stop_in_order, zswarm_command
from zswarm.deploy.recorder import Recorder
from zswarm.deploy.results import compute_results, read_world_summary
from zswarm.errors import ZswarmError
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission
from zswarm.protocol.mission_service import MissionServer
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.reference.outputs import write_scenario
from zswarm.scenarios.loader import scenario_to_toml
from zswarm.scenarios.model import Scenario

log = logging.getLogger("zswarm.launch")
BAR_FORMAT = "{l_bar}{bar}| {n:.1f}/{total:.1f} s mission [{elapsed}<{remaining}]"


@dataclass(frozen=True)
class Fault:
    kind: str  # "kill" | "restart"
    robot_id: int
    at: float  # mission time

    @classmethod
    def parse(cls, kind: str, text: str) -> Fault:
        try:
            rid, _, at = text.partition("@")
            return cls(kind, int(rid), float(at))
        except ValueError:
            raise ZswarmError(f"--{kind}-agent {text!r}: expected ID@SECONDS, e.g. 2@10") from None


@dataclass
class LaunchOptions:
    out: Path
    duration: float | None = None
    agents: list[int] | None = None  # robot ids that get an agent (default: all)
    swarm: str | None = None
    lead: float = 2.0  # s from the mission's publication (every process ready) to its t = 0
    ready_timeout: float = 60.0  # s to wait for the world's and every agent's liveliness token
    agent_args: list[str] = field(default_factory=list)
    faults: list[Fault] = field(default_factory=list)
    progress: bool = True
    reference: bool = True
    record: bool = False  # MCAP of everything on Zenoh + candump log of every robot's bus
    view: bool = False  # the world's live window
    live_port: int | None = None  # the Foxglove live WebSocket on 127.0.0.1 (0: any free port)
    netns: str | None = None  # run each process in its own namespace of this prefix (deploy/netns.py)
    stop: threading.Event = field(default_factory=threading.Event)


def _wait_for_port(port: int, timeout: float, host: str = "127.0.0.1") -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex((host, port)) == 0:
                return True
        time.sleep(0.05)
    return False


def wait_until_ready(session: zenoh.Session, keys: KeySpace, world: Child, agents: dict[int, Child],
                     timeout: float, stop: threading.Event) -> list[str]:
    """Wait until the world and every agent that is still running have declared their liveliness tokens.

    Returns the names of those that were not ready in time (empty: all ready). A child that has already
    exited is not waited for; the supervisor reports it as a crash.
    """
    expected = {keys.world_alive: world, **{keys.alive(rid): child for rid, child in agents.items()}}
    deadline = time.monotonic() + timeout
    while True:
        present = {str(r.ok.key_expr) for r in session.liveliness().get(f"{keys.prefix}/**", timeout=1.0)
                   if r.ok is not None}
        missing = [child.name for key, child in expected.items() if key not in present and child.running]
        if not missing or stop.is_set() or time.monotonic() > deadline:
            return missing
        stop.wait(0.1)


def launch(scenario: Scenario, options: LaunchOptions) -> dict[str, Any]:
    out = options.out
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    for old in logs.glob("*.log"):  # a reused results folder starts with fresh logs (a restart appends)
        old.unlink()
    duration = scenario.duration if options.duration is None else options.duration
    agents = options.agents or list(range(1, scenario.n_robots + 1))
    for a in agents:
        if not 1 <= a <= scenario.n_robots:
            raise ZswarmError(f"--agents names robot {a}, the scenario has 1..{scenario.n_robots}")
    topo = None
    if options.netns:
        from zswarm.deploy.netns import ROUTER_PORT, Topology

        topo = Topology(options.netns, scenario.n_robots)
        port, router_host = ROUTER_PORT, topo.address("router")
    else:
        port, router_host = free_port(), "127.0.0.1"
    endpoint = f"tcp/{router_host}:{port}"
    swarm = options.swarm or f"run{port}"
    keys = KeySpace(swarm)
    can_channel = f"239.74.163.{{id}}:{20000 + port % 20000}"

    def place(role: str, command: list[str]) -> list[str]:
        return command if topo is None else topo.wrap(role, command)

    def can_for(role: str) -> list[str]:
        suffix = "" if topo is None else f"@{topo.address(role)}"
        return ["--can-interface", "zswarm_udp", "--can-channel", can_channel + suffix]
    scenario_file = out / "scenario.toml"
    write_scenario(scenario_file, scenario)
    client = ["--zenoh-mode", "client", "--zenoh-connect", endpoint]

    router = Child("router", place("router", zswarm_command("router", "--listen", endpoint)), logs / "router.log")
    router.start()
    if not _wait_for_port(port, 20, router_host):
        router.signal(signal.SIGKILL)
        raise ZswarmError(f"the embedded Zenoh router did not listen on {endpoint}: {''.join(router.last_lines())}")
    crashes: list[dict[str, Any]] = []
    events: list[str] = []
    world: Child | None = None
    agent_children: dict[int, Child] = {}
    recorder: Recorder | None = None
    mcap_rec = can_rec = None
    recording: dict[str, Any] = {}
    end_time = 0.0
    try:
        with open_session(ZenohSettings(mode="client", connect=(endpoint,))) as session:
            recorder = Recorder(session, keys, out)
            world = Child("world", place("world", zswarm_command(
                "sim", str(scenario_file), "--mission", "--duration", f"{duration + 1.0}",
                "--swarm", swarm, *client, *can_for("world"), *(["--view"] if options.view else []))),
                logs / "world.log")
            world.start()
            for rid in agents:
                agent_children[rid] = Child(f"agent{rid}", place(f"agent{rid}", zswarm_command(
                    "agent", "--id", str(rid), str(scenario_file), "--swarm", swarm, *client, *can_for(f"agent{rid}"),
                    *options.agent_args)), logs / f"agent{rid}.log")
                agent_children[rid].start()
            missing = wait_until_ready(session, keys, world, agent_children, options.ready_timeout, options.stop)
            if missing:
                events.append(f"the mission started without {', '.join(missing)}: not ready after "
                              f"{options.ready_timeout:g} s")
                log.warning(events[-1])
            epoch = time.time() + options.lead
            if options.record or options.live_port is not None:
                from zswarm.deploy.recording import FoxgloveBridge

                mcap_rec = FoxgloveBridge(session, keys, epoch, live_port=options.live_port,
                                          mcap=out / "recording.mcap" if options.record else None)
                if mcap_rec.live_port is not None:
                    print(f"Foxglove live view: open ws://127.0.0.1:{mcap_rec.live_port} in the Foxglove app",
                          flush=True)
            if options.record:
                from zswarm.deploy.recording import CanRecording
                from zswarm.protocol.canbus import CanConfig

                ctl = "" if topo is None else f"@{topo.address('ctl')}"
                can_rec = CanRecording(out / "can.log", CanConfig("zswarm_udp", can_channel + ctl),
                                       list(range(1, scenario.n_robots + 1)))
            server = MissionServer(session, keys, Mission(epoch, 1, scenario_to_toml(scenario)))
            pending = sorted(options.faults, key=lambda f: f.at)
            bar = tqdm(total=duration, unit="s", disable=not options.progress, desc=f"launch {scenario.name}",
                       mininterval=1.0, bar_format=BAR_FORMAT)
            shown = 0.0
            try:
                while not options.stop.is_set():
                    now = time.time() - epoch
                    if now >= duration:
                        break
                    while pending and now >= pending[0].at:
                        fault = pending.pop(0)
                        child = agent_children.get(fault.robot_id)
                        if child is None:
                            events.append(f"t={now:.2f}: fault {fault} names a robot without an agent")
                        elif fault.kind == "kill":
                            child.kill9()
                            events.append(f"t={now:.2f}: SIGKILL agent {fault.robot_id}")
                        else:
                            child.collect()
                            child.start()
                            events.append(f"t={now:.2f}: restarted agent {fault.robot_id}")
                        log.info(events[-1])
                    for child in [world, *agent_children.values()]:
                        if child.running or child.reported:
                            continue
                        code = child.collect()
                        if code is not None and not child.expected_exit:
                            crash = {"name": child.name, "exit_code": code, "mission_time": round(now, 3),
                                     "last_lines": child.last_lines()}
                            crashes.append(crash)
                            tqdm.write(f"{child.name} exited with code {code} at t={now:.2f} s:\n"
                                       + "".join(crash["last_lines"]))
                    if world.proc is not None and world.proc.poll() is not None:
                        break  # without the world there is nothing left to run
                    if not router.running:
                        crashes.append({"name": "router", "exit_code": router.collect(),
                                        "mission_time": round(now, 3), "last_lines": router.last_lines()})
                        break
                    if now > shown:
                        bar.update(min(duration, now) - shown)
                        shown = min(duration, now)
                    time.sleep(0.1)
            finally:
                bar.close()
                end_time = min(duration, time.time() - epoch)
                stop_in_order([list(agent_children.values()), [world]])
                server.close()
                recorder.close()
                if mcap_rec is not None:
                    mcap_rec.close()
                    if options.record:
                        recording = {"mcap": "recording.mcap", "messages": dict(sorted(mcap_rec.counts.items())),
                                     "dropped": mcap_rec.dropped}
                if can_rec is not None:
                    can_rec.close()
                    recording["can_log"] = "can.log"
                    recording["can_frames"] = can_rec.count
    finally:
        for child in [*agent_children.values(), *([world] if world else [])]:
            if child.running:
                child.kill9()
        stop_in_order([[router]])
    world_summary = read_world_summary(logs / "world.log") if world else None
    extra = {
        "contacts": world_summary["contacts"] if world_summary else None,
        "wall_touches": world_summary.get("wall_touches") if world_summary else None,
        "world": {k: world_summary.get(k) for k in ("real_time_factor", "overruns", "steps", "max_lateness")}
        if world_summary else None,
        "disturbances": disturbances.collect(world_summary, recorder.failsafe if recorder else {},
                                             scenario.robot.watchdog_timeout),
        "agents": {
            str(rid): {
                "exit_codes": c.exit_codes,
                "missed_ticks": recorder.agent_diag[rid].missed if recorder and rid in recorder.agent_diag else None,
                "ticks": recorder.agent_diag[rid].ticks if recorder and rid in recorder.agent_diag else None,
                "dropped_messages": recorder.agent_diag[rid].dropped if recorder and rid in recorder.agent_diag
                else None,
            } for rid, c in agent_children.items()
        },
        "exit_codes": {"router": router.exit_codes, "world": world.exit_codes if world else None,
                       **{f"agent{rid}": c.exit_codes for rid, c in agent_children.items()}},
        "crashes": crashes,
        "events": events,
        "interrupted": options.stop.is_set(),
        "zenoh": {"router": endpoint, "swarm": swarm, "dropped_by_recorder": recorder.dropped if recorder else 0},
        "can": {"interface": "zswarm_udp", "channel": can_channel},
        "recording": recording,
        "end_time": end_time,
    }
    poses = recorder.poses if recorder else {}
    return compute_results(out, scenario, poses, end_time, extra, reference=options.reference)


def describe_launch(summary: dict[str, Any], out: Path) -> str:
    comp = summary.get("comparison", {})
    settle = summary["settle_time"]
    first = summary.get("settle_time_undisturbed")
    ref_settle = comp.get("settle_time", {}).get("reference")
    contacts = summary.get("contacts")
    missed = {k: v["missed_ticks"] for k, v in summary.get("agents", {}).items()}
    lines = [
        f"{summary['scenario']}: {summary['n_robots']} robots, {len(summary.get('agents', {}))} agent processes, "
        f"{summary['duration']:.1f} s of mission",
        f"  formation error {summary['final_formation_error']:.2e} m at the end; settled below "
        f"{summary['settle_threshold']:g} m at {'never' if settle is None else f'{settle:.2f} s'}"
        + (f", first at {first:.2f} s (then disturbed)" if first is not None and first != settle else "")
        + (f" (limited reference: {ref_settle:.2f} s)" if ref_settle is not None else ""),
        f"  minimum distance {summary['min_distance']:.3f} m; contacts: "
        f"{'unknown (no world summary)' if contacts is None else len(contacts)}; missed ticks per agent: {missed}",
    ]
    if summary.get("disturbances"):
        lines.append(f"  {disturbances.describe(summary['disturbances'])}")
    if summary.get("recovered_from"):
        lines.append(f"  recovered from {summary['recovered_from']} (the run did not end cleanly)")
    if summary.get("crashes"):
        lines.append(f"  crashes: {[(c['name'], c['exit_code']) for c in summary['crashes']]}")
    lines.append(f"  results in {out}/ (summary.json, trajectory.csv, *.png, logs/)")
    return "\n".join(lines)
