"""Why a tick gives the wheels zero: one name per reason (pure), never read back from the text of a message.

A hold is a *fail-safe* (flagged FAILSAFE in the agent's state: the others avoid the robot as a lost one, or hold
with it, below) unless the agent is only waiting: for the mission's start, or for robots it has never heard. A hold
for the agent's own late data -- its links too slow, its own poses late -- holds the swarm as one: its state says so
(SLOW_LINKS, LATE_POSES) and every agent that hears it holds with it (``SWARM_HELD``, which says neither, so the
swarm drives again once the data is on time). Measured in the sampled loop, ring-16 with every robot's poses
stopping for 0.3 s now and then (what a saturated machine does to them, 1 in 50 s per robot): where only the robots
without poses held, the rest drove on, the shape grew from 0.23 to 0.30 m; at 1 in 5 s it came apart (2.5 m), robots
0.23 m apart (0.10 m, touching, before an agent carried its pose fix by its commands); held as one, neither, and the
shape kept converging. An agent says LATE_POSES for at most ``core.LATE_POSES_FOR`` of one episode: poses gone for
good make it a lost robot, which the others drive around. Each tick that holds says which hold it is
(:attr:`zswarm.agent.core.TickOutput.hold`) and why in words (``reason``), for the logs.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable

from zswarm.protocol.messages import FLAG_LATE_POSES, FLAG_SLOW_LINKS, HOLDS_SWARM

# s: a robot heard holding for its own late data (SLOW_LINKS, LATE_POSES) within this holds every agent that hears
# it (longer than the shares' gap over the slowest link any compensation drives on; an agent gone quiet while so
# held is then lost, an obstacle, and holds nobody)
SLOW_HEARD_WITHIN = 1.0
# s: an agent held for its late poses says so (LATE_POSES, the swarm holds) for at most this long in one episode,
# then only FAILSAFE: a robot whose poses do not come back (its tracker gone) is a lost robot, an obstacle the
# others drive around, not a reason to hold the swarm for good (a saturated machine's gaps last well under 1 s)
LATE_POSES_FOR = 2.0


class Hold(enum.Enum):
    NO_POSE_YET = ("no pose of its own yet", True)
    POSE_TIMEOUT = ("its own pose too old", True, FLAG_LATE_POSES)
    POSE_RESUMING = ("its own poses back, not yet on time for long enough", True, FLAG_LATE_POSES)
    SLOW_LINKS = ("its links too slow", True, FLAG_SLOW_LINKS)
    SWARM_HELD = ("held with a robot whose own data comes too late", True)
    RELEASING = ("its own data on time again, held until the others hear it (a link's latency)", True)
    NOT_FINITE = ("the law's command not finite", True)
    TICK_FAILED = ("the tick failed", True)
    MISSION_NOT_STARTED = ("waiting for the mission's start", False)
    NEVER_HEARD = ("waiting for robots never heard", False)

    def __init__(self, what: str, failsafe: bool, flag: int = 0) -> None:
        # flag: what the held state says beside FAILSAFE (HOLDS_SWARM's bits: every agent that hears it holds)
        self.what, self.failsafe, self.flag = what, failsafe, flag


def held_with(holding: dict[int, tuple[float, int]], now: float) -> str:
    """Why a robot holds with others (empty: it does not): a robot heard within ``SLOW_HEARD_WITHIN`` holds for its
    own late data (``holding``: robot -> the stamp and the flag of its last such state). A swarm holds as one: where
    only the agents whose links crossed the limit held, the rest drove on after the moving reference and the shape
    came apart (measured: ring-8, ``linear``, every link through a TCP proxy 50 ms each way: 3 of 8 held, the error
    grew from 0.26 to 11 m). Only the agents whose own data is late say so (SLOW_LINKS, LATE_POSES); those holding
    with them do not, so the swarm drives again once it is on time."""
    for rid, (stamp, flag) in holding.items():
        if now - stamp <= SLOW_HEARD_WITHIN:
            why = "late poses" if flag == FLAG_LATE_POSES else "slow links"
            return f"robot {rid} holds for its {why}: the swarm holds with it"
    return ""


class HoldTiming:
    """When a robot that holds the swarm for its own late data stops and drives again: at about the instant the
    others do, which is a link's latency (``lead``) after they are told.

    Its poses late, its states say LATE_POSES at once, and it drives on for ``lead`` on its own estimate (the
    odometry, or its commands) before it stops; back on time, its states say FAILSAFE alone for ``lead`` before it
    drives. Measured in the sampled loop (ring-32, ``predict``, states 0.4 s old, each robot's poses stopping for
    0.3 s about once a second): where it stopped at once and drove again at once, the others drove on, and later
    started, a latency after it, near the start at the law's full speed, and the shape grew at every hold (its
    error 0.254 -> 0.320 m within 1 s); timed so, it never grew past its start (tests/agent/test_swarm_model.py)."""

    def __init__(self) -> None:
        self.late_since: float | None = None  # when this episode of late own poses began (LATE_POSES_FOR)
        self.held_swarm = False  # its last state said SLOW_LINKS or LATE_POSES: the swarm holds with this robot
        self.release_at = -math.inf  # held until then after such a hold (Hold.RELEASING)

    def on_time(self) -> None:
        """The own poses are on time (the episode of late ones, if any, is over)."""
        self.late_since = None

    def stops_now(self, now: float, lead: float) -> bool:
        """Whether a robot whose own poses are late stops at this tick: not in the first ``lead`` of the episode
        (its state says LATE_POSES meanwhile)."""
        self.late_since = now if self.late_since is None else self.late_since
        if now - self.late_since < lead:
            self.held_swarm = True
            return False
        return True

    def flag(self, hold_flag: int, now: float) -> int:
        """What a held state says beside FAILSAFE: the hold's own flag, or LATE_POSES whatever the hold while the
        own poses are late (the swarm holds for them); no LATE_POSES past ``LATE_POSES_FOR`` of one episode (poses
        gone for good, it seems: a lost robot, no longer a reason for the swarm to hold)."""
        flag = hold_flag or (FLAG_LATE_POSES if self.late_since is not None else 0)
        if flag == FLAG_LATE_POSES and self.late_since is not None and now - self.late_since > LATE_POSES_FOR:
            return 0
        return flag

    def said(self, flags: int) -> None:
        """A held state's flags, as sent."""
        self.held_swarm = bool(flags & HOLDS_SWARM)

    def releasing(self, now: float, late: bool, lead: Callable[[], float]) -> str:
        """Why a robot that held the swarm, its data on time again, still holds (empty: it does not): for ``lead()``
        after the data came back, so that the others, who hear it that late, drive again with it."""
        if self.held_swarm and not late:
            self.held_swarm = False
            self.release_at = now + lead()
        if now < self.release_at:
            return f"releasing the swarm: driving again at t = {self.release_at:.2f} s, when the others hear it"
        return ""
