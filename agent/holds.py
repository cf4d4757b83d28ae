"""Why a tick gives the wheels zero: one name per reason (pure), never read back from the text of a message.

A hold is a *fail-safe* (flagged FAILSAFE in the agent's state: the others avoid the robot as a lost one, or hold
with it, below) unless the agent is only waiting: for the mission's start, or for robots it has never heard. A hold
for the agent's own late data -- its links too slow, its own poses late -- holds the swarm as one: its state says so
(SLOW_LINKS, LATE_POSES) and every agent that hears it holds with it (``SWARM_HELD``, which says neither, so the
swarm drives again once the data is on time). Measured in the sampled loop, ring-16 with every robot's poses
stopping for 0.3 s now and then (what a saturated machine does to them, 1 in 50 s per robot): where only the robots
without poses held, the rest drove on, the shape grew from 0.23 to 0.30 m; at 1 in 5 s it came apart (2.5 m), robots
0.23 m apart (0.10 m, touching, before an agent carried its pose fix by its commands); held as one, neither, and the
shape kept converging. An agent says LATE_POSES for at most ``LATE_POSES_FOR`` of one episode: poses gone for
good make it a lost robot, which the others drive around. Each tick that holds says which hold it is
(:attr:`zswarm.agent.core.TickOutput.hold`) and why in words (``reason``), for the logs.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from zswarm.protocol.messages import FLAG_LATE_POSES, FLAG_SLOW_LINKS

if TYPE_CHECKING:
    from zswarm.agent.neighbours import NeighbourTable

RELEASE = 0.8  # a robot held for slow links drives again once they are under this share of the limit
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
    NOT_FINITE = ("the law's command not finite", True)
    TICK_FAILED = ("the tick failed", True)
    MISSION_NOT_STARTED = ("waiting for the mission's start", False)
    NEVER_HEARD = ("waiting for robots never heard", False)

    def __init__(self, what: str, failsafe: bool, flag: int = 0) -> None:
        # flag: what the held state says beside FAILSAFE (HOLDS_SWARM's bits: every agent that hears it holds)
        self.what, self.failsafe, self.flag = what, failsafe, flag


class SlowLinks:
    """The slow-link limit of one agent, with its release below ``RELEASE`` x the limit (no stop-and-go at the
    edge)."""

    def __init__(self) -> None:
        self.held = False  # held by the limit now

    def reason(self, table: NeighbourTable, graph: Sequence[int], now: float, limit: float | None) -> str:
        """Why the links are too slow to drive on (empty: they are not): a graph neighbour's states are, on
        average over the last 2 s, older than ``limit`` (``max_state_age``; None or 0: no limit) when used --
        their typical age at the first tick that holds them plus half the mean gap between them
        (:attr:`zswarm.agent.neighbours.LatencyFloor.staleness`: jitter raises the first, loss the second). Not the
        link's minimum, which lets a jittered link through (measured: ``none`` at 50 ms with 30 ms jitter drove
        between holds and collided), nor each tick's age at use, which jumps with every burst of losses and held
        robots on and off. Past the limit each compensation was measured to let robots collide
        (``MAX_STATE_AGE``), so the robot holds still, flagged fail-safe, as it does without a pose; the others see
        the flag and avoid it as a lost robot. Lost neighbours count too (how their states arrived says how slow
        the link is), but not a silent one -- no liveliness token, or nothing new within its floor's window: its
        staleness stopped where it was, and would hold this robot, and the swarm with it (SLOW_LINKS), for good."""
        if not limit:
            return ""
        bound = limit * RELEASE if self.held else limit
        entries = table.entries
        for rid in graph:  # lost ones too: a neighbour held for the same reason is flagged lost
            entry = entries[rid]
            floor, state = entry.floor, entry.state
            if state is None or not entry.alive or now - state.mission_time > floor.window:
                continue  # never heard, or silent: nothing says how slow its link is now
            stale = floor.staleness
            if bound < stale < math.inf:
                self.held = True
                return (f"robot {rid}'s states are {stale:.2f} s old on average when used, beyond the {limit:g} s "
                        f"the agent drives on (held until under {limit * RELEASE:g} s)")
        self.held = False
        return ""


def held_with(holding: Mapping[int, tuple[float, int]], now: float) -> str:
    """Why this robot holds with others (empty: it does not): a robot heard within ``SLOW_HEARD_WITHIN`` holds for
    its own late data (its slow links, its late poses; ``holding``: each such robot's last stamp and flag,
    :attr:`zswarm.agent.neighbours.NeighbourTable.holding`). A swarm holds as one: where only the agents whose links
    crossed the limit held, the rest drove on after the moving reference and the shape came apart (measured:
    ring-8, ``linear``, every link through a TCP proxy 50 ms each way: 3 of 8 held, the error grew from 0.26 to
    11 m; late poses: the module docstring). Only the agents whose own data is late say so (SLOW_LINKS,
    LATE_POSES); those holding with them do not, so the swarm drives again once it is on time."""
    for rid, (stamp, flag) in holding.items():
        if now - stamp <= SLOW_HEARD_WITHIN:
            why = "late poses" if flag == FLAG_LATE_POSES else "slow links"
            return f"robot {rid} holds for its {why}: the swarm holds with it"
    return ""
