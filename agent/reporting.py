"""What an agent says about itself: rate-limited warnings, fail-safe and hold transitions, tick statistics
(``diag/agent/<id>`` and the periodic log line), clock-skew warnings."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import zenoh

from zswarm.agent.core import TickOutput
from zswarm.agent.holds import Hold
from zswarm.agent.impaired import DelayLine, LinkArrivals
from zswarm.agent.impairment import Impairment, Link
from zswarm.protocol.messages import FLAG_FAILSAFE, FLAG_UNREACHABLE, AgentDiagnostics, next_seq, u32
from zswarm.records.exits import AgentExit
from zswarm.runtime.health import HealthFile
from zswarm.runtime.log_limit import LogLimit, held_note
from zswarm.runtime.stats import LogHistogram

if TYPE_CHECKING:
    from zswarm.agent.process import AgentProcess

log = logging.getLogger("zswarm.agent")
# A state stamped this far ahead of the receiver's clock says the clocks disagree: one host's processes
# share a clock (microseconds apart), NTP keeps a LAN within about a millisecond, and a delay only ever
# makes an age larger. 20 ms is well above both and well below what would move a robot visibly.
CLOCK_AHEAD = 0.02  # s


class RateLimitedLog:
    """Warnings by kind, as many as :class:`~zswarm.runtime.log_limit.LogLimit` lets through (a kind writes at most
    ``LogLimit.lines_a_day()`` lines a day, however it fires), each saying how many were held back before it."""

    def __init__(self, limit: LogLimit | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.limit, self.clock = limit or LogLimit(), clock

    def warn(self, kind: str, message: str) -> None:
        held = self.limit.allow(kind, self.clock())
        if held is not None:
            log.warning("%s%s", message, held_note(held))


class Transitions:
    """Logs the agent entering and leaving fail-safe, its wheels held for a robot never heard, and its axes
    becoming unreachable and back. Each kind of change goes through a :class:`LogLimit` on the mission clock: a
    flag flapping every tick is said at most as often as it lets through, each line the state now and how many
    changes went unsaid before it; a state held back is said as soon as the limit allows."""

    def __init__(self, robot_id: int, heartbeat_timeout: float, limit: LogLimit | None = None) -> None:
        self.rid, self.timeout = robot_id, heartbeat_timeout
        self.limit = limit or LogLimit()
        self.now: dict[str, object] = {"holding": "", "failsafe": False, "unreachable": False}
        self.said = dict(self.now)
        self.said_joined_without = False
        self.held = 0  # changes unsaid before the line being said

    def _state(self, kind: str, value: object, t: float) -> bool:
        """Whether to say ``kind``'s state ``value`` now: a change is said when the limit lets it, else counted
        and its state said as soon as the limit allows; a change back to the state last said is only counted.
        ``self.held``: the changes not said before this one."""
        changed = value != self.now[kind]
        self.now[kind] = value
        if value == self.said[kind]:
            if changed:
                self.limit.count(kind, t)
            return False
        if not changed and not self.limit.ready(kind, t):
            return False
        held = self.limit.allow(kind, t)
        if held is None:
            return False
        # (said later than it came: the count held back includes this change itself)
        self.said[kind], self.held = value, held if changed else held - 1
        return True

    def pending(self) -> dict[str, object]:
        """The states changed but not yet said (the limit held them back)."""
        return {kind: value for kind, value in self.now.items() if value != self.said[kind]}

    def say_pending(self) -> None:
        """At the loop's end: the states the limit still held back, said now."""
        for kind, value in self.pending().items():
            log.info("robot %d: at the end, %s: %s (its last change not logged until now)", self.rid, kind,
                     value or False)

    def update(self, out: TickOutput, unreachable: list[int], joined_without: list[int]) -> None:
        t = out.now
        holding = out.reason if out.hold is Hold.NEVER_HEARD else ""
        if self._state("holding", holding, t):
            if holding:
                log.info("robot %d: wheels held at zero, %s%s", self.rid, holding, held_note(self.held))
            else:
                log.info("robot %d: every robot heard: driving%s", self.rid, held_note(self.held))
        if joined_without and not self.said_joined_without:
            log.warning("robot %d: driving without robots %s, never heard within the join timeout: they are "
                        "neither avoided nor in S until their first state arrives", self.rid, joined_without)
            self.said_joined_without = True
        if self._state("failsafe", out.failsafe, t):
            (log.warning if out.failsafe else log.info)(
                "robot %d: %s%s", self.rid, f"FAIL-SAFE, wheels commanded to zero: {out.reason}" if out.failsafe
                else "own pose is back: resuming the formation", held_note(self.held))
        if self._state("unreachable", bool(unreachable), t):
            (log.warning if unreachable else log.info)(
                "robot %d: %s%s", self.rid, f"UNREACHABLE: no heartbeat from axes {unreachable} for "
                f"{self.timeout} s" if unreachable else "axes answer again", held_note(self.held))


