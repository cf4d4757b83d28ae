"""A secure launch (the default: mutual TLS, the router's access control) against an insider: a process
holding agent 2's own certificate, which the router lets speak for robot 2.

- Replay: states of agent 2 captured early in the run and put again later, unchanged. The agents drop
  them as older than what they hold (counted ``old-state``), and the formation does not notice.
- Flood: 10,000 puts a second for 10 s on agent 2's keys -- garbage, and 64 KiB payloads. The router
  passes none of the large ones and at most ``MAX_SHARE_RATE`` a second of its shares; its states reach the
  others in robot 2's own queue, where they displace only robot 2's states. The other agents keep their ticks
  (under 1 % missed, on a machine that kept the world on time) and count what reached them.

Judged from the world's ground truth and the agents' exit summaries.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from zswarm.deploy.certs.make import make_certs
from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.access import MAX_PAYLOAD
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import AgentState
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.scenarios.loader import load_scenario

DURATION = 16.0
ATTACK_FROM, ATTACK_FOR = 4.0, 10.0  # the flood's 10 s
REPLAY_DURATION, REPLAY_FOR = 11.0, 5.0


def _insider(tmp_path: Path, name: str, attack: Callable[..., dict], duration: float = DURATION) -> tuple[dict, dict]:
    """Run a secure launch; once its mission has run ATTACK_FROM s, ``attack(session, keys, captured)`` runs
    with agent 2's identity. Returns the launch summary and what the attack reports."""
    scenario = load_scenario("paper-unicycle")
    certs = make_certs(tmp_path / "certs", "launch", scenario.n_robots).directory
    port = free_port()
    options = LaunchOptions(out=tmp_path / "run", duration=duration, progress=False, reference=False,
                            router_port=port, swarm=name, certs=certs)
    keys = KeySpace(name)
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(summary=launch(scenario, options)))
    runner.start()
    report: dict = {}
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                cm = open_session(ZenohSettings(mode="client", connect=(f"tls/127.0.0.1:{port}",), certs=certs,
                                                identity="robot-2"))
                session = cm.__enter__()
                break
            except Exception:  # the router is not up yet
                time.sleep(0.2)
        else:
            pytest.fail("could not join the launch's router as robot-2")
        try:
            captured: list[tuple[float, bytes]] = []
            lock = threading.Lock()

            def on_state(sample) -> None:
                raw = sample.payload.to_bytes()
                with lock:
                    captured.append((AgentState.decode(raw, robot_id=2).mission_time, raw))

            sub = session.declare_subscriber(keys.state(2), on_state)
            while time.monotonic() < deadline:
                with lock:
                    if captured and captured[-1][0] >= ATTACK_FROM:
                        break
                time.sleep(0.05)
            sub.undeclare()
            with lock:
                report = attack(session, keys, list(captured))
        finally:
            cm.__exit__(None, None, None)
    finally:
        runner.join(120)
    return result["summary"], report


def _healthy(summary: dict) -> None:
    assert all(codes == [0] for codes in summary["exit_codes"].values()), summary["exit_codes"]
    assert summary["crashes"] == [] and summary["contacts"] == []
    assert summary["zenoh"]["security"].startswith("mutual TLS")


def test_replayed_states_of_an_authorised_agent_are_dropped_by_the_others(tmp_path: Path) -> None:
    def replay(session, keys: KeySpace, captured: list[tuple[float, bytes]]) -> dict:
        early = [raw for t, raw in captured if t < ATTACK_FROM - 1.0]
        assert len(early) > 50, len(early)
        puts = 0
        end = time.monotonic() + REPLAY_FOR
        while time.monotonic() < end:
            for raw in early:
                session.put(keys.state(2), raw)
                session.put(keys.share(2), raw)
                puts += 2
                time.sleep(0.004)
                if time.monotonic() >= end:
                    break
        return {"puts": puts}

    summary, report = _insider(tmp_path, "replay", replay, REPLAY_DURATION)
    _healthy(summary)
    for rid in ("1", "3", "4"):
        dropped = summary["agents"][rid]["dropped"]
        assert dropped.get("old-state", 0) > 0.9 * report["puts"] / 2, (rid, dropped)  # (half were shares)
    assert summary["final_formation_error"] < 0.05, summary["final_formation_error"]
    print(f"replayed {report['puts']}; dropped as old: "
          f"{ {r: a['dropped'].get('old-state') for r, a in summary['agents'].items()} }")


def test_a_flood_from_an_authorised_agent_leaves_the_others_on_time(tmp_path: Path,
                                                                   on_a_machine_that_kept_time) -> None:
    rate, big = 10_000, bytes(64 * 1024)
    assert len(big) > MAX_PAYLOAD

    def flood(session, keys: KeySpace, captured: list[tuple[float, bytes]]) -> dict:
        rng = np.random.default_rng(7)
        garbage = [rng.bytes(int(n)) for n in rng.integers(1, 200, 64)]
        pubs = [session.declare_publisher(keys.state(2)), session.declare_publisher(keys.share(2))]
        puts = large = 0
        start = time.monotonic()
        while (elapsed := time.monotonic() - start) < ATTACK_FOR:
            for _ in range(100):  # a batch, then catch up with the rate
                payload = big if puts % 10 == 0 else garbage[puts % len(garbage)]
                large += payload is big
                pubs[puts % 2].put(payload)
                puts += 1
            ahead = puts / rate - elapsed
            if ahead > 0:
                time.sleep(ahead)
        return {"puts": puts, "large": large, "seconds": time.monotonic() - start}

    # the agents' timing is what is judged: a run in which the machine itself lost time (its witness, the world,
    # which no flood reaches, overran) measures the machine and is run once more (CI, 2026-12-19: the world
    # 6.3 % of its steps late and every agent over 1 % of its ticks, the worst 10.3 %; this guest's hypervisor
    # takes CPU back under load)
    summary, report = on_a_machine_that_kept_time(lambda k: _insider(tmp_path / f"try{k}", "flood", flood),
                                                  lambda result: result[0], "the flood test's launch")
    _healthy(summary)
    assert report["puts"] >= 0.9 * rate * ATTACK_FOR, report  # the flood ran at its rate
    for rid in ("1", "3", "4"):
        a = summary["agents"][rid]
        assert a["missed_ticks"] < 0.01 * a["ticks"], (rid, a)
        assert a["dropped"].get("state", 0) > 0, (rid, a["dropped"])  # garbage reached it and was counted
    print(f"flood {report}; dropped per agent: { {r: a['dropped'] for r, a in summary['agents'].items()} }")
