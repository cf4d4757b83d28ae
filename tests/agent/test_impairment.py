"""Link impairment: specs read strictly, and each knob doing to messages what it says (seeded)."""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pytest
import zenoh

from zswarm.agent.impaired import DelayLine, ImpairedInbox, ImpairedPublisher, LinkArrivals
from zswarm.agent.impairment import Impairment, ImpairmentError, Link, check_specs, for_robot, parse_items
from zswarm.deploy.launch.processes import free_port
from zswarm.mission.clock import AwaitedClock, MissionClock
from zswarm.protocol.zenoh_session import ZenohSettings, open_session


def test_a_spec_reads_durations_choices_and_robots() -> None:
    imp = parse_items("delay=100ms, jitter=0.02s, loss=0.1, burst=4, outage=0.5s@8s, outage=0.3s@3s/3s,"
                      "outage_mode=drop, order=free, links=state+out, can_delay=2ms, seed=7")
    assert (imp.delay, imp.jitter, imp.loss, imp.burst, imp.can_delay, imp.seed) == (0.1, 0.02, 0.1, 4.0, 0.002, 7)
    assert [(o.duration, o.start, o.period) for o in imp.outages] == [(0.5, 8.0, None), (0.3, 3.0, 3.0)]
    assert imp.outage_mode == "drop" and imp.order == "free" and imp.links == {"state", "out"}
    assert not Impairment().active and Impairment(can_delay=0.01).active
    assert not Impairment(can_delay=0.01).on("state")  # only the CAN path is delayed
    specs = ["delay=50ms", "2+3:loss=0.5", "3:delay=200ms"]
    assert (for_robot(specs, 1).delay, for_robot(specs, 1).loss) == (0.05, 0.0)
    assert (for_robot(specs, 2).delay, for_robot(specs, 2).loss) == (0.05, 0.5)
    assert (for_robot(specs, 3).delay, for_robot(specs, 3).loss) == (0.2, 0.5)  # applied in order
    assert check_specs(specs, 4) == specs


@pytest.mark.parametrize("spec,named", [
    ("delay=-5ms", "delay='-5ms'"), ("loss=1.5", "loss='1.5'"), ("jitter=abc", "jitter='abc'"),
    ("order=sideways", "order='sideways'"), ("links=pose+can", "links='can'"), ("lag=5ms", "'lag' is unknown"),
    ("outage=0.5s", "outage='0.5s'"), ("outage=1s@2s/0.5s", "period longer"), ("burst=0.5,loss=0.1", "burst='0.5'"),
    ("delay", "expected key=value"), ("seed=x", "seed='x'"),
])
def test_a_bad_spec_is_refused_naming_the_key(spec: str, named: str) -> None:
    with pytest.raises(ImpairmentError, match=re.escape(named)):
        parse_items(spec)


def test_launch_specs_name_robots_of_the_swarm() -> None:
    with pytest.raises(ImpairmentError, match=re.escape("robot '9' is not one of 1..4")):
        check_specs(["9:delay=1s"], 4)
    with pytest.raises(ImpairmentError, match="loss"):
        check_specs(["2:loss=7"], 4)  # checked even where it does not apply to every robot


def test_a_fixed_delay_releases_every_message_that_much_later() -> None:
    link = Link(parse_items("delay=100ms"), 1, "state")
    assert [link.admit(t) for t in (1.0, 1.02, 1.04)] == pytest.approx([1.1, 1.12, 1.14], abs=1e-12)


def test_jitter_keeps_the_order_of_a_stream_unless_told_not_to() -> None:
    t = np.arange(0, 20, 0.02)
    kept = [Link(parse_items("delay=50ms,jitter=30ms"), 1, "state").admit(x) for x in t]
    link = Link(parse_items("delay=50ms,jitter=30ms,order=free"), 1, "state")
    free = np.array([link.admit(x) for x in t])
    assert np.all(np.diff(kept) >= 0)
    assert np.any(np.diff(free) < 0)  # datagrams overtake one another
    assert np.all(free - t >= 0.02 - 1e-12) and np.all(free - t <= 0.08 + 1e-12)  # 50 +- 30 ms
    assert abs(np.mean(free - t) - 0.05) < 0.002
    assert np.std(free - t) == pytest.approx(0.03 / math.sqrt(3), rel=0.1)  # uniform in +-30 ms


