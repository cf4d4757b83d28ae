"""What a launch will run, decided before anything starts: options, faults, addresses and commands.

:class:`LaunchPlan` turns a scenario and :class:`LaunchOptions` into the router's endpoint, the swarm
name, each robot's CAN channel and every child's command line -- on loopback, or in the network
namespaces of ``--netns`` (:mod:`.netns`). Pure: nothing is started here.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

from zswarm.deploy.launch.netns import ROUTER_PORT, Topology
from zswarm.deploy.launch.processes import free_port, zswarm_command
from zswarm.errors import ZswarmError
from zswarm.protocol.access import robot_identity
from zswarm.protocol.canbus import CanConfig
from zswarm.protocol.keys import KeySpace
from zswarm.ros2.options import Ros2Options
from zswarm.runtime.priority import AGENT_REALTIME, WORLD_REALTIME
from zswarm.scenarios.model import Scenario

FAULT_KINDS = ("kill", "restart", "join")


@dataclass(frozen=True)
class Fault:
    """A fault injected at mission time ``at``: SIGKILL an agent (``kill``), restart it (``restart``), or start
    it only then (``join``: a late joiner, not started with the others)."""

    kind: str  # "kill" | "restart" | "join"
    robot_id: int
    at: float  # mission time

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ZswarmError(f"fault kind {self.kind!r}: expected one of {', '.join(FAULT_KINDS)}")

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
    netns: str | None = None  # run each process in its own namespace of this prefix (deploy/launch/netns.py)
    router_port: int | None = None  # the embedded router's port on 127.0.0.1 (None: a free one)
    router: str | None = None  # a running router's endpoint (tcp/ or tls/HOST:PORT): none is started
    can_interface: str = "zswarm_udp"  # every process's CAN (zswarm.protocol.canbus): loopback multicast by default
    can_channel: str | None = None  # its channel template ({id}: the robot); None: the interface's default
    recorder_loss: float = 0.0  # share of what the recorder receives that it drops (seeded): an impaired view
    impair: list[str] = field(default_factory=list)  # the agents' link impairment specs (zswarm.agent.impairment)
    ros2: Ros2Options | None = None  # the swarm as a ROS 2 node: a ``zswarm ros2`` child (None: none)
    # mutual TLS and the router's access control (default); True: plain TCP, anyone on loopback may put anything
    insecure: bool = False
    certs: Path | None = None  # a zswarm certs directory to use (default: made in the cache, zswarm.deploy.certs.make)
    # SCHED_FIFO priorities when permitted (zswarm.runtime.priority); 0: normal scheduling
    world_realtime: int = WORLD_REALTIME  # the world process
    agent_realtime: int = AGENT_REALTIME  # each agent's loop thread
    stop: threading.Event = field(default_factory=threading.Event)


def check_router(options: LaunchOptions) -> tuple[str, int]:
    """``--router``'s host and port; its protocol must match the certificates (tls/ with --certs, tcp/ insecure)."""
    text = options.router or ""
    proto, _, address = text.partition("/")
    host, _, port = address.rpartition(":")
    if proto not in ("tcp", "tls") or not host or not port.isdigit():
        raise ZswarmError(f"--router {text!r}: expected tcp/HOST:PORT or tls/HOST:PORT")
    if proto == "tls" and options.certs is None:
        raise ZswarmError(f"--router {text}: a tls/ router needs --certs DIR, its swarm's certificates")
    if proto == "tls" and options.swarm is None:
        raise ZswarmError(f"--router {text}: name the --swarm its access control was made for")
    if proto == "tcp" and not options.insecure:
        raise ZswarmError(f"--router {text}: a tcp/ router is plain TCP without access control; say --insecure")
    return host, int(port)


