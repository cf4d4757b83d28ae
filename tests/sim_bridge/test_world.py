"""The pymunk world over the virtual CAN bus: kinematics (14), idle, watchdog, contacts, feedback frames."""

from __future__ import annotations

import dataclasses
import math
import os
import select
import time

import can
import numpy as np
import pytest

from zswarm.mission.clock import MissionClock
from zswarm.protocol.canbus import CanConfig, from_message, open_bus, to_message
from zswarm.protocol.odrive import (
    ClearErrors,
    EncoderEstimates,
    Heartbeat,
    SetAxisState,
    SetControllerMode,
    SetInputVel,
    database,
)
from zswarm.protocol.odrive_enums import AxisError, AxisState
from zswarm.scenarios.loader import load_scenario
from zswarm.sim_bridge.can_side import ReadablePorts, RobotCanPort
from zswarm.sim_bridge.world import World

TWO_PI = 2 * math.pi


class Rig:
    """A world with every robot's bus, plus a controller-side bus per robot (what an agent would hold)."""

    def __init__(self, scenario, config: CanConfig) -> None:
        self.world = World(scenario)
        self.ports = [RobotCanPort(r, open_bus(config, r.id)) for r in self.world.robots]
        self.ctrl = [open_bus(config, r.id) for r in self.world.robots]

    def send(self, robot_id: int, *frames) -> None:
        for f in frames:
            self.ctrl[robot_id - 1].send(to_message(f))

    def enable(self, robot_id: int) -> None:
        r = self.world.robot(robot_id)
        for ax in (r.right, r.left):
            self.send(robot_id, SetControllerMode(ax.node_id), SetAxisState(ax.node_id, AxisState.CLOSED_LOOP_CONTROL))

    def drive(self, robot_id: int, omega_right: float, omega_left: float) -> None:
        r = self.world.robot(robot_id)
        self.send(robot_id, SetInputVel(r.right.node_id, r.right.config.to_motor(omega_right)),
                  SetInputVel(r.left.node_id, r.left.config.to_motor(omega_left)))

    def step(self, feed: dict[int, tuple[float, float]] | None = None) -> None:
        for rid, (w1, w2) in (feed or {}).items():
            self.drive(rid, w1, w2)
        for p in self.ports:
            p.poll(self.world.time)
        self.world.step()
        for p in self.ports:
            p.publish(self.world.time)

    def close(self) -> None:
        for p in self.ports:
            p.bus.shutdown()
        for b in self.ctrl:
            b.shutdown()


@pytest.fixture
def rig(virtual_can):
    r = Rig(load_scenario("paper-unicycle"), virtual_can)
    yield r
    r.close()


def test_constant_wheel_speeds_trace_the_circle_of_14(rig) -> None:
    w1, w2 = 12.0, 8.0
    rig.enable(1)
    for _ in range(150):  # let the motor lag settle at the commanded speeds (37 time constants)
        rig.step({1: (w1, w2)})
    robot = rig.world.robot(1)
    assert robot.right.wheel_speed == pytest.approx(w1, rel=1e-7)  # Set_Input_Vel carries a float32
    w1, w2 = robot.right.wheel_speed, robot.left.wheel_speed  # what the wheels really turn at
    b = rig.world.scenario.robot.half_axle
    radius = b * (w1 + w2) / (w1 - w2)
    poses = []
    for _ in range(400):  # 2 s
        rig.step({1: (w1, w2)})
        poses.append(robot.pose)
    poses = np.array(poses)
    x0, y0, th0 = poses[0]
    centre = np.array([x0 - radius * math.sin(th0), y0 + radius * math.cos(th0)])
    dist = np.linalg.norm(poses[:, :2] - centre, axis=1)
    np.testing.assert_allclose(dist, radius, atol=1e-9)
    r_rate = 0.05 * (w1 - w2) / (2 * b)
    np.testing.assert_allclose(np.unwrap(poses[:, 2]) - th0, r_rate * rig.world.dt * np.arange(400), atol=1e-9)


