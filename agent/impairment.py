"""Link impairment for experiments: what happens to each message on an agent's links (pure, seeded).

A spec (``zswarm agent --impair``, ``zswarm launch --impair``) is a comma-separated list of
``key=value``, optionally prefixed by the robots it is for (``2:``, ``2+3:``; none: every agent)::

    delay=100ms,jitter=20ms,loss=0.1          every agent's links
    2:outage=0.5s@8s                          robot 2's links: silent for 0.5 s from mission time 8 s
    outage=0.3s@3s/3s,outage_mode=drop        0.3 s every 3 s from t = 3 s, messages in it lost

Keys (durations as ``100ms``, ``0.5s`` or seconds):

- ``delay`` -- fixed one-way delay added to every message;
- ``jitter`` -- a further random delay: ``jitter_dist=uniform`` (default) draws it in [-jitter, +jitter],
  ``normal`` with standard deviation jitter; the total is never negative;
- ``order=keep`` (default: a TCP stream, a late message holds back the ones after it) or ``free``
  (datagrams: a message may overtake an earlier one);
- ``loss`` -- share of messages lost, independently, or in bursts with ``burst=L`` (a Gilbert-Elliott
  channel of mean burst length L messages, same long-run share);
- ``outage=T@START[/PERIOD]`` -- the link is silent for T from mission time START (every PERIOD if given;
  the key may repeat); ``outage_mode=stall`` (default: TCP, the messages wait and are flushed when it
  ends, in order) or ``drop`` (UDP: they are lost);
- ``links`` -- which traffic: ``pose`` (the robot's own pose in), ``state`` (the others' states and
  shares in), ``out`` (this agent's states out), joined with ``+`` (default ``pose+state+out``), so
  external localisation over the network and the neighbours' states can be impaired apart;
- ``can_delay`` -- delay on this agent's CAN frames to its axes (a USB adapter's latency);
- ``seed`` -- the random draws' seed (default 1; each robot and link draws its own stream from it).

A :class:`Link` decides for each message, from the mission time it reached the link, whether it is
lost and when it is released; the agent's adapter (:mod:`zswarm.agent.impaired`) holds it until then.
"""

from __future__ import annotations

import math
import random
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from zswarm.errors import ZswarmError

LINKS = ("pose", "state", "out")
_ROBOTS = re.compile(r"^\s*([0-9+\s]+):")  # a spec's leading robots, "2:" or "2+3:"
_DURATION = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(ms|s)?\s*$")


class ImpairmentError(ZswarmError, ValueError):
    """An impairment spec is malformed or impossible (the message names the key and the value)."""


@dataclass(frozen=True)
class Outage:
    duration: float
    start: float
    period: float | None = None

    def covers(self, t: float) -> float | None:
        """The end of the outage window containing mission time ``t``, or None."""
        if t < self.start:
            return None
        k = math.floor((t - self.start) / self.period) if self.period else 0
        begin = self.start + k * (self.period or 0.0)
        return begin + self.duration if begin <= t < begin + self.duration else None


@dataclass(frozen=True)
class Impairment:
    delay: float = 0.0
    jitter: float = 0.0
    jitter_dist: str = "uniform"
    order: str = "keep"
    loss: float = 0.0
    burst: float | None = None
    outages: tuple[Outage, ...] = ()
    outage_mode: str = "stall"
    links: frozenset[str] = field(default_factory=lambda: frozenset(LINKS))
    can_delay: float = 0.0
    seed: int = 1

    @property
    def active(self) -> bool:
        """False for a spec that changes nothing: the agent then takes no impairment path at all."""
        return bool(self.delay or self.jitter or self.loss or self.outages or self.can_delay)

    def on(self, link: str) -> bool:
        return self.active and link in self.links and bool(self.delay or self.jitter or self.loss or self.outages)

    def describe(self) -> dict[str, object]:
        """What was applied, for summaries and recordings."""
        return {"delay": self.delay, "jitter": self.jitter, "jitter_dist": self.jitter_dist, "order": self.order,
                "loss": self.loss, "burst": self.burst,
                "outages": [{"duration": o.duration, "start": o.start, "period": o.period} for o in self.outages],
                "outage_mode": self.outage_mode, "links": sorted(self.links), "can_delay": self.can_delay,
                "seed": self.seed}


def parse_duration(key: str, text: str) -> float:
    m = _DURATION.match(text)
    if m is None:
        raise ImpairmentError(f"impairment {key}={text!r}: not a duration (e.g. 100ms, 0.5s)")
    return float(m.group(1)) * (1e-3 if m.group(2) == "ms" else 1.0)


def _outage(text: str) -> Outage:
    dur, sep, when = text.partition("@")
    if not sep:
        raise ImpairmentError(f"impairment outage={text!r}: expected DURATION@START[/PERIOD], e.g. 0.5s@8s")
    start, _, period = when.partition("/")
    o = Outage(parse_duration("outage", dur), parse_duration("outage", start),
               parse_duration("outage", period) if period else None)
    if o.duration <= 0 or (o.period is not None and o.period <= o.duration):
        raise ImpairmentError(f"impairment outage={text!r}: needs a duration > 0 and a period longer than it")
    return o


