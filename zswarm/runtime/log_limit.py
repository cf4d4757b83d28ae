"""How often a long-running process may say the same thing (pure; the clock is the caller's).

A warning that fires every tick for a day must write a bounded amount. :class:`LogLimit` lets one line of a
kind through at once, then at most one per ``period`` (1 s) for the first ``burst`` lines (60) of an episode, then
one per ``slow_period`` (60 s) while the episode lasts; a kind quiet for ``slow_period`` starts a new episode.
Each line it lets through carries how many of its kind were held back since the previous one. At most, per kind
and per day: ``burst`` + 86,400 / ``slow_period`` lines (1,500 with the defaults; under 0.3 MB at 200 B a line),
whatever the rate of the events themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

PERIOD, SLOW_PERIOD, BURST = 1.0, 60.0, 60


@dataclass
class _Kind:
    last: float  # the last line let through
    seen: float  # the last line, let through or not
    lines: int = 1  # let through in this episode
    held: int = 0  # held back since the last line


@dataclass
class LogLimit:
    period: float = PERIOD
    slow_period: float = SLOW_PERIOD
    burst: int = BURST
    _kinds: dict[str, _Kind] = field(default_factory=dict)

    def allow(self, kind: str, now: float) -> int | None:
        """None: hold this line back (counted); else let it through: how many of its kind were held back since."""
        k = self._kinds.get(kind)
        if k is None or now - k.seen >= self.slow_period:  # the first, or quiet that long: a new episode
            held = 0 if k is None else k.held
            self._kinds[kind] = _Kind(now, now)
            return held
        k.seen = now
        if now - k.last < (self.period if k.lines < self.burst else self.slow_period):
            k.held += 1
            return None
        held, k.held, k.last = k.held, 0, now
        k.lines += 1
        return held


    def count(self, kind: str, now: float) -> None:
        """One of ``kind`` held back without asking (a change undone before it could be said)."""
        k = self._kinds.setdefault(kind, _Kind(now, now, held=0))
        k.held += 1
        k.seen = now

    def ready(self, kind: str, now: float) -> bool:
        """Whether :meth:`allow` would let a line of ``kind`` through now (nothing counted)."""
        k = self._kinds.get(kind)
        return (k is None or now - k.seen >= self.slow_period
                or now - k.last >= (self.period if k.lines < self.burst else self.slow_period))


def held_note(held: int) -> str:
    """What a line let through adds about the ones held back before it ('' for none)."""
    return f" [{held} more like this not logged since the last]" if held else ""
