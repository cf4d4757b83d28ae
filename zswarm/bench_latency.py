"""``zswarm bench latency``: pose sampled in the world -> wheel speed applied in the world, 4 agents.

The world runs in this process (instrumented) with the router and four ``zswarm agent`` processes as
in a launch. Every second, after the formation has settled, one robot's heading is kicked by 0.6 rad
at a known physics step. Its agent sees the kick in its next pose and answers with a heading-rate
change of about d * 0.6 = 3 rad/s, i.e. a Set_Input_Vel jump of about 1 rev/s at each wheel. The latency
is the time from the first pose publication that carries the kick to the physics step at which the
world applies the first Set_Input_Vel reflecting it: pose publication, Zenoh via the router, the
agent's tick phase (0-20 ms at 50 Hz), the law, CAN over the loopback bus, the world's poll.
"""

from __future__ import annotations

import os
import platform
import signal
import time

import numpy as np

from zswarm.deploy.launcher import _wait_for_port
from zswarm.deploy.processes import Child, free_port, stop_in_order, zswarm_command
from zswarm.protocol.canbus import CanConfig, from_message, open_bus, to_message
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission, RobotPose
from zswarm.protocol.mission_service import MissionServer
from zswarm.protocol.odrive import SetInputVel
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.reference.outputs import write_scenario
from zswarm.scenarios.loader import load_scenario, scenario_to_toml
from zswarm.sim_bridge.pacer import Pacer
from zswarm.sim_bridge.world import World

KICK = 0.6
THRESHOLD = 0.4  # rev/s


def run_bench_latency(duration: float = 40.0, settle: float = 6.0, out_dir: str = "/tmp/zswarm-bench-latency") -> int:
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario("square-constant")
    scenario_file = out / "scenario.toml"
    write_scenario(scenario_file, scenario)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    keys = KeySpace(f"latency{port}")
    channel = f"239.74.163.{{id}}:{20000 + port % 20000}"
    router = Child("router", zswarm_command("router", "--listen", endpoint), out / "router.log")
    router.start()
    _wait_for_port(port, 20)
    agents: list[Child] = []
    samples: list[float] = []
    try:
        with open_session(ZenohSettings(mode="client", connect=(endpoint,))) as session:
            epoch = time.time() + 4.0
            server = MissionServer(session, keys, Mission(epoch, 1, scenario_to_toml(scenario)))
            for rid in range(1, 5):
                agents.append(Child(f"agent{rid}", zswarm_command(
                    "agent", "--id", str(rid), str(scenario_file), "--swarm", keys.swarm, "--zenoh-mode", "client",
                    "--zenoh-connect", endpoint, "--can-interface", "zswarm_udp", "--can-channel", channel),
                    out / f"agent{rid}.log"))
                agents[-1].start()
            world = World(scenario)
            buses = [open_bus(CanConfig("zswarm_udp", channel), r.id) for r in world.robots]
            pubs = [session.declare_publisher(keys.pose(r.id)) for r in world.robots]
            last_cmd = {r.id: 0.0 for r in world.robots}
            kick: dict | None = None
            world.time = time.time() - epoch
            pacer = Pacer(world.dt)
            next_kick, k = settle, 0
            seq = 0
            try:
                while world.time < duration:
                    for robot, bus in zip(world.robots, buses, strict=True):
                        for _ in range(64):
                            msg = bus.recv(0.0)
                            if msg is None:
                                break
                            frame = from_message(msg)
                            axis = robot.axes.get(frame.node_id)
                            if axis is None:
                                continue
                            axis.handle(frame, world.time)
                            if isinstance(frame, SetInputVel) and frame.node_id == robot.right.node_id:
                                if (kick is not None and kick["robot"] == robot.id and kick["published"] is not None
                                        and abs(frame.velocity - last_cmd[robot.id]) > THRESHOLD):
                                    samples.append(world.time - kick["published"])
                                    kick = None
                                last_cmd[robot.id] = frame.velocity
                    if world.time >= next_kick and kick is None:
                        robot = world.robots[k % 4]
                        robot.body.angle += KICK
                        kick = {"robot": robot.id, "published": None}
                        k += 1
                        next_kick += 1.0
                    world.step()
                    for robot, bus in zip(world.robots, buses, strict=True):  # heartbeats keep agents content
                        for f in robot.right.due_frames(world.time) + robot.left.due_frames(world.time):
                            bus.send(to_message(f))
                    if world.steps % 2 == 0:
                        seq += 1
                        for robot, pub in zip(world.robots, pubs, strict=True):
                            v, r = robot.body_speeds()
                            pub.put(RobotPose(robot.id, seq, world.time, *robot.pose, v, r).encode())
                        if kick is not None and kick["published"] is None:
                            kick["published"] = world.time
                    pacer.wait()
            finally:
                for bus in buses:
                    bus.shutdown()
                stop_in_order([agents])
                server.close()
    finally:
        for a in agents:
            if a.running:
                a.signal(signal.SIGKILL)
        stop_in_order([[router]])
    lat = np.array(samples) * 1e3
    print(f"machine: {platform.machine()} {os.cpu_count()} cpus, Python {platform.python_version()}")
    print("pose-in-world -> wheel-applied-in-world latency, 4 agents at 50 Hz, world at 200 Hz, via the router:")
    print(f"  {len(lat)} kicks: p50 {np.percentile(lat, 50):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms, "
          f"min {lat.min():.1f} ms, max {lat.max():.1f} ms")
    print("  (includes the agent's tick phase, uniform in 0..20 ms at 50 Hz, and the world's 5 ms step)")
    return 0
