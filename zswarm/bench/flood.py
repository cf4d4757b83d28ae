"""What the router's flood limits cost, and what they keep out (``zswarm bench agent`` runs it).

A router (its own process, mutual TLS, the swarm's access control) with and without the flood limits
of :func:`zswarm.protocol.access.flood_limits`, alternately: one authorised client (``robot-1``) puts
10,000 small garbage messages a second on its own share key (the limits' rate-limited kind; states are not:
:mod:`zswarm.protocol.access`) for a few seconds while a recorder subscribes. Reported per configuration:
the router's CPU (from /proc, all threads) per second of flood, and how many of the puts reached the subscriber.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

from zswarm.deploy.launch.cpu import cpu_seconds
from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.zenoh_session import ZenohSettings, open_session

ROUTER = textwrap.dedent("""
    import sys, threading
    from pathlib import Path
    from zswarm.protocol.zenoh_session import ZenohSettings, open_session
    settings = ZenohSettings(mode="router", listen=(sys.argv[1],), certs=Path(sys.argv[2]), identity="router",
                             access=("flood", 2), flood_limits=sys.argv[3] == "limits")
    with open_session(settings):
        print("ready", flush=True)
        sys.stdin.read()
""")


def flood_through(certs: Path, limits: bool, rate: float = 10_000.0, seconds: float = 4.0) -> dict[str, float]:
    """One router, one flood: the router's CPU cores over the flood, and the share of puts delivered."""
    endpoint = f"tls/127.0.0.1:{free_port()}"
    keys = KeySpace("flood")
    router = subprocess.Popen([sys.executable, "-c", ROUTER, endpoint, str(certs), "limits" if limits else "none"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert router.stdout is not None and router.stdout.readline().strip() == "ready"
        heard = [0]
        lock = threading.Lock()

        def on_sample(_sample: object) -> None:
            with lock:
                heard[0] += 1

        def client(identity: str) -> ZenohSettings:
            return ZenohSettings(mode="client", connect=(endpoint,), certs=certs, identity=identity)

        with open_session(client("recorder")) as rec, open_session(client("robot-1")) as agent:
            rec.declare_subscriber(keys.share(1), on_sample)
            pub = agent.declare_publisher(keys.share(1))
            time.sleep(0.5)
            payload, puts = b"\x00garbage" * 8, 0
            cpu0, start = cpu_seconds(router.pid) or 0.0, time.monotonic()
            while (elapsed := time.monotonic() - start) < seconds:
                for _ in range(50):
                    pub.put(payload)
                    puts += 1
                ahead = puts / rate - elapsed
                if ahead > 0:
                    time.sleep(ahead)
            time.sleep(0.3)
            cpu = (cpu_seconds(router.pid) or 0.0) - cpu0
            wall = time.monotonic() - start
        return {"router_cores": cpu / wall, "delivered": heard[0] / max(puts, 1), "puts": float(puts)}
    finally:
        if router.stdin is not None:
            router.stdin.close()
        router.wait(20)


def flood_costs(certs: Path, rounds: int = 2) -> dict[str, list[dict[str, float]]]:
    out: dict[str, list[dict[str, float]]] = {"limits": [], "none": []}
    for _ in range(rounds):
        for mode in out:
            out[mode].append(flood_through(certs, mode == "limits"))
    return out
