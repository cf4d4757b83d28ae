"""The ROS 2 bridge: the swarm as one ROS 2 node (rmw_zenoh's wire format), beside the swarm on its router.

A process like the recorder: it reads the swarm's own keys and publishes, as node ``/<namespace>/<node>``
(:class:`~zswarm.ros2.node.Ros2Options`):

| topic | type | from | rate |
|---|---|---|---|
| ``robot<i>/pose`` | geometry_msgs/msg/PoseStamped | the robot's pose (``robot/<i>/pose``) | ``rate`` |
| ``robot<i>/odom`` | nav_msgs/msg/Odometry | the pose and its body speeds (v, r) | ``rate`` |
| ``robot<i>/joint_states`` | sensor_msgs/msg/JointState | the wheel speeds the body speeds give, eq. (15) | ``rate`` |
| ``robot<i>/cmd_vel`` | geometry_msgs/msg/Twist | the law's (v, r), eq. (19) (``agent/<i>/command``) | ``rate`` |
| ``robot<i>/cmd_vel_sent`` | geometry_msgs/msg/Twist | what the wheels were given (guard, fail-safe) | ``rate`` |
| ``/tf`` | tf2_msgs/msg/TFMessage | ``world`` -> ``robot<i>/base_link``, every robot with a new pose | ``rate`` |
| ``formation/desired`` | visualization_msgs/msg/MarkerArray | p_i(eta(t)) at the robots' centroid | ``rate`` |
| ``formation/error`` | std_msgs/msg/Float64 | the shape error over the graph's edges (m) | ``rate`` |
| ``formation/eta`` | std_msgs/msg/Float64MultiArray | eta(t) of the mission's schedule | ``rate`` |
| ``/diagnostics`` | diagnostic_msgs/msg/DiagnosticArray | each agent's and the world's diagnostics | 1 Hz |
| ``mission/status`` | std_msgs/msg/String | the verdict on each ``mission/request`` (:mod:`.missions`) | each |

Header stamps are Unix times: the pose's mission time on the mission's clock (start epoch, time scale), so the
bridge waits for the swarm's mission before it publishes poses; each sample's source timestamp (its attachment) is
when it was published, as rmw_zenoh sets it. Relative names are in the node's namespace.
The bridge drains its queues every ``1 / rate`` s and publishes each robot's newest pose of that period: it
costs the rate, not the swarm's pose rate. A malformed message is counted and dropped.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from typing import Any

import numpy as np
import zenoh

from zswarm.agent.law.formation import formation_error
from zswarm.errors import ProtocolError
from zswarm.mission.gate import MissionGate
from zswarm.protocol.command_message import AgentCommand
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import (
    FLAG_FAILSAFE,
    FLAG_UNREACHABLE,
    AgentDiagnostics,
    Mission,
    RobotPose,
    WorldDiagnostics,
)
from zswarm.protocol.mission_service import MissionServer, fetch_mission
from zswarm.protocol.ros2_messages import ERROR, OK, STALE, WARN
from zswarm.protocol.ros2_wire import Qos
from zswarm.robot.kinematics import WheelGeometry, body_to_wheels, wheels_to_body
from zswarm.ros2.missions import REQUEST, STATUS, decide, status_text
from zswarm.ros2.node import Node
from zswarm.ros2.options import Ros2Options
from zswarm.runtime.closing import Closing
from zswarm.scenarios.model import Scenario

DIAG_PERIOD = 1.0  # s
MISSION_POLL = 0.5  # s between asks while the bridge has no mission
TF_QOS = Qos(depth=100)  # tf2's listeners keep 100
MISSED_WARN = 0.01  # an agent that missed more than this share of its ticks is WARN
STALE_AFTER = 3 * DIAG_PERIOD  # s without an agent's diagnostics (it sends one a second): its status is STALE


def agent_level(d: AgentDiagnostics, age: float) -> tuple[int, str]:
    """An agent's diagnostic level and message from its newest diagnostics, received ``age`` s ago."""
    if age > STALE_AFTER:
        return STALE, f"no diagnostics for {age:.0f} s"
    if d.flags & FLAG_UNREACHABLE:
        return ERROR, "unreachable: no heartbeat from its axes"
    if d.flags & FLAG_FAILSAFE:
        return WARN, "fail-safe: holding still"
    if d.ticks and d.missed > MISSED_WARN * d.ticks:
        return WARN, f"missed {d.missed} of {d.ticks} ticks"
    return OK, "running"


