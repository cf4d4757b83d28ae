"""How often a long-running process may say the same thing (pure; the clock is the caller's).

A warning that fires every tick for a day must write a bounded amount. :class:`LogLimit` gives each kind of line
a bucket of ``burst`` tokens (60), one spent per line let through and one back per ``slow_period`` (60 s); a
line also waits ``period`` (1 s) after the previous one of its kind. So a kind goes out at once, then at most
once a second while its tokens last, then once a minute; however it fires (steadily, or in bursts with quiet
between), it writes at most ``burst`` + 86,400 / ``slow_period`` lines a day: 1,500 with the defaults. Each line
let through carries how many of its kind were held back since the previous one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

PERIOD, SLOW_PERIOD, BURST = 1.0, 60.0, 60


@dataclass
class _Kind:
    tokens: float
    refilled: float  # when the tokens were last topped up
    last: float = -math.inf  # the last line let through
    held: int = 0  # held back since the last line


@dataclass
class LogLimit:
    period: float = PERIOD
    slow_period: float = SLOW_PERIOD
    burst: int = BURST
    _kinds: dict[str, _Kind] = field(default_factory=dict)

    def _kind(self, kind: str, now: float) -> _Kind:
        k = self._kinds.get(kind)
        if k is None:
            k = self._kinds[kind] = _Kind(float(self.burst), now)
        elif now < k.refilled or now < k.last:  # the clock stepped back: start this kind's timing again from now
            k.refilled, k.last = now, -math.inf
        else:
            k.tokens = min(float(self.burst), k.tokens + (now - k.refilled) / self.slow_period)
            k.refilled = now
        return k

    def _open(self, k: _Kind, now: float) -> bool:
        return k.tokens >= 1.0 and now - k.last >= self.period

    def allow(self, kind: str, now: float) -> int | None:
        """None: hold this line back (counted); else let it through: how many of its kind were held back since."""
        k = self._kind(kind, now)
        if not self._open(k, now):
            k.held += 1
            return None
        k.tokens -= 1.0
        held, k.held, k.last = k.held, 0, now
        return held

    def count(self, kind: str, now: float) -> None:
        """One of ``kind`` held back without asking (a change undone before it could be said)."""
        self._kind(kind, now).held += 1

    def ready(self, kind: str, now: float) -> bool:
        """Whether :meth:`allow` would let a line of ``kind`` through now (nothing counted)."""
        return self._open(self._kind(kind, now), now)

    def lines_a_day(self) -> int:
        """The most lines one kind can let through in a day."""
        return self.burst + math.ceil(86_400 / self.slow_period)


def held_note(held: int) -> str:
    """What a line let through adds about the ones held back before it ('' for none)."""
    return f" [{held} more like this not logged since the last]" if held else ""
