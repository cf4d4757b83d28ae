"""What one agent process is given besides its scenario and its buses' and session's settings (``zswarm agent``'s
options, :class:`zswarm.agent.process.AgentProcess`), apart from the process that runs them (this module imports
neither Zenoh nor python-can)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

from zswarm.agent.impairment import Impairment
from zswarm.agent.settings import AgentSettings


@dataclass
class AgentOptions:
    robot_id: int
    swarm: str = "default"
    start_epoch: float | None = None  # None: take it from the mission on Zenoh
    settings: AgentSettings = field(default_factory=AgentSettings)
    diag_period: float = 1.0
    log_period: float = 5.0
    heartbeat_timeout: float = 0.5
    duration: float | None = None  # mission seconds after which the agent stops (None: run until stopped)
    realtime: int = 0  # SCHED_FIFO priority of the loop's thread (zswarm.runtime.priority); 0: normal scheduling
    impairment: Impairment = field(default_factory=Impairment)  # its links, for experiments (inactive: none)
    tick_log: Path | None = None  # a line per tick: the law's (v, r), the setpoints sent (zswarm/records/tick_log.py)
    health_file: Path | None = None  # rewritten with the diagnostics every diag_period (zswarm/runtime/health.py)
    stop: threading.Event = field(default_factory=threading.Event)