@dataclass(frozen=True)
class LaunchPlan:
    scenario: Scenario
    options: LaunchOptions
    duration: float
    agents: tuple[int, ...]
    router_host: str
    port: int
    swarm: str
    netns: Topology | None  # the namespaces of --netns, or None on loopback
    certs: Path | None = None  # the certificates every process uses (None: insecure)

    @classmethod
    def make(cls, scenario: Scenario, options: LaunchOptions) -> LaunchPlan:
        duration = scenario.duration if options.duration is None else options.duration
        agents = tuple(options.agents or range(1, scenario.n_robots + 1))
        for a in agents:
            if not 1 <= a <= scenario.n_robots:
                raise ZswarmError(f"--agents names robot {a}, the scenario has 1..{scenario.n_robots}")
        topo = None
        if options.router is not None:
            host, port = check_router(options)
        elif options.netns:
            topo = Topology(options.netns, scenario.n_robots)
            port, host = ROUTER_PORT, topo.address("router")
        else:
            port, host = options.router_port or free_port(), "127.0.0.1"
        certs = None
        if options.router is not None:
            certs = options.certs
        elif not options.insecure:
            from zswarm.deploy.certs.make import launch_certs

            names = [host] if topo is not None else []
            certs = launch_certs(scenario.n_robots, names, options.certs) if options.certs is None else options.certs
        return cls(scenario, options, duration, agents, host, port, options.swarm or f"run{port}", topo, certs)

    @property
    def security(self) -> str:
        """What protects the run's Zenoh traffic (the summary says it)."""
        if self.certs is None:
            return "insecure: plain TCP, no access control (--insecure)"
        return f"mutual TLS, access control per identity (certificates {self.certs})"

    @property
    def out(self) -> Path:
        return self.options.out

    @property
    def logs(self) -> Path:
        return self.out / "logs"

    @property
    def scenario_file(self) -> Path:
        return self.out / "scenario.toml"

    @property
    def endpoint(self) -> str:
        if self.options.router is not None:
            return self.options.router
        return f"{'tcp' if self.certs is None else 'tls'}/{self.router_host}:{self.port}"

    def zenoh_args(self, identity: str) -> list[str]:
        """A child's certificate flags (none when insecure)."""
        return [] if self.certs is None else ["--zenoh-certs", str(self.certs), "--zenoh-identity", identity]

    @property
    def keys(self) -> KeySpace:
        return KeySpace(self.swarm)

    @property
    def can_channel(self) -> str:
        """Each robot's bus: one loopback multicast group per robot id, the port derived from the router's."""
        return f"239.74.163.{{id}}:{20000 + self.port % 20000}"

    def can_channel_for(self, role: str) -> str | None:
        """A process's channel template: the launch's loopback groups (``@ADDR`` in namespaces), or the one given."""
        if self.options.can_interface != "zswarm_udp" or self.options.can_channel is not None:
            return self.options.can_channel
        return self.can_channel + ("" if self.netns is None else f"@{self.netns.address(role)}")

    def can_config_for(self, role: str) -> CanConfig:
        return CanConfig(self.options.can_interface, self.can_channel_for(role))

    def place(self, role: str, command: list[str]) -> list[str]:
        return command if self.netns is None else self.netns.wrap(role, command)

    def _client_args(self, role: str, identity: str) -> list[str]:
        return ["--swarm", self.swarm, "--zenoh-mode", "client", "--zenoh-connect", self.endpoint,
                *self.zenoh_args(identity), "--can-interface", self.options.can_interface,
                *(() if (channel := self.can_channel_for(role)) is None else ("--can-channel", channel))]

    def router_command(self) -> list[str]:
        ros = [] if self.options.ros2 is None else ["--ros-domain", str(self.options.ros2.domain)]
        access = [] if self.certs is None else ["--swarm", self.swarm, "--robots", str(self.scenario.n_robots), *ros]
        return self.place("router", zswarm_command("router", "--listen", self.endpoint, *self.zenoh_args("router"),
                                                   *access))

    def world_command(self) -> list[str]:
        return self.place("world", zswarm_command(
            "sim", str(self.scenario_file), "--mission", "--duration", f"{self.duration + 1.0}", "--out", str(self.out),
            "--realtime", str(self.options.world_realtime),
            *self._client_args("world", "world"), *(["--view"] if self.options.view else [])))

    def agent_command(self, robot_id: int) -> list[str]:
        role = f"agent{robot_id}"
        return self.place(role, zswarm_command("agent", "--id", str(robot_id), str(self.scenario_file),
                                               "--realtime", str(self.options.agent_realtime),
                                               *(x for spec in self.options.impair for x in ("--impair", spec)),
                                               *self._client_args(role, robot_identity(robot_id)),
                                               *self.options.agent_args))

    def ros2_command(self) -> list[str]:
        """The ROS 2 bridge (``--ros2``), as identity ``ros2-bridge``, where the launcher runs (``ctl`` with
        ``--netns``)."""
        assert self.options.ros2 is not None
        return zswarm_command("ros2", "--swarm", self.swarm, "--robots", str(self.scenario.n_robots),
                              *self.options.ros2.cli_args(), "--zenoh-mode", "client", "--zenoh-connect",
                              self.endpoint, *self.zenoh_args("ros2-bridge"))
