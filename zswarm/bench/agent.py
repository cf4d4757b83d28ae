"""``zswarm bench agent``: one agent tick's cost against neighbour count, and state latency over Zenoh.

1. Tick cost (receive, law, encode, publish), in one process: decode every neighbour's AgentState
   bytes into the table, run the tick, encode the state and put it on a real (in-process) Zenoh
   publisher. Neighbour counts 4, 16, 64, 256 (complete graphs of N+1 robots on a ring).
2. Latency, two processes on loopback, peer to peer: an echo process subscribes, decodes the
   AgentState (full strict decode) and re-publishes it; side by side in the same run with a raw
   64-byte Zenoh ping-pong through the same echo (no codec). One-way latency = round trip / 2.
   Over plain TCP and over mutual TLS (certificates made for the run), the two links interleaved
   round by round in one run.
3. The router's flood limits: its CPU with and without them while an authorised client floods, and
   what reaches a subscriber (:mod:`zswarm.bench.flood`).
4. Agent CPU with mutual TLS against plain TCP: ``paper-unicycle`` launched secure (the default) and
   ``--insecure``, alternately, each agent's CPU from /proc over the mission (``zswarm bench swarm``'s
   measure).
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.bench.tools import machine_line, write_results
from zswarm.protocol.messages import AgentState, RobotPose
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.runtime.arguments import OUT_FILE
from zswarm.scenarios.generate import ring_scenario

HELP = "one agent tick's cost vs neighbours; state latency over Zenoh vs a raw ping-pong"
EXTRAS = ()
COUNTS = (4, 16, 64, 256)

ECHO = textwrap.dedent("""
    import sys, threading
    from pathlib import Path
    from zswarm.protocol.messages import AgentState
    from zswarm.protocol.zenoh_session import ZenohSettings, open_session
    endpoint, link = sys.argv[1], sys.argv[2]
    certs = Path(sys.argv[3]) if len(sys.argv) > 3 else None
    done = threading.Event()
    with open_session(ZenohSettings(connect=(endpoint,), certs=certs, identity="robot-1" if certs else None)) as s:
        pub_state = s.declare_publisher(f"bench/{link}/pong/state", express=True)
        pub_raw = s.declare_publisher(f"bench/{link}/pong/raw", express=True)
        s.declare_subscriber(f"bench/{link}/ping/state",
                             lambda m: pub_state.put(AgentState.decode(m.payload.to_bytes()).encode()))
        s.declare_subscriber(f"bench/{link}/ping/raw", lambda m: pub_raw.put(m.payload.to_bytes()))
        s.declare_subscriber("bench/quit", lambda m: done.set())
        print("ready", flush=True)
        done.wait(120)
