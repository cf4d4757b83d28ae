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

from zswarm.protocol.messages import FLAG_LATE_POSES, FLAG_SLOW_LINKS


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
