"""The world's CAN side: each robot's two emulated axes on that robot's own bus (adapter: python-can).

Incoming frames are decoded strictly; malformed or unknown frames are counted and ignored, frames
for other node ids are counted as foreign, and frames only axes send (heartbeat, encoder) are ignored.
"""

from __future__ import annotations

import can

from zswarm.errors import ProtocolError
from zswarm.protocol.canbus import from_message, to_message
from zswarm.protocol.odrive import EncoderEstimates, Heartbeat
from zswarm.sim_bridge.world import Robot

MAX_FRAMES_PER_POLL = 256


class RobotCanPort:
    def __init__(self, robot: Robot, bus: can.BusABC) -> None:
        self.robot, self.bus = robot, bus
        self.received = 0
        self.malformed = 0
        self.foreign = 0
        self.sent = 0
        self.send_errors = 0

    def poll(self, now: float) -> None:
        """Apply every frame waiting on the bus (commands take effect at ``now``)."""
        for _ in range(MAX_FRAMES_PER_POLL):
            msg = self.bus.recv(0.0)
            if msg is None:
                return
            self.received += 1
            try:
                frame = from_message(msg)
            except ProtocolError:
                self.malformed += 1
                continue
            axis = self.robot.axes.get(frame.node_id)
            if axis is None or isinstance(frame, Heartbeat | EncoderEstimates):
                self.foreign += 1
                continue
            axis.handle(frame, now)

    def publish(self, now: float) -> None:
        """Send the heartbeats and encoder estimates that are due."""
        for axis in (self.robot.right, self.robot.left):
            for frame in axis.due_frames(now):
                try:
                    self.bus.send(to_message(frame))
                    self.sent += 1
                except can.CanError:
                    self.send_errors += 1
