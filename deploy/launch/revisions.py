"""A launch follows its mission's revisions (:mod:`zswarm.mission.revision`): whoever sends one (``zswarm
revise``, the ROS 2 bridge), the launcher's own mission server answers with it from then on (an agent that
starts late fetches the newest), and the run's results are computed on the revised scenario, written into the
results folder as its ``scenario.toml`` (every revision keeps the schedule's past, so the newest describes the
whole run). Adapter: a Zenoh subscriber on the mission key, through a :class:`~zswarm.mission.gate.MissionGate`.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import zenoh

from zswarm.errors import ProtocolError
from zswarm.mission.gate import MissionGate
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission
from zswarm.protocol.mission_service import MissionServer
from zswarm.runtime.closing import Closing
from zswarm.runtime.log_limit import LogLimit, held_note
from zswarm.scenarios.model import Scenario

log = logging.getLogger("zswarm.launch")


class RevisionFollower(Closing):
    """The launch's mission and every revision of it heard on the mission key, held by ``server``."""

    def __init__(self, session: zenoh.Session, keys: KeySpace, server: MissionServer, mission: Mission,
                 scenario: Scenario) -> None:
        self.gate = MissionGate(keys.swarm)
        self.gate.offer(mission)
        self.scenario, self.server = scenario, server
        self.revisions: list[dict[str, Any]] = []  # each taken: its sequence number, instant and eta_f
        self.refused = 0
        self._lock, self._limit = threading.Lock(), LogLimit()
        self._sub = session.declare_subscriber(keys.mission, self._on_mission)

    def _on_mission(self, sample: zenoh.Sample) -> None:
        try:
            mission = Mission.decode(sample.payload.to_bytes())
        except ProtocolError:
            self.refused += 1
            return
        with self._lock:
            verdict = self.gate.offer(mission)
            if verdict.refused is not None:
                self.refused += 1
                if (held := self._limit.allow("mission", time.monotonic())) is not None:
                    log.warning("a mission message refused: %s%s", verdict.refused, held_note(held))
                return
            if verdict.scenario is None or verdict.revised_at is None:
                return
            self.scenario = verdict.scenario
            self.server.update(mission)
            taken = {"mission_seq": mission.mission_seq, "at": verdict.revised_at,
                     "eta_f": verdict.scenario.schedule.at(verdict.revised_at).tolist()}
            self.revisions.append(taken)
        log.info("mission %d revises the launch's: eta_f %s from t = %.3f s", mission.mission_seq, taken["eta_f"],
                 taken["at"])

    def close(self) -> None:
        self._sub.undeclare()