class TickStats:
    """Tick durations between reports: ``diag/agent/<id>`` every ``diag_period``, a log line every ``log_period``."""

    def __init__(self, robot_id: int, now: float, diag_period: float, log_period: float,
                 health: HealthFile | None = None) -> None:
        self.rid, self.diag_period, self.log_period, self.health = robot_id, diag_period, log_period, health
        self.next_diag, self.next_log = now + diag_period, now + log_period
        self.durations: list[float] = []
        self.ticks = 0
        self.seq = 0
        self.warned_ahead: set[int] = set()

    def tick(self, duration: float) -> None:
        self.ticks += 1
        self.durations.append(duration)

    def report(self, diag_pub: zenoh.Publisher, now: float, out: TickOutput, unreachable: list[int],
               missed: int, dropped: int) -> None:
        self.seq = next_seq(self.seq)
        flags = (FLAG_FAILSAFE if out.failsafe else 0) | (FLAG_UNREACHABLE if unreachable else 0)
        view_ages = out.view.ages if out.view else {}
        view_min = out.view.min_ages if out.view else {}
        ages = tuple((k, float(v), float(view_min.get(k, v))) for k, v in sorted(view_ages.items()))
        self._clock_warnings(ages)
        mean = sum(self.durations) / len(self.durations)
        err = out.formation_error if math.isfinite(out.formation_error) else -1.0
        diag_pub.put(AgentDiagnostics(self.rid, self.seq, now, mean, max(self.durations), u32(self.ticks), u32(missed),
                                      u32(dropped), err, flags, ages).encode())
        if self.health is not None:
            self.health.beat({"robot": self.rid, "t": now, "ticks": self.ticks, "missed": missed,
                              "failsafe": out.failsafe, "reason": out.reason, "formation_error": err})
        if now >= self.next_log:
            worst = max((a for _, a, _ in ages), default=math.nan)
            log.info("robot %d t=%.1f ticks=%d missed=%d tick=%.2f/%.2f ms oldest-neighbour=%.3f s "
                     "formation-error=%.4f m dropped=%d", self.rid, now, self.ticks, missed, 1e3 * mean,
                     1e3 * max(self.durations), worst, out.formation_error, dropped)
            self.next_log += self.log_period
        self.durations.clear()
        self.next_diag += self.diag_period

    def _clock_warnings(self, ages: tuple[tuple[int, float, float], ...]) -> None:
        """A sender seen ahead of this clock by more than CLOCK_AHEAD: its clock (or ours) is off; said once each."""
        for rid, _, lowest in ages:
            if lowest < -CLOCK_AHEAD and rid not in self.warned_ahead:
                self.warned_ahead.add(rid)
                log.warning("robot %d: robot %d's states arrive stamped up to %.3f s ahead of this clock: the two "
                            "clocks disagree (check their time sync); delays alone never make an age negative",
                            self.rid, rid, -lowest)


def age_summary(ages: dict[int, list[float]]) -> dict[str, dict[str, float]]:
    """Each sender's states as taken by the drain: how many, their mean and largest age (s) at that moment."""
    return {str(rid): {"n": int(n), "mean": total / n, "max": top} for rid, (n, total, top) in sorted(ages.items())
            if n}


def latency_summary(samples: LogHistogram) -> dict[str, float] | None:
    """p50, p99 (to the histogram's resolution, 1 %), the largest and the mean of a run's latencies (s), and how
    many: the whole run's, in constant space (:mod:`zswarm.runtime.stats`)."""
    return samples.summary()


def impairment_summary(imp: Impairment, links: dict[str, Link], line: DelayLine | None,
                       arrivals: dict[str, LinkArrivals]) -> dict[str, Any] | None:
    """What an impaired agent applied and what its links did (None: not impaired); a receiving link also counts
    its samples that came without a Zenoh timestamp (``unstamped``: taken to arrive at the drain that found them)."""
    if not imp.active:
        return None
    counts = {k: v.counts() | ({"unstamped": arrivals[k].unstamped} if k in arrivals else {})
              for k, v in links.items()}
    return {"applied": imp.describe(), "links": counts, "delay_line_errors": line.errors if line else 0}


def count_ages(ages: dict[int, list[float]], states: list, now: float) -> None:
    """Each state's age at its arrival in ``ages[robot] = [count, sum, max]`` (the exit summary's ages)."""
    for msg in states:
        age = ages.setdefault(msg.robot_id, [0, 0.0, -math.inf])
        a = now - msg.mission_time
        age[0] += 1
        age[1] += a
        if a > age[2]:
            age[2] = a


def agent_summary(agent: AgentProcess) -> AgentExit:
    """What an agent prints as its last line: its own counts, which no network can alter."""
    running = agent.gate.running
    return AgentExit(robot=agent.options.robot_id, mission=None if running is None else running.mission_seq,
                     ticks=agent.ticks, missed=agent.missed, stalls=agent.stalls, states_sent=agent.states_sent,
                     frames_sent=agent.frames_sent, received=dict(sorted(agent.received.items())),
                     dropped=dict(sorted(agent.dropped.items())),
                     can_receive_errors=getattr(agent.bus, "receive_errors", 0),
                     can_malformed=getattr(agent.bus, "dropped", 0), joined_without=agent.core.joined_without,
                     scheduling=agent.scheduling, ages=age_summary(agent.ages),
                     command_latency=latency_summary(agent.command_ages),
                     compensation=agent.core.compensation_summary(),
                     stall_count=agent.stall_count, held=dict(sorted(agent.held.items())),
                     impairment=impairment_summary(agent.options.impairment, agent.links, agent.line,
                                                    agent.receiving.arrivals))
