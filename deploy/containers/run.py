"""The swarm as containers, for real: ``deploy/zswarm-pod.yaml`` under ``podman play kube``, then faults and checks.

One run, on the mission's clock (its start epoch read from the mission container's log):

1. t in [10, 20) s: every agent in its own container, the formation converges (judged from the world's truth);
2. t = 20 s: ``podman kill --signal KILL`` of agent 2's container: its axes' watchdog stops robot 2 (the world's
   truth records the trip), the other three keep their sub-formation;
3. t = 28 s: ``podman stop`` of agent 4's container: SIGTERM, wheels to zero, axes IDLE, exit 0 (its log says
   so), no watchdog trip for robot 4;
4. then the HEALTHCHECK: ``podman healthcheck run`` healthy for a running agent, unhealthy once it is paused
   (``podman pause``) and once it is stopped with SIGSTOP;
5. the world stopped, its results copied out of its container (``podman cp``), everything the run made removed
   (the pod, its containers and volumes), also on failure.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from zswarm.deploy.containers.kube import COMPOSE, POD
from zswarm.deploy.containers.podman import ContainerError, Podman
from zswarm.mission.clock import MissionClock

POD_NAME = "zswarm"
KILL_AT, STOP_AT, HEALTH_AT = 20.0, 28.0, 30.0
COMPOSE_UNTIL = 15.0  # mission s the compose file's run lasts: converged from t = 10 s


def _name(container: str) -> str:
    return f"{POD_NAME}-{container}"


def _compose_name(service: str) -> str:
    return f"{POD_NAME}_{service}_1"  # podman-compose's names


def mission_clock(podman: Podman, timeout: float = 120.0, name: Callable[[str], str] = _name) -> MissionClock:
    """The mission's clock, as the mission container announced it (``... starts at epoch E, time scale S``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        logs = podman("logs", name("mission"), check=False)
        found = re.search(r"starts at epoch ([0-9.]+), time scale ([0-9.e+-]+)", logs.stdout + logs.stderr)
        if found:
            return MissionClock(float(found.group(1)), float(found.group(2)))
        if not _state(podman, name("mission"))["Running"]:
            raise ContainerError(f"the mission container exited: {(logs.stdout + logs.stderr).strip()[-600:]}")
        time.sleep(0.5)
    raise TimeoutError(f"the mission container announced no start epoch in {timeout:g} s")


def wait_until(clock: MissionClock, t: float) -> None:
    """Until mission time ``t``."""
    time.sleep(max(0.0, clock.unix(t) - time.time()))


def health(podman: Podman, container: str) -> bool:
    return podman("healthcheck", "run", _name(container), check=False, timeout=30.0).returncode == 0


def _state(podman: Podman, full_name: str) -> dict[str, Any]:
    return json.loads(podman("inspect", full_name, "--format", "{{json .State}}").stdout)


def state(podman: Podman, container: str) -> dict[str, Any]:
    return _state(podman, _name(container))


def run_pod(podman: Podman, out: Path) -> dict[str, Any]:
    """Play the pod, run the timeline, collect what the checks need; the pod is always removed."""
    facts: dict[str, Any] = {"health": {}}
    # no network but the pod's loopback: Zenoh on 127.0.0.1 and each robot's loopback CAN bus, no route off
    podman.timed("play kube", "play", "kube", "--network", "none", str(POD), timeout=300.0)
    try:
        clock = mission_clock(podman)
        facts.update(epoch=clock.epoch, kill_at=KILL_AT, stop_at=STOP_AT)
        wait_until(clock, KILL_AT)
        podman("kill", "--signal", "KILL", _name("agent2"))
        facts["killed_at"] = clock.now()
        wait_until(clock, STOP_AT)
        start = time.monotonic()
        podman("stop", "--time", "10", _name("agent4"))
        facts["stop_s"] = time.monotonic() - start
        facts["stopped_at"] = clock.now()
        facts["agent4_state"] = state(podman, "agent4")
        logs = podman("logs", _name("agent4"))
        facts["agent4_log"] = (logs.stdout + logs.stderr)[-4000:]  # (its log lines are the container's stderr)
        facts["agent2_state"] = state(podman, "agent2")
        wait_until(clock, HEALTH_AT)
        facts["health"]["agent1 running"] = health(podman, "agent1")
        facts["health"]["world running"] = health(podman, "world")
        podman("pause", _name("agent1"))
        facts["health"]["agent1 paused"] = health(podman, "agent1")
        podman("unpause", _name("agent1"))
        podman("kill", "--signal", "STOP", _name("agent3"))
        time.sleep(4.0)  # the health file ages past its 3 s
        facts["health"]["agent3 SIGSTOP"] = health(podman, "agent3")
        podman("kill", "--signal", "CONT", _name("agent3"))
        podman("stop", "--time", "20", _name("world"))  # the world closes its truth record
        shutil.rmtree(out / "results", ignore_errors=True)
        (out / "results").mkdir(parents=True)
        podman("cp", f"{_name('world')}:/results/.", str(out / "results"))
        facts["end"] = clock.now()
    finally:
        podman.timed("remove", "play", "kube", "--down", str(POD), check=False, timeout=300.0)
        podman("pod", "rm", "--force", "--ignore", POD_NAME, check=False)
        podman("volume", "prune", "--force", check=False)
    return facts


def run_compose(podman: Podman, out: Path) -> dict[str, Any]:
    """The compose file itself under podman-compose (the same topology, not rendered): up, converge, results, down."""
    tool = [str(Path(sys.executable).with_name("podman-compose")), "--in-pod", "false", "-f", str(COMPOSE)]

    def compose(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([*tool, *args], env=podman.env, capture_output=True, text=True, timeout=300)

    start = time.monotonic()
    up = compose("up", "-d")
    podman.steps["compose up"] = time.monotonic() - start
    try:
        if up.returncode != 0:
            raise ContainerError(f"podman-compose up failed: {up.stderr.strip()[-600:]}")
        clock = mission_clock(podman, name=_compose_name)
        wait_until(clock, COMPOSE_UNTIL)
        podman("stop", "--time", "20", _compose_name("world"))
        shutil.rmtree(out / "compose-results", ignore_errors=True)
        (out / "compose-results").mkdir(parents=True)
        podman("cp", f"{_compose_name('world')}:/results/.", str(out / "compose-results"))
        return {"epoch": clock.epoch, "until": COMPOSE_UNTIL}
    finally:
        start = time.monotonic()
        compose("down", "--volumes")
        podman.steps["compose down"] = time.monotonic() - start
