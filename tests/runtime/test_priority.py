"""The world's real-time priority: granted where the machine allows it, said plainly where it does not."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from zswarm.runtime import priority
from zswarm.runtime.priority import request_realtime


def test_no_priority_asked_changes_nothing() -> None:
    assert request_realtime(0) == "normal scheduling (not asked)"


def test_a_refusal_is_said_with_what_it_needs(monkeypatch) -> None:
    def refuse(*_args) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(priority.os, "sched_setscheduler", refuse)
    said = request_realtime(10)
    assert said.startswith("normal scheduling") and "CAP_SYS_NICE" in said


@pytest.mark.skipif(not hasattr(os, "sched_setscheduler") or os.geteuid() != 0,
                    reason="SCHED_FIFO needs root or CAP_SYS_NICE")
def test_granted_it_applies_to_the_process_and_the_threads_it_starts_later() -> None:
    code = ("import os, threading; from zswarm.runtime.priority import request_realtime; print(request_realtime(7)); "
            "out = []; t = threading.Thread(target=lambda: out.append(os.sched_getscheduler(0))); t.start(); t.join(); "
            "print(os.sched_getscheduler(0) == os.SCHED_FIFO, out[0] == os.SCHED_FIFO, "
            "os.sched_getparam(0).sched_priority)")
    lines = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert lines[0] == "SCHED_FIFO 7" and lines[1] == "True True 7"
