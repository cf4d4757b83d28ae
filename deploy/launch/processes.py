"""Child processes of a launch: started, supervised, stopped in order; logs kept in the results folder."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from zswarm.runtime.lifecycle import LAUNCHER_PID_ENV


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the launcher dies, even by SIGKILL (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        pass  # not Linux: children outlive a SIGKILLed launcher


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now (the kernel picks it)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def zswarm_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "zswarm.cli", *args]


@dataclass
class Child:
    name: str
    args: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    exit_codes: list[int] = field(default_factory=list)
    expected_exit: bool = False
    reported: bool = False

    def start(self) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = self.log_path.open("ab")
        env = {**os.environ, "PYTHONUNBUFFERED": "1", LAUNCHER_PID_ENV: str(os.getpid())}
        self.proc = subprocess.Popen(self.args, stdout=log, stderr=subprocess.STDOUT, env=env,
                                     start_new_session=True,  # Ctrl-C reaches the launcher only
                                     preexec_fn=_die_with_parent)
        log.close()
        self.expected_exit = False
        self.reported = False

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def signal(self, sig: int) -> None:
        if self.running:
            assert self.proc is not None
            self.expected_exit = sig != signal.SIGKILL or self.expected_exit
            self.proc.send_signal(sig)

    def kill9(self) -> None:
        """A deliberate SIGKILL (fault injection): not reported as a crash."""
        if self.running:
            assert self.proc is not None
            self.expected_exit = True
            self.proc.kill()

    def wait(self, timeout: float) -> int | None:
        if self.proc is None:
            return None
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait(5)
        return code

    def collect(self) -> int | None:
        """The exit code if it has ended (recorded once)."""
        if self.proc is None:
            return None
        code = self.proc.poll()
        if code is not None and not self.reported:
            self.exit_codes.append(code)
            self.reported = True
        return code

    def last_lines(self, n: int = 12) -> list[str]:
        try:
            with self.log_path.open(encoding="utf-8", errors="replace") as fh:
                return list(deque(fh, n))
        except OSError:
            return []


def stop_in_order(groups: list[list[Child]], timeout: float = 10.0, pause: float = 0.0) -> None:
    """SIGTERM each group and wait for it before the next (agents first: wheels stop first), ``pause`` s between
    one group's end and the next's SIGTERM (the world's axes report the state the agents left them in)."""
    for k, group in enumerate(groups):
        if k and pause > 0 and any(c.running for c in group):  # (none to give the time to: no wait)
            time.sleep(pause)
        for child in group:
            child.signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        for child in group:
            if child.proc is not None:
                child.wait(max(0.1, deadline - time.monotonic()))
                child.collect()
