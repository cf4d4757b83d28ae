"""The agents' tick grid: robot i ticks at mission times k / rate + its phase (``AgentSettings.phase_of``), and
stamps its state when its tick ran, at or a little after that instant (pure). The swarm model of ``predict``
(:mod:`zswarm.agent.swarm_model`) steps the robots it runs on this grid, each entering at its state's instant."""

from __future__ import annotations

import math
from collections.abc import Iterable

STAMP_EARLY = 0.25  # of a period: how much before its tick's instant a state's stamp may be (tick_instant)


def tick_instant(phase: float, dt: float, stamp: float) -> float:
    """The instant of the tick (period ``dt``, ``phase`` into it) that stamped a state ``stamp``: the last of its
    instants at most ``STAMP_EARLY`` of a period after the stamp (a tick runs at or a little after its instant; a
    stamp a little before it is a clock rounded to a plant step)."""
    return phase + dt * math.floor((stamp - phase) / dt + STAMP_EARLY)


def ticks_at(phase: float, dt: float, t: float) -> bool:
    """Whether a robot of ``phase`` ticks at ``t`` (within 0.1 ms of one of its instants)."""
    off = (t - phase) % dt
    return off < 1e-4 or dt - off < 1e-4


def next_tick(phases: Iterable[float], dt: float, t: float) -> float:
    """The first instant after ``t`` at which a robot of one of ``phases`` ticks (none: ``t + dt``)."""
    return min((p + dt * math.floor((t - p) / dt + 1e-6 / dt) + dt for p in phases), default=t + dt)
