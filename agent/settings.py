"""An agent's settings: one typed, validated object, with ``auto`` and the measured defaults decided per
swarm (:meth:`AgentSettings.resolved`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from zswarm.agent.guard import GuardSettings
from zswarm.agent.modes import (
    ALPHA_DOT_MODES,
    COMPENSATIONS,
    MAX_STATE_AGE,
    POSE_RESUME,
    PREDICT_UP_TO,
    TICK_PHASES,
    TICK_TRIGGERS,
)
from zswarm.agent.neighbours import NeighbourPolicy
from zswarm.errors import ZswarmError


class SettingsError(ZswarmError, ValueError):
    """An agent setting is out of its range; ``field`` names it (the ``zswarm agent`` option of the same name)."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"agent setting {field} {reason}")
        self.field, self.reason = field, reason


@dataclass(frozen=True)
class AgentSettings:
    rate: float = 50.0  # Hz
    pose_timeout: float = 0.2  # s without an own pose -> fail-safe
    # s the own poses must be on time again before a robot held for their timeout drives: on a saturated machine
    # poses come late in bursts, and a robot that stopped and started with each (1-3 ticks held, every second or
    # so) moved as no neighbour's prediction expected (measured: ring-32, 2,300 such episodes, diverged, robots
    # collided); held through the bursts it stands still, an obstacle the others avoid
    pose_resume: float = POSE_RESUME
    policy: NeighbourPolicy = field(default_factory=NeighbourPolicy)
    alpha_dot: str = "analytic"
    alpha_filter: float = 0.04  # s, numerical alpha_dot low-pass
    obstacle_radius: float = 1.0  # m, a lost neighbour's last position's reach (and predict's model's: agent.predictor)
    plausibility: bool = True  # refuse poses and states a robot cannot have (zswarm.agent.plausibility)
    join_timeout: float = 5.0  # s the agent holds, from its first mission tick, for robots it has never heard
    # Hz at which every agent hears this one's state for the global S (graph neighbours: every tick); 0: every
    # state to every agent, N(N-1) deliveries per tick through the router
    share_rate: float = 10.0
    tick_phase: str = "aligned"  # when in the period this agent ticks (zswarm.agent.modes)
    # s after the mission instants k / rate at which the (aligned) ticks fall: the world publishes the poses of
    # those very instants (100 Hz), so a tick a little after them has the pose of its own instant in hand
    tick_offset: float = 0.003
    compensation: str = "auto"  # how stale messages are carried to the tick (zswarm.agent.modes)
    # pose timeout and neighbour horizon counted beyond each link's smallest age seen (its latency floor), so a
    # slow link is not taken for a dead one; None: on with ``predict`` (whose model carries the states that
    # far), off otherwise (``linear`` and ``none`` are held still by ``max_state_age`` long before)
    adaptive_timeouts: bool | None = None
    tick_trigger: str = "clock"  # what starts a tick (zswarm.agent.modes)
    # s: a graph neighbour whose states are, on average over the last 2 s, older than this when used
    # (LatencyFloor.staleness) holds the robot still (fail-safe, SLOW_LINKS); 0: never; None: the compensation's
    # own limit (MAX_STATE_AGE, measured)
    max_state_age: float | None = None
    guard: bool = True  # the collision guard's speed governor (zswarm.agent.guard)
    guard_settings: GuardSettings = field(default_factory=GuardSettings)

    def __post_init__(self) -> None:
        finite_at_least = ((self.pose_resume, "pose_resume", 0.0), (self.join_timeout, "join_timeout", 0.0))
        for value, name, low in finite_at_least:
            if not (math.isfinite(value) and value >= low):
                raise SettingsError(name, f"must be a finite number >= {low:g} s, got {value!r}")
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise SettingsError("rate", f"must be a positive number of Hz, got {self.rate!r}")
        if not (math.isfinite(self.pose_timeout) and self.pose_timeout > 0.0):
            raise SettingsError("pose_timeout", f"must be a positive number of seconds, got {self.pose_timeout!r}")
        if not 0.0 <= self.share_rate <= self.rate:
            raise SettingsError("share_rate", f"must be in [0, rate = {self.rate:g}] Hz, got {self.share_rate!r}")
        if not 0.0 <= self.tick_offset < 1.0 / self.rate:
            raise SettingsError("tick_offset", f"must be in [0, 1/rate = {1.0 / self.rate:g}) s, got "
                                               f"{self.tick_offset!r}")
        for choice, name, allowed in ((self.alpha_dot, "alpha_dot", ALPHA_DOT_MODES),
                                      (self.tick_trigger, "tick_trigger", TICK_TRIGGERS),
                                      (self.compensation, "compensation", COMPENSATIONS),
                                      (self.tick_phase, "tick_phase", TICK_PHASES)):
            if choice not in allowed:
                raise SettingsError(name, f"must be one of {', '.join(allowed)}, got {choice!r}")
        if self.max_state_age is not None and not (self.max_state_age >= 0.0 and math.isfinite(self.max_state_age)):
            raise SettingsError("max_state_age", f"must be a finite number >= 0 s, got {self.max_state_age!r}")
        stale, horizon = self.policy.stale_after, self.policy.horizon
        if not (math.isfinite(horizon) and horizon > 0.0):
            raise SettingsError("horizon", f"must be a positive number of seconds, got {horizon!r}")
        if not (math.isfinite(stale) and 0.0 < stale <= horizon):
            raise SettingsError("stale_after", f"must be in (0, horizon = {horizon:g}] s, got {stale!r}")

    def resolved(self, n_robots: int) -> AgentSettings:
        """The settings with ``auto`` and the None defaults decided for a swarm of ``n_robots``: ``predict`` up
        to ``PREDICT_UP_TO`` robots, ``linear`` beyond; adaptive
        timeouts on with ``predict``; the slow-link hold at the compensation's measured limit."""
        comp = self.compensation
        if comp == "auto":
            comp = "predict" if n_robots <= PREDICT_UP_TO else "linear"
        predict = comp == "predict"
        return replace(self, compensation=comp,
                       adaptive_timeouts=predict if self.adaptive_timeouts is None else self.adaptive_timeouts,
                       max_state_age=MAX_STATE_AGE[comp] if self.max_state_age is None else self.max_state_age)

    def phase_of(self, robot_id: int, n_robots: int) -> float:
        """Seconds into each period at which robot ``robot_id`` of ``n_robots`` ticks: its ticks are due at
        mission times k / rate + phase, ``tick_offset`` after the instants of the world's poses. ``spread``:
        robot i (i - 1) / N of the period later still, so agents sharing a machine's cores wake one after
        another instead of all at once (every agent of a swarm runs the same settings: the swarm model of
        ``predict`` steps the others at their phases by this same rule)."""
        period = 1.0 / self.rate
        if self.tick_phase == "aligned":
            return self.tick_offset
        return (self.tick_offset + (robot_id - 1) % n_robots / n_robots * period) % period

    @property
    def share_every(self) -> int:
        """Ticks between states shared with every agent (1: all of them)."""
        return max(1, round(self.rate / self.share_rate)) if self.share_rate else 1