class Ros2Bridge(Closing):
    def __init__(self, session: zenoh.Session, keys: KeySpace, options: Ros2Options, robots: int = 64,
                 lead: float = 5.0) -> None:
        """``lead``: seconds from an accepted ROS 2 mission request to its t = 0."""
        self.keys, self.options, self.lead = keys, options, lead
        self.node = Node(session, options)
        self.session = session
        self.lock = threading.Lock()
        self.malformed: Counter[str] = Counter()
        self.errors, self.last_error = 0, ""
        self.scenario: Scenario | None = None
        self.epoch, self.time_scale = 0.0, 1.0
        self._gate = MissionGate(keys.swarm)
        self._latest: dict[int, RobotPose] = {}  # each robot's newest pose of this period
        self._newest: dict[int, RobotPose] = {}  # ... and of the run
        self._agent_diag: dict[int, tuple[float, AgentDiagnostics]] = {}  # (received, monotonic s; the newest)
        self._world_diag: WorldDiagnostics | None = None
        room = max(64, 2 * robots)
        self._poses = session.declare_subscriber(keys.wildcard("pose"), zenoh.handlers.RingChannel(room))
        self._diags = session.declare_subscriber(keys.wildcard("diag"), zenoh.handlers.RingChannel(room))
        self._commands = session.declare_subscriber(keys.wildcard("command"), zenoh.handlers.RingChannel(4 * room))
        self._command: dict[int, AgentCommand] = {}  # each robot's newest command of this period
        self._world = session.declare_subscriber(keys.world_diag, zenoh.handlers.RingChannel(4))
        self._missions = session.declare_subscriber(keys.mission, zenoh.handlers.RingChannel(4))
        self._requests = self.node.subscription(REQUEST, "std_msgs/msg/String")
        self._status = self.node.publisher(STATUS, "std_msgs/msg/String")  # (declared now: listed, and matched)
        self.robots = robots
        self._server: MissionServer | None = None  # the mission a ROS 2 request started, held while the bridge runs
        self._final: dict[str, Any] | None = None  # the counts when it closed (its node's publishers are gone then)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="ros2-bridge", daemon=True)
        self._thread.start()

    # the swarm's side

    def _offer(self, mission: Mission) -> None:
        verdict = self._gate.offer(mission)
        if verdict.scenario is not None:
            if verdict.revised_at is not None and self._server is not None:  # revised elsewhere: serve the newest
                self._server.update(mission)
            self._adopt(mission, verdict.scenario)

    def _adopt(self, mission: Mission, scenario: Scenario) -> None:
        self.scenario = scenario
        self.epoch, self.time_scale = mission.start_epoch, scenario.time_scale

    def _take_mission(self, next_ask: float) -> float:
        while (sample := self._missions.try_recv()) is not None:
            try:
                self._offer(Mission.decode(sample.payload.to_bytes()))
            except ProtocolError:
                self.malformed["mission"] += 1
        if self.scenario is None and time.monotonic() >= next_ask:
            result = fetch_mission(self.session, self.keys, timeout=MISSION_POLL)
            if result.malformed:
                self.malformed["mission"] += result.malformed
            if result.mission is not None:
                self._offer(result.mission)
            return time.monotonic() + MISSION_POLL
        return next_ask

    def take_requests(self) -> None:
        """Decide each ROS 2 mission request (:mod:`.missions`) and say the verdict on ``mission/status``."""
        while (sample := self._requests.take()) is not None:
            attachment = sample.attachment.to_bytes() if sample.attachment is not None else None
            try:
                text = self.node.types.decode(sample.payload.to_bytes(), "std_msgs/msg/String").data
            except ProtocolError as err:
                self.malformed["mission-request"] += 1
                text, why = None, str(err)
            if text is None:
                status = {"request": None, "accepted": False, "reason": why}
            else:
                before = (self._gate.running, self._gate.scenario)  # (kept again if an accepted one cannot be held)
                decision = decide(text, attachment, self._gate, self.keys, self.lead, robots=self.robots)
                status = decision.status
                if decision.mission is not None and decision.scenario is not None:
                    status = self._hold(decision.mission, decision.scenario, status, before)
            self._status.publish(self.node.types.string(status_text(status)))

    def _hold(self, mission: Mission, scenario: Scenario, status: dict[str, Any],
              before: tuple[Mission | None, Scenario | None]) -> dict[str, Any]:
        """Serve an accepted mission; if that fails, the gate has what it had ``before`` (the refusal says why)."""
        try:
            if self._server is not None:  # a revision of the mission this bridge holds: held in its place
                self._server.update(mission)
            else:
                self._server = MissionServer(self.session, self.keys, mission)
        except Exception as err:  # (zenoh's own errors): the gate must not keep a mission nobody holds
            self._gate.running, self._gate.scenario = before
            return {"request": status.get("request"), "accepted": False,
                    "reason": f"could not hold the mission on the swarm's router: {err}"}
        self._adopt(mission, scenario)
        return status

    def _robot_message(self, sample: zenoh.Sample, kind: str, cls: Any) -> Any:
        try:
            rid = self.keys.robot_id_of(str(sample.key_expr), kind)
            return cls.decode(sample.payload.to_bytes(), robot_id=rid)
        except ProtocolError:
            self.malformed[kind] += 1
            return None

    def drain(self) -> None:
        """Take what the queues hold: each robot's newest pose, the newest diagnostics."""
        while (sample := self._poses.try_recv()) is not None:
            pose = self._robot_message(sample, "pose", RobotPose)
            if pose is not None:
                self._latest[pose.robot_id] = self._newest[pose.robot_id] = pose
        while (sample := self._commands.try_recv()) is not None:
            command = self._robot_message(sample, "command", AgentCommand)
            if command is not None:
                self._command[command.robot_id] = command
        while (sample := self._diags.try_recv()) is not None:
            diag = self._robot_message(sample, "diag", AgentDiagnostics)
            if diag is not None:
                self._agent_diag[diag.robot_id] = (time.monotonic(), diag)
        while (sample := self._world.try_recv()) is not None:
            try:
                self._world_diag = WorldDiagnostics.decode(sample.payload.to_bytes())
            except ProtocolError:
                self.malformed["world-diag"] += 1

    # the ROS 2 side

    def unix(self, mission_time: float) -> float:
        return self.epoch + mission_time * self.time_scale

    def publish_poses(self) -> int:
        """Publish each robot's pose, odometry, wheel speeds and its /tf transform; how many robots."""
        if self.scenario is None or not self._latest:
            return 0
        types, node = self.node.types, self.node
        geometry: WheelGeometry = self.scenario.robot.geometry
        transforms = []
        for rid, p in sorted(self._latest.items()):
            unix = self.unix(p.stamp)
            node.publisher(f"robot{rid}/pose", "geometry_msgs/msg/PoseStamped").publish(
                types.pose_stamped(unix, p.x, p.y, p.theta))
            node.publisher(f"robot{rid}/odom", "nav_msgs/msg/Odometry").publish(
                types.odometry(unix, rid, p.x, p.y, p.theta, p.v, p.r))
            right, left = body_to_wheels(np.array(p.v), np.array(p.r), geometry)
            node.publisher(f"robot{rid}/joint_states", "sensor_msgs/msg/JointState").publish(
                types.joint_state(unix, rid, float(left), float(right)))
            transforms.append(types.transform(unix, rid, p.x, p.y, p.theta))
        node.publisher("/tf", "tf2_msgs/msg/TFMessage", TF_QOS).publish(types.tf(transforms))
        n = len(self._latest)
        self._latest.clear()
        self.publish_formation()
        self.publish_commands(geometry)
        return n

    def publish_commands(self, geometry: WheelGeometry) -> None:
        """Each robot's newest command of the period: the law's (v, r) and what its wheels were given."""
        types, node = self.node.types, self.node
        for rid, c in sorted(self._command.items()):
            node.publisher(f"robot{rid}/cmd_vel", "geometry_msgs/msg/Twist").publish(types.twist(c.v, c.r))
            v, r = wheels_to_body(np.array([c.omega_right, c.omega_left]), geometry)
            node.publisher(f"robot{rid}/cmd_vel_sent", "geometry_msgs/msg/Twist").publish(
                types.twist(float(v), float(r)))
        self._command.clear()

    def publish_formation(self) -> None:
        """The desired formation, the shape error and eta, from a whole round of poses: every robot's newest pose of
        one instant (a period whose drain cut a round in two draws none)."""
        sc = self.scenario
        if sc is None or any(rid not in self._newest for rid in range(1, sc.n_robots + 1)):
            return
        poses = [self._newest[rid] for rid in range(1, sc.n_robots + 1)]
        t = poses[0].stamp
        if any(p.stamp != t for p in poses):
            return
        q = np.array([(p.x, p.y) for p in poses])
        eta, spots, heading = sc.desired(t, q.mean(axis=0))
        unix, types, node = self.unix(t), self.node.types, self.node
        node.publisher("formation/desired", "visualization_msgs/msg/MarkerArray").publish(
            types.spots(unix, spots, 2 * sc.robot.body_radius, heading))
        error = formation_error(q, sc.formation.offsets(eta), sc.formation.graph.adjacency)
        node.publisher("formation/error", "std_msgs/msg/Float64").publish(types.float64(error))
        node.publisher("formation/eta", "std_msgs/msg/Float64MultiArray").publish(types.float64_array(eta))

    def publish_diagnostics(self) -> None:
        types = self.node.types
        now = time.monotonic()
        statuses = [self._agent_status(d, now - at) for _, (at, d) in sorted(self._agent_diag.items())]
        w = self._world_diag
        if w is not None:
            level = WARN if w.contacts else OK
            statuses.append(types.status(level, "zswarm/world", f"{w.contacts} contacts" if w.contacts else "running",
                                         "world", {"mission_time": f"{w.mission_time:.3f}",
                                                   "real_time_factor": f"{w.real_time_factor:.4f}",
                                                   "steps": str(w.steps), "overruns": str(w.overruns),
                                                   "contacts": str(w.contacts)}))
        if statuses:
            self.node.publisher("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray").publish(
                types.diagnostics(time.time(), statuses))

    def _agent_status(self, d: AgentDiagnostics, age: float) -> Any:
        level, message = agent_level(d, age)
        return self.node.types.status(level, f"zswarm/agent{d.robot_id}", message, f"robot{d.robot_id}", {
            "mission_time": f"{d.mission_time:.3f}", "ticks": str(d.ticks), "missed_ticks": str(d.missed),
            "dropped_messages": str(d.dropped), "tick_mean_s": f"{d.tick_mean:.6f}", "tick_max_s": f"{d.tick_max:.6f}",
            "formation_error_m": f"{d.formation_error:.6f}"})

    def _loop(self) -> None:
        period = 1.0 / self.options.rate
        next_ask, next_diag = 0.0, time.monotonic() + DIAG_PERIOD
        while not self._stop.wait(period):
            with self.lock:
                try:
                    next_ask = self._take_mission(next_ask)
                    self.take_requests()
                    self.drain()
                    self.publish_poses()
                    if time.monotonic() >= next_diag:
                        next_diag += DIAG_PERIOD
                        self.publish_diagnostics()
                except Exception as err:  # a fault in one period (a bug) must not end the bridge: counted, said
                    self.errors += 1
                    self.last_error = f"{type(err).__name__}: {err}"

    def counts(self) -> dict[str, Any]:
        """What it published (samples per topic) and what it refused (malformed, by key kind); once closed, what it
        had when it closed."""
        if self._final is not None:
            return self._final
        with self.lock:
            return {"published": {t: p.seq for t, p in sorted(self.node.publishers.items())},
                    "malformed": dict(sorted(self.malformed.items())), "errors": self.errors,
                    "last_error": self.last_error}

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self._final = self.counts()
        for sub in (self._poses, self._diags, self._commands, self._world, self._missions):
            sub.undeclare()
        if self._server is not None:
            self._server.close()
        self.node.close()