def test_loss_independent_and_in_bursts_has_its_share_and_burst_length() -> None:
    n = 40_000
    p = 0.1
    lost = np.array([x is None for x in _admit_many(f"loss={p}", n)])
    assert abs(lost.mean() - p) < 4 * math.sqrt(p * (1 - p) / n)
    bursty = np.array([x is None for x in _admit_many(f"loss={p},burst=5", n)])
    assert abs(bursty.mean() - p) < 0.02  # same long-run share (burstier: a wider bound)
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, bursty.astype(int), 0])))[::2]
    assert np.mean(runs) == pytest.approx(5.0, rel=0.15)  # mean burst of 5 messages
    assert np.mean(np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]) < 1.3


def _admit_many(spec: str, n: int) -> list[float | None]:
    link = Link(parse_items(spec), 1, "x")
    return [link.admit(k * 0.02) for k in range(n)]


def test_an_outage_stalls_then_flushes_or_drops() -> None:
    stall = Link(parse_items("delay=10ms,outage=0.5s@8s"), 1, "state")
    assert stall.admit(7.9) == pytest.approx(7.91)
    assert stall.admit(8.1) == pytest.approx(8.51) and stall.admit(8.4) == pytest.approx(8.51)  # held to its end
    assert stall.admit(8.6) == pytest.approx(8.61)
    drop = Link(parse_items("outage=0.3s@3s/3s,outage_mode=drop"), 1, "state")
    got = {t: drop.admit(t) for t in (2.9, 3.1, 3.4, 6.2, 9.29, 9.31)}
    assert [t for t, r in got.items() if r is None] == [3.1, 6.2, 9.29]  # every 3 s from 3 s, 0.3 s long
    assert drop.counts() == {"admitted": 3, "lost": 0, "outage_lost": 3}


def test_each_robot_and_link_draws_its_own_seeded_stream() -> None:
    a = _admit_many("loss=0.5,seed=3", 200)
    assert a == _admit_many("loss=0.5,seed=3", 200)
    assert a != _admit_many("loss=0.5,seed=4", 200)
    other = Link(parse_items("loss=0.5,seed=3"), 2, "x")
    assert a != [other.admit(k * 0.02) for k in range(200)]


@contextmanager
def _routed() -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    """A router on loopback and two clients of it: (publisher's session, subscriber's)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session(ZenohSettings(mode="router", listen=(endpoint,))), \
            open_session(ZenohSettings(mode="client", connect=(endpoint,))) as pub, \
            open_session(ZenohSettings(mode="client", connect=(endpoint,))) as sub:
        yield pub, sub


def _linked(pub: zenoh.Session, inboxes: list[ImpairedInbox], wait_for) -> None:
    """Once each inbox's subscription has crossed the router: a warm-up put until its ring holds one, then an end
    marker after them, read through (its ring empty again, nothing given to the link)."""
    for inbox in inboxes:
        ring, key = inbox.ring, str(inbox.ring.key_expr)
        assert wait_for(lambda r=ring, k=key: (pub.put(k, b"warm"), r.try_recv() is not None)[1], timeout=10)
        pub.put(key, b"end")
        assert wait_for(lambda r=ring: (s := r.try_recv()) is not None and s.payload.to_bytes() == b"end")


def _until_released(arrivals: LinkArrivals, inbox: ImpairedInbox) -> zenoh.Sample:
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        arrivals.pump()
        if (sample := inbox.try_recv()) is not None:
            return sample
        time.sleep(0.005)
    raise AssertionError("the impaired inbox never released its sample")


def test_an_impaired_inbox_releases_a_routed_sample_its_link_delay_after_it_arrived(wait_for) -> None:
    """The router stamps what it routes: a sample's arrival is that stamp, not the drain that finds it (no
    Python runs per sample as it arrives), so a drain that comes late does not lengthen the link's delay."""
    clock = AwaitedClock(MissionClock(time.time()))
    with _routed() as (pub, sub):
        arrivals = LinkArrivals(Link(parse_items("delay=150ms"), 1, "state"), clock)
        inbox = arrivals.inbox(sub, "imptest/x", 8)
        _linked(pub, [inbox], wait_for)
        sent = clock()
        pub.put("imptest/x", b"one")
        time.sleep(0.1)  # it has arrived; its drain comes 0.1 s later
        sample = _until_released(arrivals, inbox)
        took = clock() - sent
        assert sample.payload.to_bytes() == b"one" and 0.15 <= took < 0.15 + 0.05, took
        assert arrivals.unstamped == 0 and arrivals.link.counts()["admitted"] == 1
        inbox.undeclare()
        assert arrivals.inboxes == []


