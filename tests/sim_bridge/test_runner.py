"""The real-time runner: drift-free pacing, poses out over Zenoh, CAN in, clean shutdown on SIGINT."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from zswarm.deploy.launch.processes import free_port
from zswarm.mission.clock import MissionClock
from zswarm.protocol.canbus import open_bus, to_message
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import RobotPose, WorldDiagnostics
from zswarm.protocol.odrive import SetAxisState, SetControllerMode, SetInputVel
from zswarm.protocol.odrive_enums import AxisState
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.runtime.pacer import Pacer
from zswarm.scenarios.loader import load_scenario
from zswarm.sim_bridge.runner import SimOptions, run_sim
from zswarm.sim_bridge.view import LiveView
from zswarm.sim_bridge.world import World

REPO = Path(__file__).resolve().parents[2]


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt * 1.03 + 0.0004  # a sleep that always oversleeps a little


def test_pacer_keeps_absolute_deadlines_without_drift() -> None:
    clock = FakeClock()
    pacer = Pacer(0.005, clock=clock, sleep=clock.sleep)
    for _ in range(2000):
        clock.t += 0.001  # the work of one step
        pacer.wait()
    # after 10 s of steps the clock is within one step of the 2000th deadline: no accumulated error
    assert abs(clock.t - (100.0 + 2000 * 0.005)) < 0.005
    assert pacer.overruns == 0
    clock.t += 0.02  # a 20 ms stall
    pacer.wait()
    assert pacer.overruns == 1


def test_a_pacer_can_start_its_steps_at_a_phase() -> None:
    clock = FakeClock()
    clock.sleep = lambda dt: setattr(clock, "t", clock.t + dt)  # an exact sleep
    pacer = Pacer(0.02, clock=clock, sleep=clock.sleep, first=0.013)
    pacer.wait()
    assert clock.t == pytest.approx(100.013, abs=1e-12)
    pacer.wait()
    assert clock.t == pytest.approx(100.033, abs=1e-12)
    assert Pacer(0.02, clock=clock, first=0.045).deadline(1) == pytest.approx(clock.t + 0.005, abs=1e-12)
    assert Pacer(0.02, clock=clock).deadline(1) == pytest.approx(clock.t + 0.02, abs=1e-12)


def test_a_freeze_is_recorded_once_as_a_stall_with_its_length() -> None:
    clock = FakeClock()
    pacer = Pacer(0.005, clock=clock, sleep=clock.sleep)
    for _ in range(100):
        pacer.wait()
    clock.t += 0.05  # late, but under the 0.1 s stall threshold
    for _ in range(100):
        pacer.wait()
    assert pacer.stalls == []
    frozen_at = clock.t - pacer.start
    clock.t += 0.3  # the machine froze
    for _ in range(200):  # the catch-up steps are late too, but belong to the same stall
        pacer.wait()
    assert len(pacer.stalls) == 1
    since, late = pacer.stalls[0]
    assert abs(since - frozen_at) < 0.006 and 0.29 < late < 0.31


def test_poses_go_out_over_zenoh_and_can_commands_drive_the_robots(virtual_can) -> None:
    port = free_port()
    scenario = load_scenario("paper-unicycle")
    keys = KeySpace("simtest")
    options = SimOptions(duration=1.3, swarm="simtest")
    poses: dict[int, list[RobotPose]] = {i: [] for i in range(1, 5)}
    diags: list[WorldDiagnostics] = []
    result: dict = {}
    ctrl = open_bus(virtual_can, 4)  # robot 4 has a clear path ahead
    try:
        with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as sub_session:
            sub_session.declare_subscriber(
                keys.wildcard("pose"),
                lambda s: poses[keys.robot_id_of(str(s.key_expr), "pose")].append(
                    RobotPose.decode(s.payload.to_bytes())))
            sub_session.declare_subscriber(keys.world_diag, lambda s: diags.append(
                WorldDiagnostics.decode(s.payload.to_bytes())))
            enable = (SetControllerMode(0), SetControllerMode(1), SetAxisState(0, AxisState.CLOSED_LOOP_CONTROL),
                      SetAxisState(1, AxisState.CLOSED_LOOP_CONTROL))

            def feeder() -> None:  # (a virtual bus drops frames sent before the world opens its end)
                start = time.monotonic()
                while not options.stop.is_set():
                    if time.monotonic() - start < 0.5:
                        for f in enable:
                            ctrl.send(to_message(f))
                    ctrl.send(to_message(SetInputVel(0, 1.0)))
                    ctrl.send(to_message(SetInputVel(1, -1.0)))
                    time.sleep(0.02)

            runner = threading.Thread(target=lambda: result.update(vars(run_sim(
                scenario, virtual_can, ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",)), options))))
            feed = threading.Thread(target=feeder, daemon=True)
            runner.start()
            feed.start()
            runner.join(20)
            options.stop.set()
            feed.join(2)  # the feeder sees the stop before its bus is shut down
    finally:
        ctrl.shutdown()
    assert result["mission_time"] >= 1.3
    for rid, got in poses.items():
        assert len(got) >= 100, f"robot {rid}: {len(got)} poses in 1.3 s at 100 Hz"
        assert all(p.robot_id == rid for p in got)
        stamps = [p.stamp for p in got]
        assert stamps == sorted(stamps)
    moved = poses[4][-1].x - poses[4][0].x
    assert moved > 0.1  # robot 4 drove forward at 2 pi * 0.05 = 0.31 m/s
    assert abs(poses[1][-1].x - poses[1][0].x) < 1e-12  # robot 1 was never enabled
    assert result["can"]["robot4"]["received"] > 0
    assert len(diags) == 1 and diags[0].contacts == 0  # once a second of steps


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_zswarm_sim_stops_cleanly_on_a_signal(sig) -> None:
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "zswarm.cli", "sim", "paper-unicycle", "--duration", "60", "--can-interface",
         "virtual", "--zenoh-listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        deadline = time.monotonic() + 30
        assert proc.stderr is not None
        for line in proc.stderr:
            if "t=1.0 s" in line or time.monotonic() > deadline:
                break
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    summary = json.loads(out.strip().splitlines()[-1])
    assert 1.0 <= summary["mission_time"] < 30 and summary["contacts"] == []


def test_the_live_view_draws_robots_and_the_desired_formation_headless() -> None:
    world = World(load_scenario("paper-unicycle"))
    view = LiveView(world, interactive=False)
    view.update()
    assert len(view.ax.patches) >= 4 + 4  # four bodies, four heading arrows
    assert view.ax.get_title().startswith("t = 0.00 s")


def test_a_second_signal_inside_the_first_handler_cannot_deadlock() -> None:
    from zswarm.runtime.lifecycle import install_signal_handlers

    class Reentrant(threading.Event):
        calls = 0

        def set(self) -> None:
            Reentrant.calls += 1
            os.kill(os.getpid(), signal.SIGTERM)  # lands while we are inside set()
            time.sleep(0.01)  # the nested handler runs at a bytecode boundary here
            super().set()

    old = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    stop = Reentrant()
    try:
        install_signal_handlers(stop)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
    finally:
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])
    assert stop.is_set() and Reentrant.calls == 1


def test_a_mission_pacer_on_a_grid_reads_the_mission_clock_as_it_starts() -> None:
    """Steps due at k * period + phase of the mission clock, read as the pacer starts: however long the
    caller's setup took after it last read the clock."""
    from zswarm.runtime.pacer import mission_pacer

    clock = FakeClock()
    clock.sleep = lambda dt: setattr(clock, "t", clock.t + dt)  # an exact sleep

    def mission() -> float:
        return clock.t - 93.0  # mission time 7 s in

    clock.t += 0.0137  # the caller's setup: ~14 ms since it last looked at the clock
    pacer = mission_pacer(0.02, grid=(0.003, mission), clock=clock, sleep=clock.sleep)
    for k in range(1, 4):
        pacer.wait()
        assert mission() == pytest.approx(7.023 + 0.02 * (k - 1), abs=1e-9)  # 7.0137 -> the next instant 7.023


