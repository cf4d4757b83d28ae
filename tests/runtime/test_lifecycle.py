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



SIGNAL_ON_A_THREAD = """
import signal, threading, time
from zswarm.cli.options import stop_on_signals
stop = stop_on_signals()
def other_thread():
    time.sleep(0.3)
    signal.pthread_kill(threading.get_ident(), signal.SIGTERM)  # as the kernel does when it picks this thread
threading.Thread(target=other_thread, daemon=True).start()
t0 = time.monotonic()
stop.wait()
print(f"stopped after {time.monotonic() - t0:.2f} s")
"""


def test_a_stop_signal_that_lands_on_another_thread_still_stops_the_main_thread() -> None:
    # Linux may hand a process-directed SIGTERM to any thread (Zenoh's runtime threads, numpy's BLAS thread);
    # a main thread blocked in a plain threading.Event().wait() then never runs the Python handler (seen:
    # ``zswarm mission`` and ``zswarm record`` ignoring SIGTERM under load)
    proc = subprocess.Popen([sys.executable, "-c", SIGNAL_ON_A_THREAD], cwd=REPO, stdout=subprocess.PIPE, text=True)
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail("the main thread never saw the SIGTERM that landed on another thread")
    assert proc.returncode == 0 and out.startswith("stopped after"), out
    assert float(out.split()[2]) < 5.0, out