def test_an_idle_axis_does_not_move(rig) -> None:
    before = rig.world.robot(2).pose
    for _ in range(100):
        rig.step({2: (20.0, 20.0)})  # velocity commands, never enabled
    assert rig.world.robot(2).pose == before


def test_the_watchdog_stops_the_robot_and_it_stays_stopped_until_re_enabled(rig) -> None:
    rig.enable(3)
    for _ in range(100):
        rig.step({3: (10.0, 10.0)})
    robot = rig.world.robot(3)
    assert robot.body_speeds()[0] == pytest.approx(0.5, rel=1e-6)
    last_feed = rig.world.time
    while robot.right.state == AxisState.CLOSED_LOOP_CONTROL:
        rig.step()
    assert rig.world.time - last_feed <= rig.world.scenario.robot.watchdog_timeout + 2 * rig.world.dt
    assert robot.right.error & AxisError.WATCHDOG_TIMER_EXPIRED and robot.left.state == AxisState.IDLE
    rig.step()
    stopped = robot.pose
    for _ in range(100):
        rig.step({3: (10.0, 10.0)})  # commands alone do not restart it
    assert robot.pose == stopped
    for ax in (robot.right, robot.left):
        rig.send(3, ClearErrors(ax.node_id), SetAxisState(ax.node_id, AxisState.CLOSED_LOOP_CONTROL))
    for _ in range(50):
        rig.step({3: (10.0, 10.0)})
    assert robot.pose != stopped and robot.right.state == AxisState.CLOSED_LOOP_CONTROL


def test_two_robots_driven_into_each_other_are_counted_as_a_contact(virtual_can) -> None:
    base = load_scenario("paper-unicycle")
    s = dataclasses.replace(base, initial_positions=np.array([[-0.5, 0.0], [0.5, 0.0], [0.0, 3.0], [0.0, -3.0]]),
                            initial_headings=np.array([0.0, math.pi, 0.0, 0.0]))
    r = Rig(s, virtual_can)
    try:
        r.enable(1)
        r.enable(2)
        for _ in range(200):
            r.step({1: (10.0, 10.0), 2: (10.0, 10.0)})
        contacts = r.world.log.contacts.first
        assert len(contacts) == 1 and r.world.log.contacts.count == 1
        c = contacts[0]
        assert (c.a, c.b) == (1, 2) and 0.3 < c.start < 0.9 and c.peak_impulse > 0
        gap = np.linalg.norm(np.subtract(r.world.robot(1).pose[:2], r.world.robot(2).pose[:2]))
        assert gap > 2 * s.robot.body_radius - 0.02  # the solver keeps them apart
    finally:
        r.close()


def test_feedback_frames_decode_with_the_dbc_and_match_the_wheel_speed(rig) -> None:
    listener = rig.ctrl[0]
    rig.enable(1)
    for _ in range(60):
        rig.step({1: (6.0, -4.0)})
    frames = []
    while (msg := listener.recv(0)) is not None:
        frames.append(msg)
    decoded = [from_message(m) for m in frames]
    beats = [f for f in decoded if isinstance(f, Heartbeat)]
    enc = [f for f in decoded if isinstance(f, EncoderEstimates)]
    assert beats and enc
    assert beats[-1].axis_state == AxisState.CLOSED_LOOP_CONTROL
    right = [f for f in enc if f.node_id == 0][-1]
    left = [f for f in enc if f.node_id == 1][-1]
    assert right.velocity == pytest.approx(6.0 / TWO_PI, rel=1e-5)
    assert left.velocity == pytest.approx(4.0 / TWO_PI, rel=1e-5)  # mirrored motor: -(-4) rad/s
    named = database().decode_message(frames[-1].arbitration_id, frames[-1].data)
    assert set(named) & {"Pos_Estimate", "Axis_State"}


