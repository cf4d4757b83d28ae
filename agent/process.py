"""``zswarm agent``: one robot's decentralised agent as its own OS process (adapter: zenoh, python-can).

Poses in (its own robot's pose key), the others' shared states in, the mission in; the per-agent
unicycle law at a fixed rate on drift-free absolute deadlines of the mission clock; its state out
every tick; its two axes driven with ODrive CAN Simple frames. Malformed traffic is counted, logged
at most once a second per key kind, and dropped. SIGINT/SIGTERM: wheels to zero, axes IDLE, session
closed, exit 0.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Iterable
from contextlib import ExitStack
from functools import partial

import can
import zenoh

from zswarm.agent.axes import AxisMonitor, enable_frames, heartbeat_filters
from zswarm.agent.command_report import CommandReport
from zswarm.agent.core import AgentCore, TickOutput
from zswarm.agent.holds import Hold
from zswarm.agent.impaired import DelayLine, ImpairedPublisher, Publisher
from zswarm.agent.impairment import LINKS, Link
from zswarm.agent.options import AgentOptions
from zswarm.agent.pose_trigger import PoseTrigger
from zswarm.agent.receive_queues import Queues, ReceiveQueues
from zswarm.agent.reporting import (
    RateLimitedLog,
    TickStats,
    Transitions,
    agent_summary,
    count_ages,
)
from zswarm.errors import ProtocolError
from zswarm.mission.clock import AwaitedClock, MissionClock
from zswarm.mission.gate import MissionGate
from zswarm.protocol.canbus import CanConfig, open_bus, recv_frame, send_frame, to_message
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import AgentState, Mission, RobotPose
from zswarm.protocol.mission_service import wait_for_mission
from zswarm.protocol.odrive import EncoderEstimates, Frame, SetAxisState, SetInputVel
from zswarm.protocol.odrive_enums import AxisState
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.records.exits import AgentExit
from zswarm.records.tick_log import TickLog
from zswarm.robot.drive import DriveConfig
from zswarm.runtime.health import health_file
from zswarm.runtime.pacer import mission_pacer
from zswarm.runtime.priority import request_realtime
from zswarm.runtime.stats import LogHistogram
from zswarm.scenarios.model import Scenario

log = logging.getLogger("zswarm.agent")
LATE = " (taken after that instant: this robot ran the old eta_f until now, its states refused meanwhile)"
CAN_POLL = 0.1  # s between reads of the axes' heartbeats (10 Hz per axis; the heartbeat timeout is 0.5 s)


class AgentProcess:
    def __init__(self, scenario: Scenario, options: AgentOptions, can_config: CanConfig,
                 zenoh_settings: ZenohSettings) -> None:
        self.options, self.can_config, self.zenoh_settings = options, can_config, zenoh_settings
        self.keys = KeySpace(options.swarm)
        self.core = AgentCore(scenario, options.robot_id, options.settings)
        self.lock = threading.Lock()
        self._mission_lock = threading.Lock()  # one mission adoption at a time
        self.dropped = Counter[str]()
        self.gate = MissionGate(options.swarm, options.robot_id)
        self._alive: dict[int, bool] = {}  # liveliness seen so far, replayed into a rebuilt core
        self.limited = RateLimitedLog()
        self.bus: can.BusABC | None = None
        self.frames_sent = 0
        self.states_sent = 0
        self.ticks = self.missed = 0
        self.received = Counter[str]()  # samples taken from each receive queue
        self.held = Counter[str]()  # ticks whose wheels were held at zero, by Hold (agent.holds) name
        self.stalls: list[list[float]] = []  # [mission time, lateness] of the first loop stalls over 0.1 s
        self.stall_count = 0  # all of them
        self.last_output: TickOutput | None = None
        self.scheduling = "normal scheduling (the loop never ran)"
        self.clock = AwaitedClock(None if options.start_epoch is None  # (else: the mission's, once adopted)
                                  else MissionClock(options.start_epoch, scenario.time_scale))
        self.links = {name: Link(options.impairment, options.robot_id, name) for name in LINKS}
        self.receiving = ReceiveQueues(options.robot_id, self.keys, options.impairment, self.links, self.clock,
                                       options.settings.share_rate)
        self.line: DelayLine | None = None  # delayed puts and CAN frames, when impaired
        self.ages: dict[int, list[float]] = {}  # per sender: [states taken, sum of their ages, largest age]
        self.command_ages = LogHistogram()  # s from the sample time of the pose a command used to its send
        self.commands: CommandReport | None = None  # each tick's command, while someone listens

    @property
    def start_epoch(self) -> float | None:
        """Unix time of mission t = 0; None until the mission is known."""
        return None if self.clock.known is None else self.clock.known.epoch

    def summary(self) -> AgentExit:
        """What the agent prints as its last line (:func:`zswarm.records.exits.exit_line`): its own counts."""
        return agent_summary(self)

    # --- callbacks (zenoh threads) ------------------------------------------------------------

    def _drop(self, kind: str, err: Exception | str) -> None:
        self.dropped[kind] += 1
        self.limited.warn(kind, f"dropped a {kind} message ({self.dropped[kind]} so far): {err}")

    def _drain_all(self, now: float) -> None:
        """Every receive queue, before the tick: each impaired link given what it received first, once."""
        self.receiving.pump()
        for kind, cls, queues in self.receiving.queues:
            self._drain(queues, kind, cls, now)

    def _drain(self, queues: Queues, kind: str, cls: type[RobotPose] | type[AgentState],
               now: float) -> int:
        """Everything receive queues of one kind hold, on the loop's thread, before the tick: decoded strictly
        (:meth:`ReceiveQueues.collect <zswarm.agent.receive_queues.ReceiveQueues.collect>`; malformed: counted as
        ``kind``), then offered to the core newest first (refused as implausible: counted as
        ``implausible-<kind>``), one lock for the lot. A message not newer than the one its robot had before this
        drain is a replay (or reordered on the way): counted as ``old-<kind>``. The core keeps only a newer stamp,
        so once a robot's newest plausible message is kept its older ones are superseded unchecked (a pose queue
        holds two poses a tick: one check, not two). How many samples the queues held."""
        n, taken = self.receiving.collect(queues, kind, cls, self.core.graph_ids, self._drop)
        if not taken:
            self.received[kind] += n
            return n
        if kind != "pose":
            count_ages(self.ages, taken, now)  # the ages the law sees: what an impaired or loaded link delivers
        with self.lock:
            drops = self.core.take(kind, taken, now)
        for counter, reason in drops:
            self._drop(counter, reason)
        self.received[kind] += n
        return n

    def _on_alive(self, sample: zenoh.Sample) -> None:
        try:
            rid = self.keys.robot_id_of(str(sample.key_expr), "alive")
        except ProtocolError as err:
            self._drop("alive", err)
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        with self.lock:
            self._alive[rid] = alive
            self.core.table.set_alive(rid, alive)
        if not alive:
            log.info("robot %d's agent left (liveliness token gone): now avoided as an obstacle", rid)

    def _on_mission(self, sample: zenoh.Sample) -> None:
        try:
            mission = Mission.decode(sample.payload.to_bytes())
        except ProtocolError as err:
            self._drop("mission", err)
            return
        self._adopt(mission)

    def _adopt(self, mission: Mission) -> None:
        """Offer a mission to the gate; an accepted one rebuilds the core (graph, table, drive) from its scenario, a
        revision of the running one revises it in place."""
        if self.options.start_epoch is not None:
            self._drop("mission", ProtocolError(f"mission {mission.mission_seq} ignored: this agent runs its "
                                                "file's scenario from --start-epoch"))
            return
        with self._mission_lock:  # the subscriber's thread and the first get may bring the same mission at once
            verdict = self.gate.offer(mission)
            if verdict.refused is not None:
                self._drop("mission", ProtocolError(verdict.refused))
                return
            if verdict.scenario is None:
                return  # the running mission again
            if verdict.revised_at is not None:  # (zswarm.mission.revision: the core goes on, its eta_f revised)
                with self.lock:
                    self.core.revise(verdict.scenario)
                late = self.clock.known is not None and self.clock.known.now() > verdict.revised_at
                (log.warning if late else log.info)("mission %d revises the running one: eta_f from t = %.3f s on%s",
                                                    mission.mission_seq, verdict.revised_at, LATE if late else "")
                return
            core = AgentCore(verdict.scenario, self.options.robot_id, self.options.settings)
            with self.lock:
                for rid, alive in self._alive.items():
                    core.table.set_alive(rid, alive)
                core.seq = self.core.seq  # the state sequence goes on (neighbours refuse a repeated one)
                self.core = core
                self.clock.start(MissionClock(mission.start_epoch, verdict.scenario.time_scale))
        log.info("mission %d (%s, %d robots) starts at epoch %.3f", mission.mission_seq, verdict.scenario.name,
                 verdict.scenario.n_robots, mission.start_epoch)

    # --- main loop -------------------------------------------------------------------------------

    def _send(self, bus: can.BusABC, frames: Iterable[Frame]) -> bool:
        """Send frames; False if one could not be (counted and logged: a bus error or a frame out of range)."""
        ok = True
        for f in frames:
            try:
                line, delay = self.line, self.options.impairment.can_delay
                now = self.clock() if line is not None and delay else None
                if line is None or now is None:
                    send_frame(bus, f)
                else:  # a slow adapter: the frame reaches the bus can_delay later (errors: the line's count)
                    line.call_at(now + delay, partial(bus.send, to_message(f)))
                self.frames_sent += 1
            except (can.CanError, ProtocolError) as err:
                ok = False
                self.dropped["can-send"] += 1
                self.limited.warn("can-send", f"CAN send failed ({self.dropped['can-send']} so far): {err}")
        return ok

    def _command(self, bus: can.BusABC, drive: DriveConfig, out: TickOutput, tick_log: TickLog | None,
                 clock: MissionClock) -> None:
        """The tick's wheel speeds to both axes (zero if one cannot be sent), and the loop's latency: from the
        sample time of the pose the command was computed from to its send; the tick in the tick log, if asked."""
        if tick_log is not None:
            c, nan = out.command, float("nan")
            tick_log.write(out.now, nan if c is None else c.v, nan if c is None else c.r,
                           nan if out.v_sent is None else out.v_sent, out.setpoints.right_rev_s,
                           out.setpoints.left_rev_s, out.failsafe)
        sp = out.setpoints
        if not self._send(bus, [SetInputVel(drive.right.node_id, sp.right_rev_s),
                                SetInputVel(drive.left.node_id, sp.left_rev_s)]):
            self._send(bus, [SetInputVel(a.node_id, 0.0) for a in (drive.right, drive.left)])
            self.core.commanded_zero(out.now)  # (what its own pose is carried by)
        elif out.command is not None and self.core.pose is not None:
            self.command_ages.add(clock.now() - self.core.pose.stamp)
        if self.commands is not None:
            self.commands.report(out)

    def _pass_encoders(self, bus: can.BusABC, drive: DriveConfig, passed: bool | None) -> bool:
        """The bus's filters: the axes' heartbeats, and their encoder estimates while predict's odometry runs and
        only then (:mod:`zswarm.agent.predictor`); whether they pass now (``passed`` None: no filters set yet)."""
        wanted = self.core.predictor is not None and self.core.predictor.encoders
        if wanted != passed:
            bus.set_filters(heartbeat_filters(drive, encoders=wanted))
        return wanted

    def _drain_can(self, bus: can.BusABC, monitor: AxisMonitor, now: float, clock: MissionClock) -> None:
        """Take what the axes sent: their heartbeats (state, errors), decoded strictly here, and while predict's
        odometry runs their encoder estimates (:meth:`_pass_encoders`); otherwise those, which the law does not use
        (it has the robot's pose), are filtered out in the kernel (SocketCAN's filters; zswarm_udp's BPF socket
        filter) -- 200 of the 220 frames a second."""
        for _ in range(256):
            try:
                got = recv_frame(bus)
            except ProtocolError as err:
                self.received["can"] += 1
                self._drop("can", err)
                continue
            if got is None:
                return
            self.received["can"] += 1
            frame, stamp = got
            if isinstance(frame, EncoderEstimates):  # (passed only while predict's odometry runs)
                with self.lock:
                    self.core.on_encoder(frame.node_id, clock.at(stamp), frame.velocity)
                continue
            monitor.on_frame(frame, now)

    def run(self) -> int:
        opts, keys = self.options, self.keys
        rid = opts.robot_id
        with ExitStack() as stack:
            bus = self.bus = open_bus(self.can_config, rid)
            stack.callback(bus.shutdown)
            session = stack.enter_context(open_session(self.zenoh_settings))
            token = session.liveliness().declare_token(keys.alive(rid))
            stack.callback(token.undeclare)
            self.receiving.subscribe_poses(session, trigger=self.options.settings.tick_trigger == "pose")
            self._subscribe_states(session)
            session.declare_subscriber(keys.mission, self._on_mission)
            session.liveliness().declare_subscriber(keys.wildcard("alive"), self._on_alive, history=True)
            state_pub = session.declare_publisher(keys.state(rid), express=False)
            share_pub = session.declare_publisher(keys.share(rid), express=False)
            imp = self.options.impairment
            line = self.line = DelayLine(self.clock) if imp.active else None
            if line is not None:
                stack.callback(line.close)  # (before the session closes: what it still holds goes out)
            pubs: tuple[Publisher, Publisher] = (state_pub, share_pub)
            if line is not None and imp.on("out"):  # (a link is on only when the impairment is active)
                pubs = (ImpairedPublisher(state_pub, self.links["out"], line),
                        ImpairedPublisher(share_pub, self.links["out"], line))
            diag_pub = session.declare_publisher(keys.agent_diag(rid))
            self.commands = CommandReport(session, keys.key("command", rid), rid)
            stack.callback(self.commands.close)
            clock = self.clock.known or self._wait_for_mission(session)
            if clock is None:
                return 0  # stopped while waiting
            drive = self.core.scenario.robot.drive  # the mission's robot, not the file's
            tick_log = stack.enter_context(TickLog(opts.tick_log, rid)) if opts.tick_log else None
            try:
                self._loop(session, bus, pubs, diag_pub, drive, clock, tick_log)
            finally:
                # wheels first: zero velocity, then IDLE, on every exit path
                self._send(bus, [SetInputVel(a.node_id, 0.0) for a in (drive.right, drive.left)])
                self._send(bus, [SetAxisState(a.node_id, AxisState.IDLE) for a in (drive.right, drive.left)])
                log.info("robot %d: wheels stopped, axes IDLE, closing", rid)
        return 0

    def _tick(self, now: float) -> TickOutput:
        """The core's tick; an unexpected error in it is a fail-safe episode (wheels to zero), not an exit."""
        with self.lock:
            try:
                out = self.core.tick(now)
            except Exception as err:  # a defect must stop the robot, not kill the process with wheels turning
                self.dropped["tick-error"] += 1
                self.limited.warn("tick-error", f"tick failed ({self.dropped['tick-error']} so far), "
                                                f"wheels to zero: {type(err).__name__}: {err}")
                out = self.core.stopped(now, Hold.TICK_FAILED, f"the tick failed: {type(err).__name__}: {err}")
        if out.hold is not None:
            self.held[out.hold.name.lower()] += 1
        self.last_output = out
        return out

    def _wait_for_mission(self, session: zenoh.Session) -> MissionClock | None:
        """Until a mission is adopted (its clock) or the agent is stopped (None)."""
        log.info("robot %d: waiting for the mission on %s", self.options.robot_id, self.keys.mission)
        def take(mission: Mission) -> bool:
            self._adopt(mission)
            return self.start_epoch is not None  # (the subscriber may have adopted one meanwhile)

        wait_for_mission(session, self.keys, self.options.stop, take,
                         on_error=lambda err: self._drop("mission", ProtocolError(err)))
        return self.clock.known

    def _subscribe_states(self, session: zenoh.Session) -> None:
        """The receive queues of the states the running mission's graph needs (made again when it changes)."""
        self.receiving.follow(session, self.core.graph_ids, self.core.scenario.n_robots)

    def _loop(self, session: zenoh.Session, bus: can.BusABC, pubs: tuple[Publisher, Publisher],
              diag_pub: zenoh.Publisher, drive: DriveConfig, clock: MissionClock,
              tick_log: TickLog | None = None) -> None:
        opts = self.options
        # this thread alone: Zenoh's threads, started with the session, stay at normal priority and batch
        self.scheduling = request_realtime(opts.realtime)
        log.info("robot %d: control loop scheduling: %s", opts.robot_id, self.scheduling)
        now = clock.now()
        monitor = AxisMonitor(drive, now, opts.heartbeat_timeout)
        encoders = self._pass_encoders(bus, drive, None)  # the mission's axes' heartbeats (encoders: _pass_encoders)
        self._send(bus, [f for a in (drive.right, drive.left) for f in enable_frames(a.node_id, clear=True)])
        period = 1.0 / opts.settings.rate
        trigger = self.receiving.poses if isinstance(self.receiving.poses, PoseTrigger) else None
        wait = opts.settings.tick_offset if trigger else 0.0  # on a pose trigger: wake at the grid, wait for it
        phase = self.core.phase - wait
        pacer = mission_pacer(period, clock.time_scale, grid=(phase, clock.now))  # due at k * period + phase
        loop_start = now
        stats = TickStats(opts.robot_id, now, opts.diag_period, opts.log_period, health_file(opts.health_file))
        watch = Transitions(opts.robot_id, opts.heartbeat_timeout)
        state_pub, share_pub = pubs
        share_every, shared = opts.settings.share_every if opts.settings.share_rate else 0, 0
        next_can = now
        while not opts.stop.is_set():
            if trigger is not None:  # the pose of this grid instant, or tick_offset at most
                instant = round((clock.now() - phase) / period) * period + phase
                trigger.wait_after(clock.unix(instant), clock.wall(wait))
            work_start = time.perf_counter()
            self._subscribe_states(session)  # (a new mission may bring another graph)
            now = clock.now()
            if opts.duration is not None and now >= opts.duration:
                break
            if now >= next_can:
                self._drain_can(bus, monitor, now, clock)
                next_can = now + (0.0 if encoders else CAN_POLL)  # odometry: every tick
            self._drain_all(now)
            out = self._tick(now)
            self._command(bus, drive, out, tick_log, clock)
            encoders = self._pass_encoders(bus, drive, encoders)
            if not out.failsafe:
                self._send(bus, monitor.actions(now))
            for event in monitor.events:
                log.warning("robot %d: %s", opts.robot_id, event)
            monitor.events.clear()
            unreachable = monitor.unreachable(now)
            if out.state is not None:
                payload = out.state.encode()
                state_pub.put(payload)
                self.states_sent += 1
                if share_every and shared % share_every == 0:
                    share_pub.put(payload)
                shared += 1
            watch.update(out, unreachable, self.core.joined_without)
            stats.tick(time.perf_counter() - work_start)
            if now >= stats.next_diag:
                stats.report(diag_pub, now, out, unreachable, pacer.overruns, sum(self.dropped.values()))
            pacer.wait()
        watch.say_pending()
        self.missed, self.ticks, self.stall_count = pacer.overruns, stats.ticks, pacer.stall_count
        self.stalls = [[loop_start + since, late] for since, late in pacer.stalls]

