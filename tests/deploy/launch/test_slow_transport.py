"""Delay on the transport itself: every process's Zenoh link through a TCP proxy that holds the bytes back.

``--impair`` delays the real messages inside each agent; a slow network instead delays the TCP stream Zenoh
runs on, batches and all, in order (late, never reordered or lost: TCP). Here a proxy on loopback forwards
each direction of each connection ``DELAY`` plus up to ``JITTER`` later, and the launch uses it as its router
(``--router``): every process's link crosses it, so a pose (world -> router -> agent) and a state (agent ->
router -> agent) each cross it twice. ring-8 (``auto``: predict) converges through it with zero contacts. With
``linear``, which carries states about that old at the edge of its limit, and robot 1's own links slower still
(``--impair 1:delay=100ms``: its agent surely holds, whatever the others measure), the swarm holds as one and its
shape never grows past its start (before the swarm-wide hold, the agents whose links crossed the limit held and
the rest drove on after the moving reference: the error grew from 0.26 to 11 m).
"""

from __future__ import annotations

import asyncio
import random
import signal
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.parts import wait_for_port
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.deploy.launch.processes import free_port, zswarm_command
from zswarm.scenarios.loader import load_scenario

REPO = Path(__file__).resolve().parents[3]
DELAY, JITTER = 0.05, 0.015  # s, each direction of each connection: a pose or a state crosses it twice


class DelayProxy:
    """A TCP proxy on 127.0.0.1 to ``upstream``: each chunk read is written ``delay`` plus up to ``jitter``
    (uniform, seeded) later, never before the chunk before it (a stream keeps its order)."""

    def __init__(self, upstream: int, delay: float, jitter: float, seed: int = 1) -> None:
        self.upstream, self.delay, self.jitter = upstream, delay, jitter
        self.rng = random.Random(seed)
        self.forwarded = 0  # bytes, both directions
        self._writers: list[asyncio.StreamWriter] = []
        self.loop = asyncio.new_event_loop()
        self.server = self.loop.run_until_complete(asyncio.start_server(self._client, "127.0.0.1", 0))
        self.port = self.server.sockets[0].getsockname()[1]
        self.thread = threading.Thread(target=self.loop.run_forever, name="delay-proxy", daemon=True)
        self.thread.start()

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.upstream)
        self._writers += [writer, up_writer]
        await asyncio.gather(self._pump(reader, up_writer), self._pump(up_reader, writer), return_exceptions=True)

    async def _pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        queue: asyncio.Queue[tuple[float, bytes] | None] = asyncio.Queue()

        async def deliver() -> None:
            while (item := await queue.get()) is not None:
                due, data = item
                await asyncio.sleep(max(0.0, due - self.loop.time()))
                writer.write(data)
                await writer.drain()
                self.forwarded += len(data)
            writer.close()

        sender = asyncio.ensure_future(deliver())
        due = 0.0
        try:
            while data := await reader.read(65536):
                due = max(due, self.loop.time() + self.delay + self.rng.uniform(0.0, self.jitter))
                queue.put_nowait((due, data))
        finally:
            queue.put_nowait(None)
            await sender

    def close(self) -> None:
        """Stop serving, close every connection, stop the loop and close it."""
        def stop() -> None:
            self.server.close()
            for writer in self._writers:
                writer.close()
            self.loop.stop()
        self.loop.call_soon_threadsafe(stop)
        self.thread.join(5.0)
        if not self.thread.is_alive():
            self.loop.close()


@pytest.mark.parametrize("compensation", ["auto", "linear"])
def test_ring_8_through_a_slow_tcp_link_converges_or_holds_as_one_with_zero_contacts(tmp_path, compensation) -> None:
    port = free_port()
    with (tmp_path / "router.log").open("w") as log:
        router = subprocess.Popen(zswarm_command("router", "--listen", f"tcp/127.0.0.1:{port}"), cwd=REPO,
                                  stdout=log, stderr=subprocess.STDOUT)
    proxy = None
    try:
        assert wait_for_port(port, 30), (tmp_path / "router.log").read_text()
        proxy = DelayProxy(port, DELAY, JITTER)
        out = tmp_path / "run"
        summary = launch(load_scenario("ring-8"), LaunchOptions(
            out=out, duration=20.0, progress=False, reference=False, insecure=True,
            router=f"tcp/127.0.0.1:{proxy.port}", agent_args=["--compensation", compensation],
            impair=["1:delay=100ms"] if compensation == "linear" else []))
    finally:
        if proxy is not None:
            proxy.close()
        router.send_signal(signal.SIGTERM)
        try:
            router.wait(20)
        except subprocess.TimeoutExpired:
            router.kill()
            pytest.fail("the router did not stop on SIGTERM")
    assert proxy.forwarded > 1_000_000  # the whole swarm's traffic crossed it
    # the link was as slow as made: states used at least two crossings old, on average, by every agent
    ages = [a["mean"] for agent in summary["agents"].values() for a in agent["ages"].values()]
    assert min(ages) >= 2 * DELAY, min(ages)
    assert summary["contacts"] == []
    e = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1)
    if compensation == "auto":  # predict at 8 robots
        last = e[e[:, 0] >= e[-1, 0] - 5.0, 1]
        assert last.max() < 0.05, (e[0, 1], last.max())  # converged over the last 5 s (bench swarm's rule)
        assert last.max() < e[0, 1] / 5  # and far below where it started
    else:
        assert e[:, 1].max() <= e[0, 1] + 0.01, (e[0, 1], e[:, 1].max())  # held: never past its start
        held = {r["what"].partition(":")[0] for r in summary["reactions"] if "fail-safe" in r["what"]}
        assert held == {f"agent {i}" for i in range(1, 9)}, summary["reactions"]  # every agent held, as it says