def test_malformed_and_foreign_frames_are_counted_and_ignored(rig) -> None:
    bus = rig.ctrl[0]
    bus.send(can.Message(arbitration_id=0x00D, data=b"\x00" * 5, is_extended_id=False))  # short Set_Input_Vel
    bus.send(can.Message(arbitration_id=0x01E, data=b"\x00" * 8, is_extended_id=False))  # unknown command
    bus.send(to_message(SetInputVel(9, 1.0)))  # another node
    rig.step()
    port = rig.ports[0]
    assert (port.malformed, port.foreign) == (2, 1)
    assert rig.world.robot(1).right.state == AxisState.IDLE


def test_walls_are_counted(virtual_can) -> None:
    s = dataclasses.replace(load_scenario("paper-unicycle"), arena=(-0.6, -0.6, 0.6, 0.6))
    r = Rig(s, virtual_can)
    try:
        r.enable(1)
        for _ in range(200):
            r.step({1: (10.0, 10.0)})
        assert r.world.log.wall_touches >= 1
        assert r.world.robot(1).pose[0] < 0.6
    finally:
        r.close()


def test_commands_take_effect_at_their_arrival_time_when_the_world_catches_up(rig) -> None:
    port, bus = rig.ports[0], rig.ctrl[0]
    clock = MissionClock(time.time() - 10.0)  # mission time is about 10 s now
    for ax in (rig.world.robot(1).right, rig.world.robot(1).left):
        bus.send(to_message(SetControllerMode(ax.node_id)))
        bus.send(to_message(SetAxisState(ax.node_id, AxisState.CLOSED_LOOP_CONTROL)))
    arrival = clock.now()
    port.poll(arrival - 0.5, clock)  # a world half a second behind: nothing has arrived yet in its time
    assert rig.world.robot(1).right.state == AxisState.IDLE
    port.poll(arrival + 0.01, clock)  # the world reaches the arrival instant
    right = rig.world.robot(1).right
    assert right.state == AxisState.CLOSED_LOOP_CONTROL
    assert right.last_command == pytest.approx(arrival, abs=0.05)  # fed at the arrival, not at the poll


@pytest.mark.skipif(not hasattr(select, "epoll"), reason="epoll is Linux's")
def test_only_the_buses_holding_frames_are_read_and_a_bus_without_a_descriptor_always_is(virtual_can, wait_for) -> None:
    """The world asks epoll which of its buses hold frames, once a step, instead of reading every bus; a frame
    that arrived is read and applied, and a port marked unreadable still applies what waits for its step."""
    scenario = load_scenario("paper-unicycle")
    base = 47_000 + os.getpid() % 300 * 8
    world = World(scenario)

    def bus(rid: int):
        return open_bus(CanConfig("zswarm_udp", f"239.74.198.1:{base + rid}"), rid)  # a port per robot

    ports = [RobotCanPort(r, bus(r.id)) for r in world.robots]
    ctrl = bus(2)
    virtual = RobotCanPort(world.robot(1), open_bus(virtual_can, 1))
    readable = ReadablePorts([*ports, virtual])
    try:
        assert readable.readable() == [False] * len(ports) + [True]  # nothing sent yet; virtual: always
        axis = world.robot(2).right
        ctrl.send(to_message(SetControllerMode(axis.node_id)))
        assert wait_for(lambda: readable.readable()[1], timeout=10)  # (robot 2's bus has the frame)
        ready = readable.readable()
        assert ready == [k == 1 for k in range(len(ports))] + [True]
        for port, r in zip(ports, ready, strict=False):
            port.poll(world.time, readable=r)
        assert ports[1].received == 1 and sum(p.received for p in ports) == 1
        assert readable.readable()[:len(ports)] == [False] * len(ports)  # read: nothing left
    finally:
        readable.close()
        for p in [*ports, virtual]:
            p.bus.shutdown()
        ctrl.shutdown()
