"""``zswarm bench agent``: one agent tick's cost against neighbour count, and state latency over Zenoh.

1. Tick cost (receive, law, encode, publish), in one process: decode every neighbour's AgentState
   bytes into the table, run the tick, encode the state and put it on a real (in-process) Zenoh
   publisher. Neighbour counts 4, 16, 64, 256 (complete graphs of N+1 robots on a ring).
2. Latency, two processes on loopback, peer to peer: an echo process subscribes, decodes the
   AgentState (full strict decode) and re-publishes it; side by side in the same run with a raw
   64-byte Zenoh ping-pong through the same echo (no codec). One-way latency = round trip / 2.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.bench.tools import machine_line
from zswarm.protocol.messages import AgentState, RobotPose
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.scenarios.generate import ring_scenario

HELP = "one agent tick's cost vs neighbours; state latency over Zenoh vs a raw ping-pong"
EXTRAS = ()
COUNTS = (4, 16, 64, 256)

ECHO = textwrap.dedent("""
    import sys, threading
    from zswarm.protocol.messages import AgentState
    from zswarm.protocol.zenoh_session import ZenohSettings, open_session
    done = threading.Event()
    with open_session(ZenohSettings(connect=(sys.argv[1],))) as s:
        pub_state = s.declare_publisher("bench/pong/state", express=True)
        pub_raw = s.declare_publisher("bench/pong/raw", express=True)
        s.declare_subscriber("bench/ping/state",
                             lambda m: pub_state.put(AgentState.decode(m.payload.to_bytes()).encode()))
        s.declare_subscriber("bench/ping/raw", lambda m: pub_raw.put(m.payload.to_bytes()))
        s.declare_subscriber("bench/quit", lambda m: done.set())
        print("ready", flush=True)
        done.wait(120)
""")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options."""


def run(args: argparse.Namespace) -> int:
    return run_bench_agent()


def _tick_cost(count: int, ticks: int = 300) -> float:
    scenario = ring_scenario(count + 1, hops=(count + 1) // 2)
    core = AgentCore(scenario, 1, AgentSettings())
    rng = np.random.default_rng(1)
    q = scenario.initial_positions
    payloads = [AgentState(j + 1, 1, 0.0, q[j, 0], q[j, 1], 0.0, 0.1, 0.0, float(rng.uniform()), 0.0,
                           (0.0,)).encode() for j in range(1, count + 1)]
    with open_session(ZenohSettings()) as session:
        pub = session.declare_publisher("bench/tick/state")
        samples = []
        for k in range(ticks):
            now = 1.0 + k * 0.02
            start = time.perf_counter()
            core.on_pose(RobotPose(1, k + 1, now, q[0, 0], q[0, 1], 0.0, 0.1, 0.0))
            for raw in payloads:
                st = AgentState.decode(raw)
                core.on_state(AgentState(st.robot_id, k + 1, now, st.x, st.y, st.theta, st.vx, st.vy, st.s_term,
                                         st.s_rate, st.eta))
            out = core.tick(now)
            pub.put(out.state.encode())
            samples.append(time.perf_counter() - start)
    return statistics.median(samples) * 1e6


def ping_latency(rounds: int = 2000) -> dict[str, tuple[float, float]]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    out: dict[str, list[float]] = {"state": [], "raw": []}
    with open_session(ZenohSettings(listen=(endpoint,))) as session:
        echo = subprocess.Popen([sys.executable, "-c", ECHO, endpoint], stdout=subprocess.PIPE, text=True)
        try:
            assert echo.stdout is not None and echo.stdout.readline().strip() == "ready"
            got = threading.Event()
            session.declare_subscriber("bench/pong/**", lambda m: got.set())
            pubs = {k: session.declare_publisher(f"bench/ping/{k}", express=True) for k in out}
            state = AgentState(2, 1, 1.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, (0.0,))
            raw = bytes(64)
            time.sleep(0.5)
            for k in range(rounds):  # interleaved: state, raw, state, raw ...
                for kind in ("state", "raw"):
                    got.clear()
                    start = time.perf_counter()
                    pubs[kind].put(state.encode() if kind == "state" else raw)
                    if got.wait(1.0):
                        out[kind].append((time.perf_counter() - start) / 2)
                if k == 50:  # warm-up done
                    out = {kind: [] for kind in out}
            session.put("bench/quit", b"")
        finally:
            echo.wait(10)
    return {k: (float(np.percentile(v, 50)) * 1e6, float(np.percentile(v, 99)) * 1e6) for k, v in out.items()}


def run_bench_agent() -> int:
    print(machine_line())
    print(f"{'neighbours':>10} {'tick us (median)':>17}")
    for count in COUNTS:
        print(f"{count:>10} {_tick_cost(count):>17.0f}")
    lat = ping_latency()
    print("one-way latency over Zenoh (peer to peer, loopback, two processes), p50 / p99 us:")
    print(f"  AgentState publish -> strict decode -> re-publish: {lat['state'][0]:.0f} / {lat['state'][1]:.0f}")
    print(f"  raw 64-byte ping-pong, same path, no codec:        {lat['raw'][0]:.0f} / {lat['raw'][1]:.0f}")
    print(f"  ratio p50: {lat['state'][0] / lat['raw'][0]:.2f}")
    return 0