def test_samples_on_one_link_cross_it_in_the_order_they_arrived(wait_for) -> None:
    """Two queues on one link (two robots' states), jittered as a stream (order=keep): a later arrival never comes
    out at an earlier drain than an earlier one, whichever queue a drain reads first."""
    clock = AwaitedClock(MissionClock(time.time()))
    with _routed() as (pub, sub):
        arrivals = LinkArrivals(Link(parse_items("delay=50ms,jitter=40ms,seed=3"), 1, "state"), clock)
        first, second = arrivals.inbox(sub, "imptest/a", 64), arrivals.inbox(sub, "imptest/b", 64)
        _linked(pub, [first, second], wait_for)
        for k in range(40):
            pub.put("imptest/b" if k % 2 else "imptest/a", str(k).encode())
            time.sleep(0.001)
        drain_of: dict[int, int] = {}
        deadline, drain = time.monotonic() + 10, 0
        while len(drain_of) < 40 and time.monotonic() < deadline:
            drain += 1
            arrivals.pump()
            for inbox in (second, first):  # the later key first: its samples must still wait for the earlier ones
                while (sample := inbox.try_recv()) is not None:
                    drain_of[int(sample.payload.to_bytes())] = drain
            time.sleep(0.003)
        drains = [drain_of.get(k) for k in range(40)]
        assert None not in drains and drains == sorted(drains) and len(set(drains)) > 3, drains


def test_an_unstamped_sample_arrives_at_the_drain_that_finds_it() -> None:
    """Peers with no router and no timestamping: counted, and crossing the link from the drain."""
    clock = AwaitedClock(MissionClock(time.time()))
    with open_session(ZenohSettings()) as session:
        arrivals = LinkArrivals(Link(parse_items("delay=150ms"), 1, "state"), clock)
        inbox = arrivals.inbox(session, "imptest/x", 8)
        session.put("imptest/x", b"one")  # a local subscriber has it at once
        time.sleep(0.05)
        found = clock()
        sample = _until_released(arrivals, inbox)
        assert sample.payload.to_bytes() == b"one" and clock() - found >= 0.15 and arrivals.unstamped == 1
        inbox.undeclare()


def test_a_sample_from_before_the_mission_clock_crosses_the_link_from_its_arrival(wait_for) -> None:
    """Poses arrive before an agent knows its mission's epoch: they wait in their ring, and cross the link from
    their arrival once the clock is known -- never sooner than the delay after it (passed at once they would
    teach its adaptive timeouts a latency floor the link does not have: agents fail-safe at a 300 ms start), nor
    later (from the clock's start, they would be a wait too old)."""
    clock = AwaitedClock()
    with _routed() as (pub, sub):
        arrivals = LinkArrivals(Link(parse_items("delay=150ms"), 1, "pose"), clock)
        inbox = arrivals.inbox(sub, "imptest/early", 8)
        _linked(pub, [inbox], wait_for)
        before = time.time()
        pub.put("imptest/early", b"early")
        time.sleep(0.1)
        arrivals.pump()
        assert inbox.try_recv() is None and arrivals.link.counts()["admitted"] == 0  # no clock: it waits
        clock.start(MissionClock(time.time()))
        sample = _until_released(arrivals, inbox)
        took = time.time() - before
        assert sample.payload.to_bytes() == b"early" and 0.15 <= took < 0.15 + 0.08, took
        inbox.undeclare()


