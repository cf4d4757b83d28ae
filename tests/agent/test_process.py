"""The agent process with real in-process Zenoh peers and the virtual CAN bus (and one real subprocess)."""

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
from types import SimpleNamespace

import numpy as np
import pytest
import zenoh

from zswarm.agent.core import AgentSettings
from zswarm.agent.law.command import unicycle_command
from zswarm.agent.options import AgentOptions
from zswarm.agent.process import AgentProcess
from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.canbus import CanConfig, from_message, open_bus
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.message_codec import HEADER, MAGIC, VERSION
from zswarm.protocol.messages import FLAG_FAILSAFE, AgentState, RobotPose
from zswarm.protocol.odrive import SetAxisState, SetInputVel
from zswarm.protocol.odrive_enums import AxisState
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.robot.drive import wheel_setpoints
from zswarm.scenarios.loader import load_scenario

REPO = Path(__file__).resolve().parents[2]
Q = np.array([[0.6, 0.9], [-0.9, 1.1], [-0.9, -0.7], [1.2, -0.8]])
TH = np.array([0.3, -0.2, 1.0, 2.5])
S_TERMS = [0.5, 0.25, 0.75]


class Feeder:
    """Publishes robot 1's pose at 100 Hz and robots 2-4's states at 50 Hz, stamped on the mission clock."""

    def __init__(self, session, keys: KeySpace, epoch: float) -> None:
        self.session, self.keys, self.epoch = session, keys, epoch
        self.poses = threading.Event()
        self.poses.set()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        k = 0
        while not self.stop.is_set():
            now = time.time() - self.epoch
            if self.poses.is_set():
                self.session.put(self.keys.pose(1), RobotPose(1, k + 1, now, Q[0, 0], Q[0, 1], TH[0]).encode())
            if k % 2 == 0:
                for j in (1, 2, 3):
                    st = AgentState(j + 1, k + 1, now, Q[j, 0], Q[j, 1], TH[j], 0.0, 0.0, S_TERMS[j - 1], 0.0, (0.0,))
                    self.session.put(self.keys.state(j + 1), st.encode())
            k += 1
            time.sleep(0.01)


