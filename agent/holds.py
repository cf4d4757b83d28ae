"""Why a tick gives the wheels zero: one name per reason (pure), never read back from the text of a message.

A hold is a *fail-safe* (flagged FAILSAFE in the agent's state: the others avoid the robot as a lost one) unless
the agent is only waiting: for the mission's start, or for robots it has never heard. Each tick that holds says
which hold it is (:attr:`zswarm.agent.core.TickOutput.hold`) and why in words (``reason``), for the logs.
"""

from __future__ import annotations

import enum


class Hold(enum.Enum):
    NO_POSE_YET = ("no pose of its own yet", True)
    POSE_TIMEOUT = ("its own pose too old", True)
    POSE_RESUMING = ("its own poses back, not yet on time for long enough", True)
    SLOW_LINKS = ("its links too slow", True)  # flagged SLOW_LINKS too: every agent that hears it holds
    SWARM_HELD = ("held with a robot whose links are too slow", True)
    NOT_FINITE = ("the law's command not finite", True)
    TICK_FAILED = ("the tick failed", True)
    MISSION_NOT_STARTED = ("waiting for the mission's start", False)
    NEVER_HEARD = ("waiting for robots never heard", False)

    def __init__(self, what: str, failsafe: bool) -> None:
        self.what, self.failsafe = what, failsafe