@dataclass(frozen=True)
class _Ahead(MissionClock):
    """This agent's clock a second ahead of the router's."""

    def now(self) -> float:
        return super().now() + 1.0


def test_a_router_clock_behind_the_agents_does_not_shorten_the_delay(wait_for) -> None:
    """Stamped a second before the drain that found it came, a sample still arrived after the drain before: the
    delay counts from there, not from the stamp (which would have passed it at once)."""
    clock = AwaitedClock(_Ahead(time.time()))
    with _routed() as (pub, sub):
        arrivals = LinkArrivals(Link(parse_items("delay=150ms"), 1, "state"), clock)
        inbox = arrivals.inbox(sub, "imptest/x", 8)
        _linked(pub, [inbox], wait_for)
        arrivals.pump()
        sent = time.monotonic()
        pub.put("imptest/x", b"one")
        sample = _until_released(arrivals, inbox)
        assert sample.payload.to_bytes() == b"one" and time.monotonic() - sent >= 0.15 - 0.01


def test_a_delay_line_runs_calls_at_their_time_in_order_and_flushes_on_close() -> None:
    epoch = time.time()
    line = DelayLine(AwaitedClock(MissionClock(epoch)))
    out: list[tuple[str, float]] = []
    done = threading.Event()
    line.call_at(0.10, lambda: out.append(("b", time.time() - epoch)))
    line.call_at(0.05, lambda: out.append(("a", time.time() - epoch)))
    line.call_at(0.12, done.set)
    line.call_at(0.13, lambda: 1 / 0)  # an error is counted, the line goes on
    line.call_at(60.0, lambda: out.append(("late", 0.0)))
    assert done.wait(5)
    assert [k for k, _ in out] == ["a", "b"] and out[0][1] >= 0.05 and out[1][1] >= 0.10
    line.close()
    assert [k for k, _ in out] == ["a", "b", "late"] and line.errors == 1  # what it still held went out


class _CountingClock(AwaitedClock):
    """An awaited clock that counts how often it is read (each read of a delay line is one of its wake-ups)."""

    def __init__(self, known: MissionClock) -> None:
        super().__init__(known)
        self.reads = 0

    def __call__(self, unix: float | None = None) -> float | None:
        self.reads += 1
        return super().__call__(unix)


def test_a_delay_line_on_a_slow_mission_clock_waits_in_wall_seconds() -> None:
    """On a mission clock three times slower than the wall's (time_scale), a call due 0.04 mission s ahead runs
    0.12 wall s later, after a few wake-ups -- not after one that shrinks its wait by the scale each time."""
    clock = _CountingClock(MissionClock(time.time(), time_scale=3.0))
    line = DelayLine(clock)
    ran = threading.Event()
    try:
        start = time.monotonic()
        line.call_at(clock() + 0.04, ran.set)
        assert ran.wait(5)
        assert time.monotonic() - start >= 0.12 - 0.005
        assert clock.reads <= 8, clock.reads  # (0.05 s at most between wake-ups: 3 or 4 for 0.12 s)
    finally:
        line.close()


def test_an_impaired_publisher_puts_what_its_link_releases() -> None:
    clock = AwaitedClock(MissionClock(time.time()))
    got: list[float] = []
    with open_session(ZenohSettings()) as session:
        session.declare_subscriber("imptest/pub", lambda s: got.append(clock()))
        line = DelayLine(clock)
        pub = ImpairedPublisher(session.declare_publisher("imptest/pub"), Link(parse_items("delay=0.1s"), 1, "out"),
                                line)
        dropper = ImpairedPublisher(session.declare_publisher("imptest/pub"), Link(parse_items("loss=1"), 1, "o"), line)
        sent = clock()
        pub.put(b"x")
        dropper.put(b"y")
        deadline = time.monotonic() + 5
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        line.close()
        assert len(got) == 1 and got[0] - sent >= 0.1, got  # the delayed one, once; the lost one never