""")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--results", type=OUT_FILE, default=None, metavar="FILE",
                        help="write the figures and the machine as JSON to FILE (the repository keeps the file the "
                             "docs quote: experiments/results/bench-agent.json)")


def run(args: argparse.Namespace) -> int:
    return run_bench_agent(args.results)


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
            if out.state is None:  # (the core has its pose: it always states where it is)
                raise RuntimeError(f"the benchmark's agent shares no state at t = {now:g} s: {out.reason}")
            pub.put(out.state.encode())
            samples.append(time.perf_counter() - start)
    return statistics.median(samples) * 1e6


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def ping_latency(rounds: int = 2000, certs: Path | None = None) -> dict[str, tuple[float, float]]:
    """p50 and p99 one-way latency (us) of an AgentState (``tcp/state``) and of a raw 64-byte ping
    (``tcp/raw``), each through its own echo process; with ``certs`` also over mutual TLS (``tls/...``),
    every link and kind interleaved round by round."""
    links = {"tcp": f"tcp/127.0.0.1:{_port()}"}
    if certs is not None:
        links["tls"] = f"tls/127.0.0.1:{_port()}"
    settings = ZenohSettings(listen=tuple(links.values()), certs=certs, identity="router" if certs else None)
    kinds = [f"{link}/{k}" for link in links for k in ("state", "raw")]
    samples: dict[str, list[float]] = {k: [] for k in kinds}
    with open_session(settings) as session:
        echoes = [subprocess.Popen([sys.executable, "-c", ECHO, endpoint, link,
                                    *([str(certs)] if link == "tls" else [])], stdout=subprocess.PIPE, text=True)
                  for link, endpoint in links.items()]
        try:
            for echo in echoes:
                assert echo.stdout is not None and echo.stdout.readline().strip() == "ready"
            got = threading.Event()
            session.declare_subscriber("bench/*/pong/*", lambda m: got.set())
            pubs = {k: session.declare_publisher(f"bench/{k.split('/')[0]}/ping/{k.split('/')[1]}", express=True)
                    for k in kinds}
            state = AgentState(2, 1, 1.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, (0.0,)).encode()
            raw = bytes(64)
            time.sleep(0.5)
            for n in range(rounds + 50):
                if n == 50:  # warm-up done
                    samples = {k: [] for k in kinds}
                for kind in kinds:
                    got.clear()
                    start = time.perf_counter()
                    pubs[kind].put(state if kind.endswith("state") else raw)
                    if got.wait(1.0):
                        samples[kind].append((time.perf_counter() - start) / 2)
        finally:
            session.put("bench/quit", b"")
            for echo in echoes:
                echo.wait(10)
    return {k: (float(np.percentile(v, 50)) * 1e6, float(np.percentile(v, 99)) * 1e6) for k, v in samples.items()}


def agent_cpu(rounds: int = 2, duration: float = 12.0) -> dict[str, list[float]]:
    """Mean agent CPU (cores) of paper-unicycle launches, secure and ``--insecure`` alternately."""
    from zswarm.bench.swarm import measure_launch

    out: dict[str, list[float]] = {"secure": [], "insecure": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(rounds):
            for mode in ("secure", "insecure"):
                row = measure_launch("paper-unicycle", duration, Path(tmp) / f"{mode}{k}", insecure=mode == "insecure")
                out[mode].append(row["agent_cpu_mean"])
    return out


def run_bench_agent(results: Path | None = None) -> int:
    from zswarm.deploy.certs.make import make_certs

    print(machine_line())
    print(f"{'neighbours':>10} {'tick us (median)':>17}")
    ticks = {}
    for count in COUNTS:
        ticks[str(count)] = _tick_cost(count)
        print(f"{count:>10} {ticks[str(count)]:>17.0f}")
    from zswarm.bench.flood import flood_costs

    with tempfile.TemporaryDirectory() as tmp:
        certs = make_certs(Path(tmp), "bench", 2).directory
        lat = ping_latency(certs=certs)
        floods = flood_costs(certs)
    print("one-way latency over Zenoh (peer to peer, loopback, two processes), p50 / p99 us, interleaved:")
    for link, name in (("tcp", "plain TCP"), ("tls", "mutual TLS")):
        st, raw = lat[f"{link}/state"], lat[f"{link}/raw"]
        print(f"  {name:>10}: AgentState publish -> strict decode -> re-publish {st[0]:.0f} / {st[1]:.0f}; "
              f"raw 64-byte ping-pong {raw[0]:.0f} / {raw[1]:.0f}")
    print(f"  ratio p50 TLS / TCP: state {lat['tls/state'][0] / lat['tcp/state'][0]:.2f}, "
          f"raw {lat['tls/raw'][0] / lat['tcp/raw'][0]:.2f}; codec / raw (TCP) "
          f"{lat['tcp/state'][0] / lat['tcp/raw'][0]:.2f}")
    print("the router's flood limits (16 KiB, 1000 shares/s per client and key), one authorised client putting "
          "10,000 garbage shares/s, alternately with and without them:")
    for mode, label in (("limits", "with limits"), ("none", "without")):
        rows = floods[mode]
        print(f"  {label:>11}: router CPU " + ", ".join(f"{100 * r['router_cores']:.1f}" for r in rows)
              + " % of a core; delivered " + ", ".join(f"{100 * r['delivered']:.1f}" for r in rows) + " % of the puts")
    cpu = agent_cpu()
    print("agent CPU, paper-unicycle launches (4 agents, via the router), alternately secure and --insecure, "
          "% of a core per agent:")
    for mode in ("secure", "insecure"):
        print(f"  {mode:>9}: " + ", ".join(f"{100 * x:.1f}" for x in cpu[mode] if x is not None))
    sec, ins = np.mean([x for x in cpu["secure"] if x]), np.mean([x for x in cpu["insecure"] if x])
    print(f"  ratio secure / insecure: {sec / ins:.2f}")
    if results is not None:
        write_results(results, {"benchmark": "zswarm bench agent", "tick_us": ticks,
                                "latency_us": {k: list(v) for k, v in lat.items()}, "floods": floods,
                                "agent_cpu": cpu})
        print(f"results: {results}")
    return 0
