"""In-process sampled-time closed loop: N :class:`AgentCore` ticking at their rate on a wheel-limited plant.

No network and no bus: every agent gets exact poses at ``pose_rate`` and the others' states after
``state_delay`` (0 by default), exactly as the adapters would deliver them; each agent ticks at its
phase in the period (``tick_phase``, rounded to the 1 ms plant step), as the processes do. It is the networked
system minus the network, for measuring what sampling and the alpha_dot choice cost against the
continuous reference with robot limits (and the base for delay/dropout experiments).

The plant: each robot's wheels follow the saturated command through the motor lag (exact first-order
step), and its pose follows (14) exactly over 1 ms sub-steps.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.protocol.messages import AgentState, RobotPose, next_seq
from zswarm.robot.drive import DriveConfig
from zswarm.robot.kinematics import arc_displacement, wheels_to_body
from zswarm.robot.motor import MotorLag
from zswarm.scenarios.model import Scenario

PLANT_DT = 0.001


@dataclass
class SampledRun:
    t: np.ndarray  # (T,) every 0.01 s
    q: np.ndarray  # (T, N, 2)
    theta: np.ndarray  # (T, N)
    eta: np.ndarray  # (T, m)
    saturated: np.ndarray  # (T, N)


Pending = deque[tuple[float, AgentState, frozenset[int] | None]]  # (due, state, only to these robots)


def _deliver(pending: Pending, cores: list[AgentCore], t: float, loss: float, rng: np.random.Generator) -> None:
    """States due by ``t``; one not shared with every agent reaches only the sender's graph neighbours,
    and each receiver loses it with probability ``loss``."""
    while pending and pending[0][0] <= t + 1e-12:
        _, st, to = pending.popleft()
        for core in cores:
            if (to is None or core.id in to) and core.id != st.robot_id and not (loss and rng.random() < loss):
                core.on_state(st)


def _sense(cores: list[AgentCore], pose: np.ndarray, omega: np.ndarray, drive: DriveConfig, seq: int, t: float,
           poses: list[deque[tuple[float, RobotPose]]], pose_delays: Sequence[float]) -> None:
    """Every robot's pose of instant ``t`` onto its localisation link (``pose_delays[i]`` late), and its axes'
    encoder estimates straight to its agent (the robot's local bus has no such delay)."""
    v, r = wheels_to_body(omega, drive.geometry)
    for i, core in enumerate(cores):
        x, y, theta = pose[i]
        poses[i].append((t + pose_delays[i], RobotPose(i + 1, seq, t, x, y, theta, float(v[i]), float(r[i]))))
        core.on_encoder(drive.right.node_id, t, drive.right.to_motor(float(omega[i, 0])))
        core.on_encoder(drive.left.node_id, t, drive.left.to_motor(float(omega[i, 1])))


class _Gaps:
    """Each robot's pose gaps: one starts with probability ``rate`` x 10 ms every 10 ms, and lasts ``length``."""

    def __init__(self, n: int, rate: float, length: float) -> None:
        self.rate, self.length = rate, length
        self.until = [-math.inf] * n
        self._drawn = -math.inf

    def at(self, t: float, rng: np.random.Generator) -> list[float]:
        if t >= 0.0 and t >= self._drawn + 0.01 - 1e-9:
            self._drawn = t
            for i, until in enumerate(self.until):
                if t >= until and rng.random() < self.rate * 0.01:
                    self.until[i] = t + self.length
        return self.until


def _localise(cores: list[AgentCore], poses: list[deque[tuple[float, RobotPose]]], t: float,
              gaps: list[float] | None) -> None:
    """The poses due by ``t`` to their agents, but those of a robot within its gap (``gaps``: until when)."""
    for link in poses:  # (one per robot: each in the order sent, whatever the others' delays)
        while link and link[0][0] <= t + 1e-12:
            fix = link.popleft()[1]
            if gaps is None or t >= gaps[fix.robot_id - 1]:
                cores[fix.robot_id - 1].on_pose(fix)


def _revised(revisions: deque[tuple[float, Scenario]], cores: list[AgentCore], t: float, now: Scenario) -> Scenario:
    """The mission's revisions received by ``t``, taken by every agent (:meth:`AgentCore.revise`); the newest."""
    while revisions and revisions[0][0] <= t + 1e-12:
        now = revisions.popleft()[1]
        for core in cores:
            core.revise(now)
    return now


def _per_robot(pose_delay: float | Sequence[float], n: int) -> list[float]:
    """``pose_delay`` as each robot's own (one for all, or one per robot), each a finite number >= 0 s. (Each is
    constant, so each link delivers in the order sent: a per-link FIFO, no jitter.)"""
    values = np.atleast_1d(np.asarray(pose_delay, dtype=np.float64))
    delays = [float(values[0])] * n if np.ndim(pose_delay) == 0 else [float(d) for d in values.ravel()]
    if len(delays) != n:
        raise ValueError(f"pose_delay: {len(delays)} delays given for {n} robots")
    for i, d in enumerate(delays, 1):
        if not (math.isfinite(d) and d >= 0.0):
            raise ValueError(f"pose_delay of robot {i}: must be a finite number >= 0 s, got {d!r}")
    return delays


def simulate_sampled(scenario: Scenario, settings: AgentSettings, duration: float | None = None,
                     state_delay: float = 0.0, pose_rate: float = 100.0, pose_delay: float | Sequence[float] = 0.0,
                     state_loss: float = 0.0, pose_gaps: float = 0.0, pose_gap: float = 0.3,
                     seed: int = 1, revisions: Sequence[tuple[float, Scenario]] = ()) -> SampledRun:
    """``state_delay``/``pose_delay``: the states' and poses' transport delay (s; ``pose_delay`` one for every
    robot, or each robot's own: on a saturated machine some agents get their poses later than others);
    ``state_loss``: the share of states lost on the way to each receiver (independently, seeded by ``seed``);
    ``pose_gaps``: how often (per robot and second, seeded) its poses stop for ``pose_gap`` s, as on a machine that
    cannot carry the swarm; ``revisions``: (mission time received, revised scenario: zswarm.mission.revision),
    each taken by every agent."""
    n = scenario.n_robots
    duration = scenario.duration if duration is None else duration
    cores = [AgentCore(scenario, i + 1, settings) for i in range(n)]
    pose = np.column_stack([scenario.initial_positions, scenario.initial_headings]).astype(float)
    omega, cmd, sat = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n, dtype=bool)  # (omega: the wheels' rad/s)
    robot = scenario.robot
    motor = MotorLag(robot.motor_time_constant)  # the shared wheel model: zswarm.robot.motor
    tick_every = round(1.0 / (settings.rate * PLANT_DT))
    offsets = [round(core.phase / PLANT_DT) for core in cores]  # each agent's tick phase, to the plant step
    pose_every = round(1.0 / (pose_rate * PLANT_DT))
    sample_every = 10
    pending: Pending = deque()
    rng, gaps, pose_delays = np.random.default_rng(seed), _Gaps(n, pose_gaps, pose_gap), _per_robot(pose_delay, n)
    poses: list[deque[tuple[float, RobotPose]]] = [deque() for _ in range(n)]  # (due, pose) per localisation link
    ts, qs, ths, etas, sats = [], [], [], [], []
    steps, seq, revised, mission = round(duration / PLANT_DT), 1, deque(sorted(revisions, key=lambda r: r[0])), scenario
    # before t = 0 the agents tick holding their wheels (waiting for the mission), long enough for every
    # one to hear every other one over the delays -- as a launch's agents do before its mission starts
    pre = 2.0 / settings.rate + 2.0 * state_delay + max(pose_delays)
    lcm = math.lcm(tick_every, pose_every)
    k0 = -lcm * math.ceil(pre / PLANT_DT / lcm)
    for k in range(k0, steps + 1):
        t = k * PLANT_DT
        if k % pose_every == 0:
            seq = next_seq(seq)
            _sense(cores, pose, omega, robot.drive, seq, t, poses, pose_delays)
        _localise(cores, poses, t, gaps.at(t, rng) if pose_gaps else None)
        mission = _revised(revised, cores, t, mission)
        _deliver(pending, cores, t, state_loss, rng)
        for i, core in enumerate(cores):
            j, due = divmod(k - offsets[i], tick_every)  # this agent's tick j is at k = offset + j * tick_every
            if due == 0:
                shared = j % settings.share_every == 0  # this tick's states reach every agent
                out = core.tick(t)
                cmd[i] = (out.setpoints.omega_right, out.setpoints.omega_left)
                sat[i] = out.setpoints.saturated
                if out.state is not None:
                    pending.append((t + state_delay, out.state, None if shared else core.graph_ids))
        if k >= 0 and k % sample_every == 0:
            ts.append(t)
            qs.append(pose[:, :2].copy())
            ths.append(pose[:, 2].copy())
            etas.append(mission.schedule.eta_at(mission.eta0, mission.gamma, t)[0])
            sats.append(sat.copy())
        omega = motor.step(omega, cmd, PLANT_DT)
        v, r = wheels_to_body(omega, robot.geometry)
        for i in range(n):
            dx, dy = arc_displacement(pose[i, 2], float(v[i]), float(r[i]), PLANT_DT)
            pose[i] += (dx, dy, float(r[i]) * PLANT_DT)
    return SampledRun(np.array(ts), np.array(qs), np.array(ths), np.array(etas), np.array(sats))