@pytest.fixture
def rig(request):
    port = free_port()
    keys = KeySpace(f"agenttest{port}")
    epoch = time.time() - 5.0
    scenario = load_scenario("square-constant")  # constant u_d: the command does not depend on the tick time
    can_config = CanConfig("virtual", f"agenttest{port}-{{id}}")
    listener = open_bus(can_config, 1)
    states: list[AgentState] = []
    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as hub:
        hub.declare_subscriber(keys.state(1), lambda s: states.append(AgentState.decode(s.payload.to_bytes(), 1)))
        feeder = Feeder(hub, keys, epoch)
        feeder.thread.start()
        # (indirect parametrisation: other settings); linear: the law on the S terms as received
        settings = getattr(request, "param", AgentSettings(compensation="linear"))
        options = AgentOptions(robot_id=1, swarm=keys.swarm, start_epoch=epoch, settings=settings)
        agent = AgentProcess(scenario, options, can_config, ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",)))
        result: dict = {}
        thread = threading.Thread(target=lambda: result.update(rc=agent.run()))
        thread.start()
        try:
            yield SimpleNamespace(agent=agent, hub=hub, keys=keys, states=states, listener=listener,
                                  feeder=feeder, scenario=scenario)
        finally:
            options.stop.set()
            thread.join(10)
            feeder.stop.set()
            feeder.thread.join(2)  # before the hub's session closes under its puts
            listener.shutdown()
    assert result.get("rc") == 0


def _frames(bus, seconds: float) -> list:
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        msg = bus.recv(0.05)
        if msg is not None:
            out.append(from_message(msg))
    return out


def test_an_agent_fed_synthetic_poses_publishes_the_law_and_drives_its_wheels(rig) -> None:
    frames: list = []
    deadline = time.monotonic() + 20
    while not any(isinstance(f, SetInputVel) for f in frames) and time.monotonic() < deadline:
        msg = rig.listener.recv(0.5)  # the agent's start-up takes a while on a loaded machine
        if msg is not None:
            frames.append(from_message(msg))
    frames += _frames(rig.listener, 1.0)
    assert len(rig.states) >= 40
    states = list(rig.states)
    last = states[-1]
    l = rig.scenario.formation.offsets(rig.scenario.eta0)

    def law_at(st):  # the law at the robot's pose as the agent carried it to the tick: the synthetic fix, a few ms
        # old, moved on by the commands given since (zswarm.robot.reckoning; this synthetic robot never moves)
        return unicycle_command(np.array([st.x, st.y]), st.theta, Q[1:], np.zeros((3, 2)), l[0, 1:],
                                np.zeros((3, 2)), S_TERMS, [0.0, 0.0, 0.0], rig.scenario.u_d.at(0),
                                rig.scenario.u_d.rate(0), rig.scenario.gains, own_velocity=np.array([st.vx, st.vy]))

    assert last.s_term == pytest.approx(law_at(last).s_term, rel=1e-9)
    # (the agent drives on a fix at most its pose timeout old, carried by commands of at most v_max from standing:
    # v_max (dt - tau (1 - e^-dt/tau)); here typically a few ms old, millimetres)
    tau, drive = rig.scenario.robot.motor_time_constant, rig.scenario.robot.drive
    dt, v_max = rig.agent.core.settings.pose_timeout, drive.wheel_speed_limit * drive.geometry.wheel_radius
    reach = v_max * (dt - tau * (1.0 - math.exp(-dt / tau)))
    assert math.hypot(last.x - Q[0, 0], last.y - Q[0, 1]) <= reach, reach
    vel = [f for f in frames if isinstance(f, SetInputVel)]
    in_last_second = [f for f in _frames(rig.listener, 1.0) if isinstance(f, SetInputVel)]
    assert len(in_last_second) >= 2 * 50 * 0.6  # two axes at 50 Hz (0.6: this machine stalls for tens of ms)
    # the last whole tick's pair (right, then left; the read may have stopped between the two) is the wheel speeds
    # of one of the ticks that shared a state (Set_Input_Vel carries float32)
    pair = next((vel[k - 1], vel[k]) for k in range(len(vel) - 1, 0, -1)
                if vel[k].node_id == 1 and vel[k - 1].node_id == 0)
    right, left = pair[0].velocity, pair[1].velocity
    given = [wheel_setpoints(c.v, c.r, rig.scenario.robot.drive) for c in map(law_at, states[-100:])]
    assert any(right == pytest.approx(sp.right_rev_s, rel=1e-6) and left == pytest.approx(sp.left_rev_s, rel=1e-6)
               for sp in given), (right, left, given[-3:])
    enable = [f for f in frames if isinstance(f, SetAxisState)]
    assert {f.node_id for f in enable} == {0, 1} and all(f.state == AxisState.CLOSED_LOOP_CONTROL for f in enable)


def test_an_agent_ticks_on_the_mission_clock_grid(rig, wait_for) -> None:
    # aligned (the default): tick k at mission time k / rate + tick_offset (3 ms after the world's pose instants),
    # whenever the agent started; the stamp is the tick's start, so only the wake-up latency separates the two
    _wait_until_ticking(rig, wait_for)
    assert wait_for(lambda: len(rig.states) >= 60), "fewer than 60 states"
    period, phase = 1.0 / rig.agent.options.settings.rate, rig.agent.core.phase
    assert phase == rig.agent.options.settings.tick_offset == 0.003
    offsets = sorted(((st.mission_time - phase) % period) for st in rig.states[-50:])
    assert offsets[len(offsets) // 2] < 0.004, offsets  # the median: a few late wake-ups do not move it


def test_losing_its_own_pose_stops_the_wheels_then_resumes(rig, wait_for) -> None:
    _wait_until_ticking(rig, wait_for)
    _frames(rig.listener, 0.5)
    before = rig.agent.held["pose_timeout"]  # (what its exit summary reports; read here while the loop runs)
    rig.feeder.poses.clear()
    frames = _frames(rig.listener, 0.8)
    vel = [f for f in frames if isinstance(f, SetInputVel)]
    assert vel[-1].velocity == 0.0 and vel[-2].velocity == 0.0
    assert rig.states[-1].flags & FLAG_FAILSAFE
    assert rig.agent.held["pose_timeout"] > before  # the held ticks counted
    rig.feeder.poses.set()
    frames = _frames(rig.listener, 1.2)  # (held until the poses have been on time for pose_resume, 0.5 s)
    assert [f for f in frames if isinstance(f, SetInputVel)][-1].velocity != 0.0
    assert not rig.states[-1].flags & FLAG_FAILSAFE


def _wait_until_ticking(rig, wait_for) -> None:
    """The agent starts slowly on a loaded machine; ticking means its subscribers are declared."""
    assert wait_for(lambda: len(rig.states) >= 3), "the agent never ticked"


def test_garbage_on_every_subscribed_key_is_counted_and_survived(rig, wait_for) -> None:
    _wait_until_ticking(rig, wait_for)
    d = rig.agent.dropped
    # the mission key carries nothing here: wait until the hub knows the agent's subscriber to it
    mission_pub = rig.hub.declare_publisher(rig.keys.mission)
    assert wait_for(lambda: mission_pub.matching_status.matching), "the agent's mission subscriber never matched"
    base = dict(d)
    good = AgentState(3, 1, 0.0, 0, 0, 0, 0, 0, 0, 0, (0.0,)).encode()
    for payload in [b"", b"garbage", HEADER.pack(MAGIC, VERSION, 1, 0) + bytes(10)]:  # (short body)
        rig.hub.put(rig.keys.pose(1), payload)
        rig.hub.put(rig.keys.state(2), payload)
        mission_pub.put(payload)
    rig.hub.put(rig.keys.state(2), good)  # robot 3's state on robot 2's key
    rig.hub.put(rig.keys.pose(1), RobotPose(2, 1, 0.0, 0, 0, 0).encode())  # robot 2's pose on robot 1's key
    token = rig.hub.liveliness().declare_token(f"zswarm/{rig.keys.swarm}/agent/zero/alive")  # names no robot
    expected = {"pose": 4, "state": 4, "mission": 3}  # (a complete graph: every state on its robot's key, no shares)
    assert wait_for(lambda: all(d[k] - base.get(k, 0) >= n for k, n in expected.items()) and d["alive"] >= 1)
    token.undeclare()
    n = len(rig.states)
    assert wait_for(lambda: len(rig.states) > n + 10)  # still ticking at 50 Hz
    assert {k: d[k] - base.get(k, 0) for k in expected} == expected


def _thread_policies(pid: int) -> dict[int, tuple[int, int]]:
    """Each thread's scheduling policy and real-time priority, from /proc (stat fields 41 and 40)."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        out[int(task.name)] = (int(fields[38]), int(fields[37]))
    return out


def test_sigterm_stops_the_wheels_and_exits_cleanly(udp_channel) -> None:
    port = free_port()
    keys = KeySpace(f"sigterm{port}")
    epoch = time.time() - 5.0
    channel = udp_channel()
    bus = open_bus(CanConfig("zswarm_udp", channel), 1)
    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as hub:
        feeder = Feeder(hub, keys, epoch)
        feeder.thread.start()
        proc = subprocess.Popen(
            [sys.executable, "-m", "zswarm.cli", "agent", "--id", "1", "square-constant", "--swarm", keys.swarm,
             "--start-epoch", repr(epoch), "--can-interface", "zswarm_udp", "--can-channel", channel,
             "--zenoh-connect", f"tcp/127.0.0.1:{port}", "--realtime", "3"], cwd=REPO, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        try:
            driving = False
            deadline = time.monotonic() + 30
            while not driving and time.monotonic() < deadline:
                msg = bus.recv(0.5)
                if msg is not None:
                    f = from_message(msg)
                    driving = isinstance(f, SetInputVel) and f.velocity != 0.0
            assert driving, "the agent never drove its wheels"
            policies = _thread_policies(proc.pid)
            proc.send_signal(signal.SIGTERM)
            tail = []
            while True:
                msg = bus.recv(2.0)
                if msg is None:
                    break
                tail.append(from_message(msg))
            assert proc.wait(15) == 0
            said = json.loads(proc.stdout.read().strip().splitlines()[-1])["scheduling"]
        finally:
            feeder.stop.set()
            if proc.poll() is None:
                proc.kill()
            bus.shutdown()
    last_vel = [f for f in tail if isinstance(f, SetInputVel)][-2:]
    assert {f.node_id for f in last_vel} == {0, 1} and all(f.velocity == 0.0 for f in last_vel)
    idle = [f for f in tail if isinstance(f, SetAxisState)]
    assert {f.node_id for f in idle} == {0, 1} and all(f.state == AxisState.IDLE for f in idle)
    assert tail.index(idle[0]) > tail.index(last_vel[-1])  # zero velocity first, then IDLE
    # --realtime: the control loop's thread (the main one) at SCHED_FIFO, Zenoh's threads left to batch
    others = {tid: p for tid, p in policies.items() if tid != proc.pid}
    assert others and all(p == (os.SCHED_OTHER, 0) for p in others.values()), policies
    if os.geteuid() == 0:
        assert said == "SCHED_FIFO 3" and policies[proc.pid] == (os.SCHED_FIFO, 3), (said, policies)
    else:
        assert said.startswith("normal scheduling") and policies[proc.pid] == (os.SCHED_OTHER, 0), (said, policies)


def test_a_ring_agent_takes_its_neighbours_states_and_everyones_shares_and_counts_bad_ones(wait_for) -> None:
    port = free_port()
    keys = KeySpace(f"shares{port}")
    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as hub, \
            open_session(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",))) as session:
        scenario = load_scenario("ring-8")
        agent = AgentProcess(scenario, AgentOptions(robot_id=1, swarm=keys.swarm, start_epoch=0.0),
                             CanConfig("virtual", f"shares{port}"), ZenohSettings())
        agent.receiving.poses = session.declare_subscriber(keys.pose(1), zenoh.handlers.RingChannel(4))
        agent._subscribe_states(session)
        # one queue per graph neighbour's state key, whose sender is known without reading the key; one for shares
        assert [(kind, [sender for _, sender in queues]) for kind, _, queues in agent.receiving.queues] == [
            ("pose", [1]), ("state", [2, 3, 7, 8]), ("share", [None])]
        pubs = {k: hub.declare_publisher(k) for k in (keys.state(2), keys.state(5), keys.share(5), keys.share(1))}
        deadline = time.monotonic() + 10
        taken = [pubs[k] for k in (keys.state(2), keys.share(5), keys.share(1))]  # (no one takes robot 5's states)
        while not all(p.matching_status.matching for p in taken) and time.monotonic() < deadline:
            time.sleep(0.05)
        x, y = scenario.initial_positions[4]
        good = AgentState(5, 1, 0.0, x, y, 0.0, 0.0, 0.0, 0.1, 0.0, (0.0,)).encode()
        pubs[keys.state(5)].put(good)  # robot 5 is no neighbour of robot 1: its states are never taken
        pubs[keys.share(5)].put(b"garbage")
        pubs[keys.share(5)].put(good)
        pubs[keys.share(1)].put(good)  # robot 5's state on robot 1's share key
        pubs[keys.state(2)].put(good)  # robot 5's state on robot 2's state key

        def drained() -> bool:  # what arrived by now, taken as a tick would: until all of it has
            for kind, cls, queues in agent.receiving.queues:
                agent._drain(queues, kind, cls, 0.0)
            return agent.received["share"] >= 3 and agent.received["state"] >= 1
        assert wait_for(drained, timeout=20)
        assert agent.received["share"] == 3 and agent.received["state"] == 1
        assert agent.dropped["share"] == 2  # the garbage, and the state on another robot's key
        assert agent.dropped["state"] == 1 and agent.core.table.entries[2].state is None  # the same on a state key
        assert agent.core.table.entries[5].state is not None  # the good share reached S


def test_a_drain_offers_the_newest_pose_first_and_falls_back_past_a_refused_one() -> None:
    # two poses a tick arrive at 100 Hz: the newest plausible one is kept and the older ones are superseded
    # unchecked; a forged newer one is refused (counted) without costing the robot its genuine pose
    keys = KeySpace(f"newest{os.getpid()}")
    scenario = load_scenario("paper-unicycle")
    with open_session(ZenohSettings()) as session:
        agent = AgentProcess(scenario, AgentOptions(robot_id=1, swarm=keys.swarm, start_epoch=0.0),
                             CanConfig("virtual", keys.swarm), ZenohSettings())
        queue = session.declare_subscriber(keys.pose(1), zenoh.handlers.RingChannel(8))
        x, y = scenario.initial_positions[0]
        too_fast = RobotPose(1, 1, 1.00, x, y, 0.0, 50.0, 0.0)  # older, and impossible: never even checked
        genuine = RobotPose(1, 2, 1.01, x, y, 0.0, 0.1, 0.0)
        forged = RobotPose(1, 3, 1.02, x + 5.0, y, 0.0, 0.1, 0.0)  # newest, 5 m away 10 ms later
        assert agent.core.on_pose(RobotPose(1, 0, 0.99, x, y, 0.0, 0.1, 0.0)) is None  # the last one kept
        for pose in (too_fast, genuine, forged):
            session.put(keys.pose(1), pose.encode())  # (a local subscriber has it at once)
        assert agent._drain([(queue, 1)], "pose", RobotPose, 1.03) == 3
        assert agent.core.pose == genuine
        assert agent.dropped == {"implausible-pose": 1}


@pytest.mark.parametrize("rig", [AgentSettings(tick_trigger="pose", compensation="linear")], indirect=True)
def test_a_pose_triggered_agent_ticks_on_a_pose_arrival_or_at_its_offset(rig, wait_for) -> None:
    # the feeder's poses come every 10 ms at a phase of their own: a tick starts when one arrives within
    # tick_offset (3 ms) of the grid instant, else at the offset; either way the loop keeps its rate
    _wait_until_ticking(rig, wait_for)
    assert wait_for(lambda: len(rig.states) >= 100), "fewer than 100 states"
    trigger = rig.agent.receiving.poses
    assert trigger.triggered > 0 and trigger.timed_out > 0, (trigger.triggered, trigger.timed_out)
    period = 1.0 / rig.agent.options.settings.rate
    late = [(st.mission_time % period) for st in rig.states[-50:]]
    assert sorted(late)[25] < 0.003 + 0.004, late  # within the offset of the grid, plus a wake-up
    stamps = [st.mission_time for st in rig.states[-50:]]
    assert 0.9 * period < (stamps[-1] - stamps[0]) / 49 < 1.1 * period  # 50 Hz kept


def test_one_mission_brought_twice_at_once_is_adopted_once_and_the_state_sequence_goes_on() -> None:
    """The first get and the mission subscriber can deliver the same mission on two threads at once; a
    second adoption rebuilt the core and restarted its state sequence, which the neighbours refused as
    repeated (seen in a secure launch: ``sequence number 1 does not follow 1``)."""
    from zswarm.protocol.messages import Mission
    from zswarm.scenarios.loader import scenario_to_toml

    scenario = load_scenario("paper-unicycle")
    agent = AgentProcess(scenario, AgentOptions(robot_id=1, swarm="adopt"), CanConfig("virtual", "adopt{id}"),
                         ZenohSettings())
    mission = Mission(time.time() + 5.0, 1, scenario_to_toml(scenario), "adopt")
    agent.core.seq = 7  # states already sent while waiting
    start = threading.Barrier(8)
    cores = []

    def offer() -> None:
        start.wait()
        agent._adopt(mission)
        cores.append(agent.core)

    threads = [threading.Thread(target=offer) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len({id(c) for c in cores}) == 1  # one rebuilt core, whoever came first
    assert agent.core.seq == 7 and agent.start_epoch == mission.start_epoch


def test_a_revision_of_the_running_mission_is_taken_in_place_and_any_other_mission_is_refused() -> None:
    """The core goes on (its neighbour table, its state sequence), only its eta_f schedule revised; a different
    mission is counted as a dropped mission message and changes nothing."""
    from zswarm.mission.revision import revise
    from zswarm.protocol.messages import Mission
    from zswarm.scenarios.loader import scenario_to_toml

    scenario = load_scenario("paper-unicycle")
    agent = AgentProcess(scenario, AgentOptions(robot_id=2, swarm="revise"), CanConfig("virtual", "revise{id}"),
                         ZenohSettings())
    epoch = time.time() + 5.0
    agent._adopt(Mission(epoch, 1, scenario_to_toml(scenario), "revise"))
    core, before = agent.core, agent.core._eta_clock(20.0)
    agent._adopt(Mission(epoch, 2, scenario_to_toml(revise(scenario, 10.0, [0.5])), "revise"))
    assert agent.core is core and agent.gate.running.mission_seq == 2 and agent.dropped["mission"] == 0
    assert core.scenario.schedule.times.tolist() == [0.0, 10.0] and before[0] == (0.0,)
    assert core._eta_clock(5.0)[0] == (0.0,) and core._eta_clock(20.0)[0][0] > 0.49  # eta(t) from the revision
    agent._adopt(Mission(epoch + 1.0, 3, scenario_to_toml(scenario), "revise"))  # another start: a new mission
    assert agent.core is core and agent.gate.running.mission_seq == 2 and agent.dropped["mission"] == 1