def test_the_world_starts_on_the_mission_grid_one_step_before_its_first_deadline() -> None:
    from zswarm.sim_bridge.runner import _start_on_grid

    world = World(load_scenario("paper-unicycle"))
    clock = MissionClock(time.time() - 7.0137)  # mission time 7.0137 s: between two 5 ms steps
    pacer = _start_on_grid(world, clock)
    first = world.time + world.dt  # what the first step publishes, at its deadline
    assert first == pytest.approx(round(first / world.dt) * world.dt, abs=1e-9)  # on the step grid
    assert 7.0137 < first <= 7.0137 + world.dt + 0.5  # the next instant after the start (+ a liveness bound)
    assert pacer.k == 0 and pacer.deadline(1) > pacer.start  # (its deadlines, from the same reading)


def test_a_heartbeat_reports_a_command_that_came_during_the_step_before_it(virtual_can) -> None:
    """An axis told IDLE a little before a heartbeat is due says IDLE in that heartbeat (and CLOSED_LOOP once
    enabled again): the world takes the commands that came during a step before it sends the step's heartbeats.
    Each command goes out from 2 ms before the step instant of the next heartbeat, inside the world's wait for that
    instant (a step is 5 ms; the world's steps fall on its mission clock's grid, given here). A trial counts only
    where its last frame went out at least 0.5 ms before the instant and the world sent that heartbeat within the
    step after it (a command sent late, or a world a step late, would make the trial say nothing). The order
    before (commands taken before the step) failed every trial here unless the world came to that step more
    than 3 ms late."""
    from zswarm.protocol.canbus import recv_frame
    from zswarm.protocol.odrive import ClearErrors, Heartbeat

    port = free_port()
    epoch = time.time() + 0.3
    options = SimOptions(duration=30.0, swarm="hbtest", start_epoch=epoch)
    dt = 1.0 / options.rate
    ctrl = open_bus(virtual_can, 1)
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(vars(run_sim(
        load_scenario("paper-unicycle"), virtual_can, ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",)), options))))
    fed = [0.0]

    def heartbeats(until: float) -> list[tuple[int, float, int]]:
        """(step, s after its instant, state) of axis 0's heartbeats until then, the watchdogs fed meanwhile."""
        out = []
        while (now := time.time()) < until:
            if now - fed[0] > 0.02:
                fed[0] = now
                for node in (0, 1):
                    ctrl.send(to_message(SetInputVel(node, 0.0)))
            got = recv_frame(ctrl)
            if got is None:
                time.sleep(0.0002)
            elif isinstance(got[0], Heartbeat) and got[0].node_id == 0:
                step = math.floor((got[1] - epoch) / dt + 1e-6)  # (sent at or after its step's instant)
                out.append((step, got[1] - (epoch + step * dt), int(got[0].axis_state)))
        return out

    trials: list[tuple[AxisState, int, tuple[int, float, int]]] = []
    try:
        runner.start()
        seen = heartbeats(epoch + 1.0)
        assert len(seen) >= 5, f"the world sent {len(seen)} heartbeats of axis 0 in its first 0.7 s"
        state, attempts = AxisState.CLOSED_LOOP_CONTROL, 0
        while len(trials) < 8 and attempts < 30:
            attempts += 1
            seen = seen or heartbeats(time.time() + 0.3)
            assert seen, "no heartbeat of axis 0 in 0.3 s"
            due = seen[-1][0] + 3 * round(0.1 / dt)  # three heartbeats on
            seen = heartbeats(epoch + due * dt - 0.002)
            frames = [ClearErrors(0), ClearErrors(1), SetControllerMode(0), SetControllerMode(1)] * (
                state == AxisState.CLOSED_LOOP_CONTROL)
            for f in [*frames, SetAxisState(0, state), SetAxisState(1, state)]:
                ctrl.send(to_message(f))
            sent = time.time()  # (the last frame's send: all of them before the instant, or the trial is void)
            seen = heartbeats(epoch + due * dt + 0.05)
            first = seen[0] if seen else None
            if sent < epoch + due * dt - 0.0005 and first is not None and first[0] == due:
                trials.append((state, due, first))
            state = AxisState.IDLE if state == AxisState.CLOSED_LOOP_CONTROL else AxisState.CLOSED_LOOP_CONTROL
    finally:
        options.stop.set()
        runner.join(10)
        ctrl.shutdown()
    assert not runner.is_alive() and result, "the world did not stop"
    assert len(trials) >= 4, f"only {len(trials)} of {attempts} trials sent in time (a loaded machine)"
    for state, due, (_, late, said) in trials:
        assert said == int(state), f"told {state.name} before step {due}: its heartbeat ({late * 1e3:.2f} ms " \
                                   f"after the instant) said {AxisState(said).name}"
