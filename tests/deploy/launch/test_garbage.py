"""Garbage on every key of a running launch moves no robot (the plausibility checks of issue 13).

A local client joins a ``paper-unicycle`` launch's router, keeps copies of what it observes on every
key (four states, four poses, four agent diagnostics, the world's, the mission), and once the formation
has converged puts mutated copies back for 10 s: bit flips, truncation, extension, NaN, infinities,
1e30 and -3e38 written at float offsets, random bytes, stale copies -- at least 10,000 puts over every
key, seeded. Judged on the world's own ground truth (``truth.npy``, written locally, never over the
network) and the world's own contact log: no contact, every process survives, and the shape error stays
under 0.05 m, outside only what the machine itself did (world loop stalls it measured on its clock).
"""

from __future__ import annotations

import contextlib
import struct
import threading
import time
from collections import defaultdict

import numpy as np
import pytest

from zswarm.analysis.disturbances import judge
from zswarm.analysis.metrics import formation_errors
from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.deploy.launch.processes import free_port
from zswarm.errors import ProtocolError
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import RobotPose
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.scenarios.loader import load_scenario
from zswarm.sim_bridge.truth import read_truth

DURATION = 16.0
ATTACK_FROM, ATTACK_FOR = 4.0, 10.0  # mission s: paper-unicycle settles at about 2.7 s
PUTS = 10_000
SPECIALS = [float("nan"), float("inf"), float("-inf"), 1e30, -3e38]


class Fuzzer:
    """Observes every key of a swarm, then puts mutated copies of what it saw."""

    def __init__(self, session, keys: KeySpace, seed: int) -> None:
        self.session, self.keys = session, keys
        self.rng = np.random.default_rng(seed)
        self.seen: dict[str, list[bytes]] = defaultdict(list)
        self.latest_stamp = -np.inf
        self.lock = threading.Lock()
        self.puts = defaultdict(int)
        self.frozen = False  # once the attack starts, only genuine copies from before it are mutated
        self._sub = session.declare_subscriber(keys.everything, self._observe)

    def _observe(self, sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        with self.lock:
            if self.frozen:
                return
            copies = self.seen[key]
            copies.append(payload)
            if len(copies) > 64:
                del copies[: len(copies) - 64]
        if "/robot/" in key:
            with contextlib.suppress(ProtocolError):  # garbage of ours comes back too
                self.latest_stamp = max(self.latest_stamp, RobotPose.decode(payload).stamp)

    def mutate(self, raw: bytes, copies: list[bytes]) -> bytes:
        rng, data = self.rng, bytearray(raw)
        kind = rng.integers(7)
        if kind == 0 and data:  # bit flips
            for _ in range(rng.integers(1, 4)):
                i = rng.integers(len(data))
                data[i] ^= 1 << int(rng.integers(8))
        elif kind == 1 and data:  # truncation
            data = data[: rng.integers(len(data))]
        elif kind == 2:  # extension
            data += rng.bytes(int(rng.integers(1, 16)))
        elif kind in (3, 4) and len(data) >= 12:  # a special value at a float offset
            at = int(rng.integers(4, len(data) - 7))
            data[at : at + 8] = struct.pack("<d", SPECIALS[rng.integers(len(SPECIALS))])
        elif kind == 5:  # random bytes of the same length
            data = bytearray(rng.bytes(len(data)))
        else:  # a stale copy, unchanged
            data = bytearray(copies[rng.integers(len(copies))])
        return bytes(data)

    def attack(self, puts: int, seconds: float) -> None:
        with self.lock:
            self.frozen = True
            seen = {k: v for k, v in self.seen.items() if v}
        keys = sorted(seen)
        assert len(keys) >= 14, f"only {len(keys)} keys observed: {keys}"
        period = seconds / puts
        start = time.monotonic()
        for k in range(puts):
            key = keys[k % len(keys)]
            copies = seen[key]
            raw = copies[self.rng.integers(len(copies))]
            self.session.put(key, self.mutate(raw, copies))
            self.puts[key] += 1
            delay = start + (k + 1) * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def close(self) -> None:
        self._sub.undeclare()


def _truth_errors(scenario, out) -> tuple[np.ndarray, np.ndarray]:
    rows = read_truth(out).rows.reshape(-1, scenario.n_robots)  # one row per robot at every publication
    t = rows["t"][:, 0]
    q = np.stack([rows["x"], rows["y"]], axis=-1)
    eta = np.array([scenario.schedule.eta_at(scenario.eta0, scenario.gamma, float(x))[0] for x in t])
    return t, formation_errors(scenario, q, eta.reshape(len(t), -1))


@pytest.mark.parametrize("seed", [1, 2])
def test_garbage_on_every_key_moves_no_robot(tmp_path, seed: int) -> None:
    scenario = load_scenario("paper-unicycle")
    port = free_port()
    options = LaunchOptions(out=tmp_path, duration=DURATION, progress=False, reference=False, router_port=port,
                            insecure=True,  # (plausibility under test, not identity: the stranger may speak)
                            swarm=f"fuzz{seed}")
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(summary=launch(scenario, options)))
    runner.start()
    fuzzer = None
    try:
        deadline = time.monotonic() + 60
        while fuzzer is None and time.monotonic() < deadline:
            try:
                session_cm = open_session(ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",)))
                session = session_cm.__enter__()
            except Exception:  # the router is not up yet
                time.sleep(0.2)
                continue
            fuzzer = Fuzzer(session, KeySpace(options.swarm), seed)
        assert fuzzer is not None, "could not join the launch's router"
        while fuzzer.latest_stamp < ATTACK_FROM and time.monotonic() < deadline:
            time.sleep(0.05)
        fuzzer.attack(PUTS, ATTACK_FOR)
    finally:
        if fuzzer is not None:
            fuzzer.close()
            session_cm.__exit__(None, None, None)
        runner.join(120)
    summary = result["summary"]
    assert sum(fuzzer.puts.values()) >= PUTS and len(fuzzer.puts) >= 14
    assert all(codes == [0] for codes in summary["exit_codes"].values()), summary["exit_codes"]
    assert summary["crashes"] == []
    for rid, a in summary["agents"].items():  # every agent kept time under the load (at most 5 % missed)
        assert a["source"] == "exit summary" and a["missed_ticks"] <= 0.05 * a["ticks"], (rid, a)
        assert a["dropped"].get("implausible-pose", 0) > 0, (rid, a)  # garbage reached it and was refused
    assert summary["contacts"] == []  # from the world's own summary, not from the network
    t, e = _truth_errors(scenario, tmp_path)
    keep = t <= DURATION  # the world runs a second longer than the agents, which stop their wheels at the end
    t, e = t[keep], e[keep]
    j = judge(t, e, summary["disturbances"], after=ATTACK_FROM, bound=0.05)  # machine evidence only
    assert j.undisturbed_time > 6.0, f"the machine disturbed the window: {j}"
    print(f"seed {seed}: {j}; puts {sum(fuzzer.puts.values())}")
    assert j.max_error < 0.05, f"seed {seed}: {j}"
