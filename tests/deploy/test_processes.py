"""Children never outlive the run: a launcher's child whose launcher is gone stops by itself."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from zswarm.runtime.lifecycle import LAUNCHER_PID_ENV, stop_with_launcher

REPO = Path(__file__).resolve().parents[2]


def test_an_orphaned_router_stops_by_itself() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    pattern = f"router --listen tcp/127.0.0.1:{port}"
    # a launcher that names itself but never set the parent-death signal, then exits without signalling
    parent = ("import os, subprocess, sys, time; "
              f"env = {{**os.environ, '{LAUNCHER_PID_ENV}': str(os.getpid())}}; "
              f"subprocess.Popen([sys.executable, '-m', 'zswarm.cli', 'router', '--listen', 'tcp/127.0.0.1:{port}'],"
              " env=env); time.sleep(2)")
    subprocess.run([sys.executable, "-c", parent], cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    left = ["?"]
    while left and time.monotonic() < deadline:
        left = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True).stdout.split()
        time.sleep(0.2)
    assert not left, f"the router outlived its parent: {left}"


def test_the_watch_stops_when_the_named_launcher_exits_and_not_before() -> None:
    launcher = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1.0)"])
    stop = threading.Event()
    thread = stop_with_launcher(stop, {LAUNCHER_PID_ENV: str(launcher.pid)})
    assert thread is not None
    assert not stop.wait(0.6), "stopped while the launcher was still running"
    launcher.wait()
    assert stop.wait(3.0), "did not stop after the launcher exited"
    thread.join(1.0)
    assert not thread.is_alive()


def test_a_process_started_by_hand_is_not_watched_and_a_bad_pid_is_named() -> None:
    stop = threading.Event()
    assert stop_with_launcher(stop, {}) is None
    with pytest.raises(ValueError, match=f"{LAUNCHER_PID_ENV}='twelve'"):
        stop_with_launcher(stop, {LAUNCHER_PID_ENV: "twelve"})
    watch = stop_with_launcher(stop, {LAUNCHER_PID_ENV: str(os.getpid())})  # alive: keeps running
    assert watch is not None and not stop.wait(0.7)
    stop.set()
    watch.join(1.0)
    assert not watch.is_alive()


def test_a_stop_signal_after_the_work_is_done_keeps_the_clean_exit(tmp_path) -> None:
    # a zswarm command finishes its work; a SIGTERM then lands while the interpreter shuts down
    code = ("import atexit, os, runpy, signal, sys; "
            "atexit.register(lambda: os.kill(os.getpid(), signal.SIGTERM)); "
            f"sys.argv = ['zswarm', 'reference', 'paper-linear', '--out', {str(tmp_path)!r}]; "
            "runpy.run_module('zswarm.cli', run_name='__main__')")
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "summary.json").exists()
