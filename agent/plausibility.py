"""What a robot can physically do, as checks on what reaches the law (pure).

A decoder accepts any well-formed message with finite numbers; these checks refuse the values a robot
cannot have, before they reach the law. They sit where the context is: the agent's own pose and the
neighbours' states are checked by :class:`~zswarm.agent.core.AgentCore` and the neighbour table (they
know the scenario's robot and the mission clock); missions by :mod:`zswarm.mission.gate`.

Each check, and why a real robot always passes it:

- stamped at most ``max_ahead`` (50 ms) ahead of this clock: a message cannot arrive before it was
  made, clocks of one host agree to microseconds and NTP on a LAN keeps hosts within about 1 ms;
- a newer stamp comes with a sequence number that went on: senders count up (wrapping at 2**32), or with
  one that fell back by more than ``RESTART_DROP`` (25): a restarted sender counts from 1 again;
- speed (and turn rate) at most the wheel limit's, times 1.1: both wheels are scaled to the limit together;
- position within ``max_speed * t + 1 m`` of its scenario start: it was placed there (to 1 m) and never
  moved faster;
- position within ``max_speed * dt + margin`` of its last accepted one (the margin, 0.25 m, covers contacts
  and the 10 ms pose grid); heading within ``max_turn_rate * dt + 0.5 rad`` likewise;
- eta equal to the mission's eta(t) to 1e-6: every agent evaluates the same exact eta(t) on the same clock;
- ``|O_i|^2`` not negative. It is not checked for continuity: it jumps whenever its sender learns of,
  loses or regains a neighbour, which a receiver cannot see (measured: 0 -> 36 m^2 in one tick at the
  start of paper-unicycle's sampled run). A mutated copy of an old state cannot bring a wrong one in
  anyway: only a newer stamp replaces the held state.

A refused message is counted and logged by the caller, never used; an agent whose own poses are all
refused ends up without a pose and goes fail-safe, as with none at all.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zswarm.agent.law.control import wrap
from zswarm.protocol.messages import AgentState, RobotPose, seq_after, seq_restarted
from zswarm.scenarios.model import Scenario


@dataclass(frozen=True)
class Limits:
    max_speed: float  # m/s at the wheel limit
    max_turn_rate: float  # rad/s at the wheel limit
    start: list[tuple[float, float]]  # initial positions, robot 1 first
    eta_at: Callable[[float], tuple[float, ...]]  # the mission's eta(t)
    max_ahead: float = 0.05  # s
    speed_factor: float = 1.1
    position_margin: float = 0.25  # m, between accepted messages
    start_margin: float = 1.0  # m, how far from its scenario start a robot may have been placed
    heading_margin: float = 0.5  # rad
    eta_tolerance: float = 1e-6

    @classmethod
    def of(cls, scenario: Scenario) -> Limits:
        robot = scenario.robot
        rim = robot.wheel_speed_limit * robot.wheel_radius
        clock = scenario.schedule.clock(scenario.eta0, scenario.gamma)
        start = [(float(x), float(y)) for x, y in np.asarray(scenario.initial_positions, dtype=float)]
        return cls(max_speed=rim, max_turn_rate=rim / robot.half_axle, start=start, eta_at=clock.eta)

    def _timing(self, stamp: float, seq: int, prev_seq: int | None, now: float | None) -> str | None:
        if now is not None and stamp - now > self.max_ahead:
            return f"stamped {stamp - now:.3f} s ahead of this clock (more than {self.max_ahead} s)"
        if prev_seq is not None and not seq_after(seq, prev_seq) and not seq_restarted(seq, prev_seq):
            return f"sequence number {seq} does not follow {prev_seq} (nor starts again)"
        return None

    def _place(self, robot_id: int, x: float, y: float, t: float) -> str | None:
        q0 = self.start[robot_id - 1]
        reach = self.max_speed * self.speed_factor * max(t, 0.0) + self.start_margin
        dist = math.hypot(x - q0[0], y - q0[1])
        if dist > reach:
            return f"position ({x:.3g}, {y:.3g}) is {dist:.3g} m from its start, beyond the {reach:.3g} m it can reach"
        return None

    def _step(self, x: float, y: float, t: float, px: float, py: float, pt: float) -> str | None:
        jump = math.hypot(x - px, y - py)
        allowed = self.max_speed * self.speed_factor * abs(t - pt) + self.position_margin
        if jump > allowed:
            return f"position jumped {jump:.3g} m in {t - pt:.3f} s (at most {allowed:.3g} m)"
        return None

    def _speed(self, speed: float) -> str | None:
        if abs(speed) > self.max_speed * self.speed_factor:
            return f"speed {speed:.3g} m/s is beyond the wheel limit's {self.max_speed:.3g} m/s"
        return None

    def check_pose(self, pose: RobotPose, prev: RobotPose | None, now: float | None) -> str | None:
        """Why a robot's pose is impossible after ``prev`` (the last accepted), or None."""
        reason = (self._timing(pose.stamp, pose.seq, None if prev is None else prev.seq, now)
                  or self._speed(pose.v) or self._place(pose.robot_id, pose.x, pose.y, pose.stamp))
        if reason is None and abs(pose.r) > self.max_turn_rate * self.speed_factor:
            reason = f"turn rate {pose.r:.3g} rad/s is beyond the wheel limit's {self.max_turn_rate:.3g} rad/s"
        if reason is None and prev is not None:
            dt = abs(pose.stamp - prev.stamp)
            reason = self._step(pose.x, pose.y, pose.stamp, prev.x, prev.y, prev.stamp)
            turn = abs(wrap(pose.theta - prev.theta))
            if reason is None and turn > self.max_turn_rate * self.speed_factor * dt + self.heading_margin:
                reason = f"heading turned {turn:.3g} rad in {dt:.3f} s"
        return reason

    def check_state(self, state: AgentState, prev: AgentState | None, now: float | None) -> str | None:
        """Why a neighbour's shared state is impossible after ``prev`` (its last accepted), or None."""
        if self._plausible_state(state, prev, now):
            return None  # (every message an agent receives passes here: the reasons only for one that fails)
        return self.state_reason(state, prev, now)

    def state_reason(self, state: AgentState, prev: AgentState | None, now: float | None) -> str | None:
        """The checks of :meth:`check_state` one by one: the first that fails, named (None: none fails)."""
        t = state.mission_time
        reason = (self._timing(t, state.seq, None if prev is None else prev.seq, now)
                  or self._speed(math.hypot(state.vx, state.vy)) or self._place(state.robot_id, state.x, state.y, t))
        if reason is None:
            reason = self._eta(state)
        if reason is None and state.s_term < 0:
            reason = f"|O|^2 = {state.s_term:.3g} is negative"
        if reason is None and prev is not None:
            reason = self._step(state.x, state.y, t, prev.x, prev.y, prev.mission_time)
        return reason

    def _plausible_state(self, state: AgentState, prev: AgentState | None, now: float | None) -> bool:
        """Every check of :meth:`check_state` in one pass of plain comparisons: True when all pass (then
        :meth:`check_state` needs no reason); False sends it through the checks one by one, which name the
        failed one. The same conditions, in the same arithmetic."""
        t, x, y = state.mission_time, state.x, state.y
        if now is not None and t - now > self.max_ahead:
            return False
        if prev is not None:
            seq, before = state.seq, prev.seq
            if not seq_after(seq, before) and not seq_restarted(seq, before):
                return False
        reach = self.max_speed * self.speed_factor
        if abs(math.hypot(state.vx, state.vy)) > reach or state.s_term < 0:
            return False
        q0 = self.start[state.robot_id - 1]
        if math.hypot(x - q0[0], y - q0[1]) > reach * max(t, 0.0) + self.start_margin:
            return False
        if prev is not None and math.hypot(x - prev.x, y - prev.y) > \
                reach * abs(t - prev.mission_time) + self.position_margin:
            return False
        if t < 0:
            return True
        expected, got, tol = self.eta_at(t), state.eta, self.eta_tolerance
        if len(got) != len(expected):
            return False
        return all(abs(a - b) <= tol * (1 + abs(b)) for a, b in zip(got, expected))  # noqa: B905 (equal lengths)

    def _eta(self, state: AgentState) -> str | None:
        if state.mission_time < 0:
            return None  # waiting agents share the schedule's start
        expected = self.eta_at(state.mission_time)
        got, tol = state.eta, self.eta_tolerance
        if len(got) != len(expected) or not all([abs(a - b) <= tol * (1 + abs(b)) for a, b in zip(got, expected)]):  # noqa: B905
            return f"eta {tuple(got)} is not the mission's eta(t = {state.mission_time:.3f}) = {tuple(expected)}"
        return None