def _choice(key: str, value: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ImpairmentError(f"impairment {key}={value!r}: must be one of {', '.join(allowed)}")
    return value


def _number(key: str, value: str, low: float, high: float, what: str) -> float:
    try:
        x = float(value)
    except ValueError as err:
        raise ImpairmentError(f"impairment {key}={value!r}: not a number") from err
    if not low <= x <= high:
        raise ImpairmentError(f"impairment {key}={value!r}: {what}")
    return x


def _seed(key: str, value: str) -> int:
    try:
        return int(value)
    except ValueError as err:
        raise ImpairmentError(f"impairment {key}={value!r}: not an integer") from err


def _links(key: str, value: str) -> frozenset[str]:
    return frozenset(_choice(key, v.strip(), LINKS) for v in value.split("+"))


_FIELDS: dict[str, Callable[[Impairment, str, str], Impairment]] = {  # key: its value read (key, text) into it
    "delay": lambda imp, k, v: replace(imp, delay=parse_duration(k, v)),
    "jitter": lambda imp, k, v: replace(imp, jitter=parse_duration(k, v)),
    "can_delay": lambda imp, k, v: replace(imp, can_delay=parse_duration(k, v)),
    "loss": lambda imp, k, v: replace(imp, loss=_number(k, v, 0.0, 1.0, "must be in [0, 1]")),
    "burst": lambda imp, k, v: replace(imp, burst=_number(k, v, 1.0, math.inf,
                                                          "a mean burst length in messages, >= 1")),
    "outage_mode": lambda imp, k, v: replace(imp, outage_mode=_choice(k, v, ("stall", "drop"))),
    "order": lambda imp, k, v: replace(imp, order=_choice(k, v, ("keep", "free"))),
    "jitter_dist": lambda imp, k, v: replace(imp, jitter_dist=_choice(k, v, ("uniform", "normal"))),
    "links": lambda imp, k, v: replace(imp, links=_links(k, v)),
    "seed": lambda imp, k, v: replace(imp, seed=_seed(k, v)),
}


def parse_items(text: str, base: Impairment | None = None) -> Impairment:
    """``key=value,...`` on top of ``base``."""
    imp = base or Impairment()
    outages = list(imp.outages)
    for item in filter(None, (i.strip() for i in text.split(","))):
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not value:
            raise ImpairmentError(f"impairment item {item!r}: expected key=value")
        if key == "outage":
            outages.append(_outage(value))
        elif key in _FIELDS:
            imp = _FIELDS[key](imp, key, value)
        else:
            raise ImpairmentError(f"impairment key {key!r} is unknown (outage, {', '.join(_FIELDS)})")
    if imp.loss >= 1.0 and imp.burst is not None:
        raise ImpairmentError("impairment burst: needs loss < 1 (a channel that loses everything has no bursts)")
    return replace(imp, outages=tuple(outages))


def for_robot(specs: list[str], robot_id: int) -> Impairment:
    """The impairment of ``robot_id`` from launch specs (``[ROBOTS:]items``), applied in order."""
    imp = Impairment()
    for spec in specs:
        robots, sep, items = spec.rpartition(":") if _ROBOTS.match(spec) else ("", "", spec)
        if sep:
            try:
                ids = {int(r) for r in robots.split("+")}
            except ValueError as err:
                raise ImpairmentError(f"impairment {spec!r}: robots before ':' must be ids joined by '+'") from err
            if robot_id not in ids:
                parse_items(items)  # still checked
                continue
        imp = parse_items(items, imp)
    return imp


def check_specs(specs: list[str], n_robots: int) -> list[str]:
    """Launch specs, each checked for every robot of the swarm (a bad one fails before anything starts)."""
    for spec in specs:
        m = _ROBOTS.match(spec)
        if m is not None:
            for r in m.group(1).split("+"):
                if not r.strip().isdigit() or not 1 <= int(r) <= n_robots:
                    raise ImpairmentError(f"impairment {spec!r}: robot {r.strip()!r} is not one of 1..{n_robots}")
    for rid in range(1, n_robots + 1):
        for_robot(specs, rid)
    return list(specs)


class Link:
    """One direction of one agent's traffic of one kind, impaired: :meth:`admit` says when a message is released.

    Deterministic for a given spec, robot and link name (each draws its own ``random.Random`` stream).
    """

    def __init__(self, imp: Impairment, robot_id: int, name: str) -> None:
        self.imp = imp
        self.rng = random.Random(f"{imp.seed}/{robot_id}/{name}")
        self.bad = False  # Gilbert-Elliott state
        self.last_release = -math.inf
        self.lost = self.outage_lost = self.admitted = 0

    def _lose(self) -> bool:
        p = self.imp.loss
        if not p:
            return False
        if self.imp.burst is None:
            return self.rng.random() < p
        # Gilbert-Elliott with a lossless good state and a lossy bad one: mean burst L, long-run loss share p
        leave_bad = 1.0 / self.imp.burst
        enter_bad = p * leave_bad / (1.0 - p)
        self.bad = (self.rng.random() >= leave_bad) if self.bad else (self.rng.random() < enter_bad)
        return self.bad

    def _jitter(self) -> float:
        j = self.imp.jitter
        if not j:
            return 0.0
        return self.rng.uniform(-j, j) if self.imp.jitter_dist == "uniform" else self.rng.gauss(0.0, j)

    def admit(self, t: float) -> float | None:
        """The mission time at which a message that reached the link at ``t`` comes out, or None: lost."""
        imp = self.imp
        send = t
        for o in imp.outages:
            end = o.covers(t)
            if end is not None:
                if imp.outage_mode == "drop":
                    self.outage_lost += 1
                    return None
                send = max(send, end)  # held, then flushed when the link returns
        if self._lose():
            self.lost += 1
            return None
        release = send + max(0.0, imp.delay + self._jitter())
        if imp.order == "keep":
            release = max(release, self.last_release)  # a stream: nothing overtakes
        self.last_release = max(self.last_release, release)
        self.admitted += 1
        return release

    def counts(self) -> dict[str, int]:
        return {"admitted": self.admitted, "lost": self.lost, "outage_lost": self.outage_lost}
