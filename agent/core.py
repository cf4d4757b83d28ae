"""One agent's tick, free of any network or bus: poses and states in, a command and a state out (pure).

The adapter (:mod:`zswarm.agent.process`) feeds it received messages and sends what it returns. The
law is the per-agent fused form, :func:`zswarm.agent.law.command.unicycle_command`, unchanged; the robot's own
pose fix is carried to the tick by its odometry (``predict``) or by the commands it was given
(:mod:`zswarm.robot.reckoning`).

alpha_dot: ``analytic`` (default) from what the others share -- their velocities (vx, vy) and
d|O_j|^2/dt -- with this robot's *measured* velocity, exactly the form the reference with robot limits
integrates; or ``numerical``: the agent's own successive alpha values, unwrapped across +-pi, differenced
and low-pass filtered (time constant ``alpha_filter``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from zswarm.agent.guard import RecentMax, blind_limit, govern, guard_horizon, others_in_view
from zswarm.agent.holds import LATE_POSES_FOR, Hold, SlowLinks, held_with
from zswarm.agent.law.command import UnicycleCommand, unicycle_command
from zswarm.agent.law.control import wrap
from zswarm.agent.law.potential import obstacle_gradient, obstacle_gradient_rate
from zswarm.agent.law_inputs import DesiredOffsets, NumericalAlphaDot
from zswarm.agent.neighbours import LatencyFloor, NeighbourTable, Standing, View
from zswarm.agent.own_pose import Estimate, OwnPose
from zswarm.agent.plausibility import Limits
from zswarm.agent.predictor import Predictor
from zswarm.agent.settings import MAX_STATE_AGE, PREDICT_UP_TO, AgentSettings
from zswarm.errors import ScenarioError
from zswarm.protocol.messages import FLAG_FAILSAFE, FLAG_LATE_POSES, AgentState, RobotPose, next_seq
from zswarm.robot.drive import WheelSetpoints, wheel_setpoints
from zswarm.robot.kinematics import body_pair
from zswarm.scenarios.model import Scenario

__all__ = ["MAX_STATE_AGE", "PREDICT_UP_TO", "AgentCore", "AgentSettings", "TickOutput"]
@dataclass
class TickOutput:
    now: float
    failsafe: bool
    reason: str
    setpoints: WheelSetpoints
    state: AgentState | None
    command: UnicycleCommand | None
    formation_error: float
    view: View | None
    v_sent: float | None = None  # the v the wheels were given: the law's, or less where the collision guard limited it
    hold: Hold | None = None  # why the wheels were given zero (None: the law drove them)


class AgentCore:
    def __init__(self, scenario: Scenario, robot_id: int, settings: AgentSettings) -> None:
        if not 1 <= robot_id <= scenario.n_robots:
            raise ScenarioError(f"robot id {robot_id} is not in scenario {scenario.name}'s robots "
                                f"1..{scenario.n_robots}")
        settings = settings.resolved(scenario.n_robots)
        self.id, self.settings = robot_id, settings
        self.scenario = scenario
        self.limits = Limits.of(scenario) if settings.plausibility else None
        predict = settings.compensation == "predict"
        if settings.adaptive_timeouts is None:  # (resolved() decides it)
            raise ValueError("the resolved settings leave adaptive_timeouts undecided")
        policy = replace(settings.policy, predict=settings.compensation != "none", arcs=predict,
                         adaptive=settings.adaptive_timeouts)
        guard = settings.guard_settings if settings.guard else None
        phases = tuple(settings.phase_of(i, scenario.n_robots) for i in range(1, scenario.n_robots + 1))
        self.predictor = Predictor(scenario, robot_id, settings.rate, guard, settings.obstacle_radius, phases) \
            if predict else None
        self.odometry = self.predictor.odometry if self.predictor else None
        self.model = self.predictor.model if self.predictor else None
        self.own = OwnPose(self.odometry, settings.compensation == "none", scenario.robot.motor_time_constant)
        self._late_since: float | None = None  # when this episode of late own poses began (LATE_POSES_FOR)
        self.guarded = 0  # ticks at which the guard limited the speed
        self.slowed = 0  # of them, ticks at which the age of the information limited it (guard.blind_limit)
        self._ages = RecentMax(settings.guard_settings.blind_window)  # of the information the guard's limit uses
        self._contact = 2.0 * scenario.robot.body_radius
        self._horizon = guard_horizon(settings.rate, scenario.robot.motor_time_constant)
        self._stopped_within = scenario.robot.watchdog_timeout + 3.0 * scenario.robot.motor_time_constant
        self._pose_floor = LatencyFloor()  # the own poses' latency floor (each pose's age at its first tick)
        self._pose_floor_stamp = -math.inf
        self._pose_held_until = -math.inf  # held for late own poses until then (settings.pose_resume)
        self._graph = {int(j) + 1 for j in scenario.formation.graph.neighbours(robot_id - 1)}
        # the latency floors: of the graph neighbours (_staleness, SlowLinks), of every robot with adaptive timeouts
        self.table = NeighbourTable(robot_id, scenario.n_robots, policy, self.limits, frozenset(self._graph))
        self.pose: RobotPose | None = None
        self.seq = 0
        self._alpha_dot = NumericalAlphaDot(settings.alpha_filter)
        self.graph_ids = frozenset(self._graph)  # the robots whose every state this agent needs
        self._graph_order = sorted(self._graph)
        self._slow_links = SlowLinks()  # the slow-link limit (released only below holds.RELEASE x it)
        self._eta_clock = scenario.schedule.clock(scenario.eta0, scenario.gamma)
        self._offsets = DesiredOffsets(scenario.formation, robot_id - 1).offsets
        self._join_from: float | None = None  # mission time of the first tick that could have driven
        self.joined_without: list[int] = []  # robots still never heard when the join timeout ran out
        self._joined = False

    def revise(self, scenario: Scenario) -> None:
        """Adopt a revision of the running mission (:mod:`zswarm.mission.revision`): what evaluates eta(t) takes
        the revised schedule; the table, the own pose and the floors go on (a rebuilt core would hold the robot)."""
        self.scenario = scenario
        self._eta_clock = scenario.schedule.clock(scenario.eta0, scenario.gamma)
        if self.limits is not None:
            self.limits = self.table.limits = Limits.of(scenario)
        if self.predictor is not None:
            self.predictor.model.revise(scenario)

    @property
    def phase(self) -> float:
        """Seconds into each period at which this agent ticks (:meth:`AgentSettings.phase_of`)."""
        return self.settings.phase_of(self.id, self.scenario.n_robots)

    def on_pose(self, pose: RobotPose, now: float | None = None) -> str | None:
        """Take the robot's pose if it is newer and plausible; why it was refused, or None."""
        if pose.robot_id != self.id:
            return f"a pose of robot {pose.robot_id} is not this robot's ({self.id})"
        if self.pose is not None and pose.stamp <= self.pose.stamp:
            return None  # older, or a duplicate
        if self.limits is not None:
            reason = self.limits.check_pose(pose, self.pose, now)
            if reason is not None:
                return f"own pose: {reason}"
        self.pose = pose
        return None

    def take(self, kind: str, messages: list[RobotPose] | list[AgentState], now: float) -> list[tuple[str, str]]:
        """Offer received poses (``kind`` pose) or states, newest first; what was dropped, as (counter, reason).

        A message not newer (by stamp) than the one its robot had before is a replay, or reordered on the
        way: dropped as ``old-<kind>``, even from an authorised sender. One refused by the plausibility
        checks: ``implausible-<kind>``. An older one in the same batch is superseded, not counted."""
        held = self.held_stamps(kind, messages)
        drops = []
        for msg in messages:
            stamp = msg.stamp if isinstance(msg, RobotPose) else msg.mission_time
            if stamp <= held[msg.robot_id]:
                drops.append((f"old-{kind}", f"robot {msg.robot_id}'s {kind} of t = {stamp:.3f} s: not newer than "
                                             f"the one held (t = {held[msg.robot_id]:.3f} s)"))
                continue
            # (a share is a state)
            refused = self.on_pose(msg, now) if isinstance(msg, RobotPose) else self.on_state(msg, now)
            if refused is not None:
                drops.append((f"implausible-{kind}", refused))
        return drops

    def held_stamps(self, kind: str, messages: list[RobotPose] | list[AgentState]) -> dict[int, float]:
        """The stamp of the pose (``kind`` pose) or state held for each robot of ``messages`` (-inf: none)."""
        if kind == "pose":
            held = self.pose.stamp if self.pose is not None else -math.inf
            return {m.robot_id: held for m in messages}
        entries = self.table.entries
        out: dict[int, float] = {}
        for m in messages:
            entry = entries.get(m.robot_id)
            out[m.robot_id] = entry.state.mission_time if entry is not None and entry.state is not None else -math.inf
        return out

    def on_encoder(self, node_id: int, t: float, motor_rev_s: float) -> None:
        """An axis's speed estimate (rev/s at the motor, mission time ``t``): odometry, for ``predict``."""
        if self.predictor is not None and self.predictor.encoders:
            self.predictor.odometry.on_encoder(node_id, t, motor_rev_s)

    def on_state(self, state: AgentState, now: float | None = None) -> str | None:
        """Take a neighbour's state if it is newer and plausible; why it was refused, or None."""
        return self.table.update(state, now)

    def stopped(self, now: float, hold: Hold, reason: str = "", view: View | None = None) -> TickOutput:
        """Zero wheel speed, for ``hold`` (:class:`~zswarm.agent.holds.Hold`; ``reason``: why, in words, its name by
        default); fail-safe (flagged in the state) unless the agent is only waiting; held for its own late data
        (its links too slow, its poses late), flagged so too (``hold.flag``: every agent that hears it holds)."""
        zero = wheel_setpoints(0.0, 0.0, self.scenario.robot.drive)
        failsafe = hold.failsafe
        state = None
        if self.pose is not None:
            self.seq = next_seq(self.seq)
            # where the robot is now by the agent's best estimate, whatever the fix's age: carried by the
            # odometry, or by the commands given since the fix, the last of them this hold's zero (the raw
            # fix of a robot that drove on after it is where that robot is not: zswarm.robot.reckoning)
            q_i, theta, _ = self.own.best(self.pose, now)
            eta, _ = self._eta_clock(now)
            flag = hold.flag
            if flag == FLAG_LATE_POSES and self._late_since is not None and now - self._late_since > LATE_POSES_FOR:
                flag = 0  # poses gone for good, it seems: a lost robot, no longer a reason for the swarm to hold
            flags = FLAG_FAILSAFE | flag if failsafe else 0
            state = AgentState(self.id, self.seq, now, float(q_i[0]), float(q_i[1]), wrap(theta), 0.0, 0.0, 0.0, 0.0,
                               eta=eta, flags=flags)
        self.own.commanded(now, 0.0, 0.0)
        return TickOutput(now, failsafe, reason or hold.what, zero, state, None, math.nan, view, hold=hold)

    def tick(self, now: float) -> TickOutput:
        """One control step at mission time ``now``."""
        s, g = self.scenario, self.scenario.gains
        if self.pose is None:
            return self.stopped(now, Hold.NO_POSE_YET)
        late = self._pose_late(now)
        if late is not None:
            self._late_since = now if self._late_since is None else self._late_since
            return self.stopped(now, *late)
        self._late_since = None
        q_i, theta, vel_i = self._own_motion(now)
        view = self.table.view(now)
        if self.predictor is not None:
            self.predictor.switch(self._staleness(), self._pose_floor.value)
            self.predictor.carry(now, (float(q_i[0]), float(q_i[1]), theta, *self.own.vr), view, self.table.entries)
        # (before the mission starts too: the others hold from its first tick)
        slow = self._slow_links.reason(self.table, self._graph_order, now, self.settings.max_state_age)
        if slow:
            return self.stopped(now, Hold.SLOW_LINKS, slow, view)
        if now < 0.0:
            return self.stopped(now, Hold.MISSION_NOT_STARTED, "waiting", view)
        unknown = self._never_heard(now, view)
        if unknown:
            return self.stopped(now, Hold.NEVER_HEARD,
                                f"waiting for robots {unknown}: never heard, so neither avoidable nor in S", view)
        held = held_with(self.table.holding, now)
        if held:
            return self.stopped(now, Hold.SWARM_HELD, held, view)
        eta, eta_dot = self._eta_clock(now)
        nb = [k for k, rid in enumerate(view.ids) if rid in self._graph]
        l_nb, ldot_nb = self._offsets(eta, eta_dot, tuple(view.ids[k] - 1 for k in nb))
        numeric = self._alpha_dot.value if self.settings.alpha_dot == "numerical" else None
        u_d, u_d_dot = s.u_d.pair(now)
        cmd = unicycle_command(q_i, theta, view.positions[nb], view.velocities[nb], l_nb, ldot_nb,
                               view.s_terms, view.s_rates, u_d, u_d_dot, g, own_velocity=vel_i,
                               alpha_dot=numeric, extra=self._obstacles(q_i, view))
        if not all(math.isfinite(x) for x in (cmd.v, cmd.r, cmd.s_term, cmd.s_rate)):
            return self.stopped(now, Hold.NOT_FINITE,
                                f"the law's command is not finite (v={cmd.v}, r={cmd.r}, |O|^2={cmd.s_term})", view)
        if self.settings.alpha_dot == "numerical":
            self._alpha_dot.update(now, cmd.alpha)
        v_cmd, r_cmd = self._guard(now, cmd.v, cmd.r, q_i, theta, view) if self.settings.guard else (cmd.v, cmd.r)
        setpoints = wheel_setpoints(v_cmd, r_cmd, s.robot.drive)
        self.own.commanded(now, *body_pair(setpoints.omega_right, setpoints.omega_left, s.robot.drive.geometry))
        self.seq = next_seq(self.seq)
        state = AgentState(self.id, self.seq, now, float(q_i[0]), float(q_i[1]), wrap(theta),
                           float(vel_i[0]), float(vel_i[1]), cmd.s_term, cmd.s_rate, eta=eta)
        err = math.nan
        if nb:
            diff = q_i - view.positions[nb] - l_nb
            err = math.sqrt(float((diff * diff).sum()) / len(nb))  # RMS over the graph neighbours
        return TickOutput(now, False, "", setpoints, state, cmd, err, view, v_cmd)

    def _pose_late(self, now: float) -> tuple[Hold, str] | None:
        """Why the own pose is too old to drive on (None: it is not): older than the pose timeout (counted beyond
        the link's latency floor with adaptive timeouts), or it was within the last ``pose_resume`` seconds."""
        assert self.pose is not None
        age = now - self.pose.stamp
        timeout = self.settings.pose_timeout
        if self.pose.stamp != self._pose_floor_stamp:  # (the floor: for adaptive timeouts and predict's odometry)
            self._pose_floor_stamp = self.pose.stamp
            self._pose_floor.add(now, max(age, 0.0))
        if self.settings.adaptive_timeouts:  # the timeout follows the link's measured latency floor
            timeout += self._pose_floor.value
        if age > timeout:
            self._pose_held_until = now + self.settings.pose_resume
            return Hold.POSE_TIMEOUT, f"no pose of its own for {age:.2f} s"
        if now < self._pose_held_until:  # back, but not yet on time for pose_resume: still held
            return Hold.POSE_RESUMING, (f"own poses late (beyond {timeout:.2f} s) within the last "
                                        f"{self.settings.pose_resume:g} s")
        return None

    def _staleness(self) -> float:
        """How old the graph neighbours' states are when used, on average (the largest; 0: none heard yet)."""
        entries = self.table.entries
        return max((st for rid in self._graph_order if (st := entries[rid].floor.staleness) < math.inf), default=0.0)

    def _guard(self, now: float, v: float, r: float, q_i: tuple[float, float], theta: float,
               view: View) -> tuple[float, float]:
        """The law's ``(v, r)`` through the collision guard (:mod:`zswarm.agent.guard`): both scaled by the blind
        limit (off by default: ``GuardSettings.blind``), then ``v`` governed against every robot in view and every
        lost one's last position (turning is not limited by it: a robot can always turn away). The guard is a
        safety layer, not the law: it always takes the robots where they are by then -- with ``none`` (whose law
        is fed the messages as received) it carries each other along its shared velocity over its age, and this
        robot's fix by the commands given since, as ``linear`` does for the law too (measured: with the raw own
        pose, 25 ms one way at 50 % loss, the guard limited 200-260 ticks per agent and robots still touched)."""
        x, y = float(q_i[0]), float(q_i[1])
        # predict: the model has carried the states of the robots around this one to now and governs them as if
        # fresh, so this agent's guard does too (one governor for every robot the model runs); every other
        # state's age counts
        modelled = self.predictor.modelled if self.predictor is not None else frozenset()
        ages = {rid: 0.0 if rid in modelled else age for rid, age in view.ages.items()} if modelled else view.ages
        carry = self.settings.compensation == "none"
        if carry:
            assert self.pose is not None
            q, theta, _ = self.own.carried(self.pose, now)
            x, y = float(q[0]), float(q[1])
        others = others_in_view(view.ids, view.positions.tolist(), view.velocities.tolist(), ages,
                                view.obstacles.tolist(), view.obstacle_ages, self._stopped_within, carry)
        p = self.pose
        carried = self.odometry is not None and p is not None and self.odometry.covers(p.stamp)
        own_age = 0.0 if carried or p is None else now - p.stamp  # (odometry: the wheels' own, 100 Hz, local)
        guard = self.settings.guard_settings
        limited = False
        # predict: its model carries slow links' states to the tick (their raw age is not its error), and while it
        # does not run the links are quiet (agent.predictor); the blind limit is linear's and none's
        if self.predictor is None:
            seen = max((ages[rid] for rid in view.ids if rid in self._graph), default=0.0)
            k = blind_limit(v, r, self._ages.add(now, seen + own_age), self._horizon, guard.blind)
            if k < 1.0:
                self.slowed += 1
                v, r, limited = v * k, r * k, True
        governed = govern(v, x, y, theta, others, self._contact, self._horizon, guard.margin, own_age)
        if limited or governed != v:
            self.guarded += 1
        return governed, r

    def compensation_summary(self) -> dict[str, object]:
        """What compensation and the guard did (the agent's exit summary)."""
        out: dict[str, object] = {"mode": self.settings.compensation,
                                  "adaptive_timeouts": self.settings.adaptive_timeouts}
        if self.predictor is not None:
            out["model"] = self.predictor.summary()
        if self.settings.guard:
            out["guard"] = {"limited_ticks": self.guarded, "slowed_for_age_ticks": self.slowed}
        return out

    def _never_heard(self, now: float, view: View) -> list[int]:
        """The robots to wait for before driving: never heard, within ``join_timeout`` of the first mission tick.

        A robot never heard is unknown (:mod:`zswarm.agent.neighbours`): its position cannot be avoided
        and its |O_j|^2 is missing from S, so driving then can run into it (seen: an agent started 0.5 s
        after t = 0, and a neighbour drove into its standing robot at t = 0.2 s). After the timeout the
        agent drives without them (``joined_without``), as it must when a robot's agent is gone for good."""
        if self._joined:
            return []
        if self._join_from is None:
            self._join_from = now
        unknown = [rid for rid, st in view.standing.items() if st is Standing.UNKNOWN]
        if unknown and now - self._join_from >= self.settings.join_timeout:
            self.joined_without, unknown = unknown, []
        self._joined = not unknown  # a robot once heard is never unknown again
        return unknown

    def _own_motion(self, now: float) -> Estimate:
        """This robot's position, heading and velocity carried from its last pose to ``now`` (:mod:`own_pose`)."""
        assert self.pose is not None
        return self.own.for_law(self.pose, now)

    def commanded_zero(self, now: float) -> None:
        """The adapter could not send the tick's command and gave the wheels zero instead."""
        self.own.commanded(now, 0.0, 0.0)

    def _obstacles(self, q_i: tuple[float, float],
                   view: View) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]] | None:
        """The lost neighbours' last positions as obstacles: (gradient, its rate as a function of our velocity)."""
        if not len(view.obstacles):
            return None
        g, radius = self.scenario.gains, self.settings.obstacle_radius
        rel = q_i - view.obstacles
        grad = obstacle_gradient(rel, g.delta, g.k, radius).sum(axis=0)
        return grad, lambda v: obstacle_gradient_rate(rel, np.broadcast_to(v, rel.shape), g.delta, g.k,
                                                      radius).sum(axis=0)
