"""How a zswarm process ends: SIGINT/SIGTERM, and -- for a launcher's children -- the launcher's death.

A launcher's children get SIGTERM when it dies (``PR_SET_PDEATHSIG``, set in ``zswarm.deploy.launch.processes``), but
that signal is lost when the launcher dies before the child has set it up. So the launcher also names
itself in ``ZSWARM_LAUNCHER_PID``, and a child watches it: when its parent changes or that process is
gone, the child stops as if signalled. A process started by hand (no variable) is never stopped this way.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Mapping
from typing import Any

LAUNCHER_PID_ENV = "ZSWARM_LAUNCHER_PID"
WATCH_PERIOD = 0.5  # s
SIGNAL_SLICE = 0.1  # s: the longest the main thread blocks in StopEvent.wait without looking for a signal


class StopEvent(threading.Event):
    """The stop event of a process: on the main thread, ``wait`` wakes every :data:`SIGNAL_SLICE` seconds.

    The kernel may hand a process-directed SIGTERM to any thread that does not block it (here one of
    Zenoh's runtime threads, or numpy's BLAS thread). Python's C handler then only flags it; the Python
    handler runs on the main thread at its next bytecode, and a main thread blocked without a timeout on
    a lock (``Event.wait()``) never gets there: ``zswarm mission`` and ``zswarm record`` were seen ignoring
    SIGTERM this way, 5 runs in 14, under load. Waking in slices bounds the delay to one slice.
    """

    def wait(self, timeout: float | None = None) -> bool:
        if threading.current_thread() is not threading.main_thread():
            return super().wait(timeout)
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = SIGNAL_SLICE if deadline is None else min(SIGNAL_SLICE, deadline - time.monotonic())
            if left <= 0:
                return self.is_set()
            if super().wait(left):
                return True


def install_signal_handlers(stop: threading.Event, env: Mapping[str, str] = os.environ) -> None:
    """SIGINT/SIGTERM set ``stop``, once; a launcher's child also sets it when the launcher is gone.

    A second signal that lands while the first handler is inside ``Event.set`` (which takes a lock)
    would deadlock the main thread on that lock -- seen when a SIGKILLed launcher's PR_SET_PDEATHSIG
    SIGTERM and a second SIGTERM arrived together. Later signals therefore return at once.
    """
    fired = [False]

    def handler(signum: int, frame: Any) -> None:
        if fired[0]:
            return
        fired[0] = True
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    stop_with_launcher(stop, env)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stop_with_launcher(stop: threading.Event, env: Mapping[str, str] = os.environ) -> threading.Thread | None:
    """Set ``stop`` when the launcher named in ``ZSWARM_LAUNCHER_PID`` is gone (a daemon thread watches)."""
    text = env.get(LAUNCHER_PID_ENV, "")
    if not text:
        return None
    try:
        launcher = int(text)
    except ValueError:
        raise ValueError(f"environment {LAUNCHER_PID_ENV}={text!r}: expected a process id") from None
    parent = os.getppid()

    def watch() -> None:
        while True:
            if os.getppid() != parent or not _alive(launcher):
                print(f"zswarm: launcher {launcher} is gone, stopping", flush=True)
                stop.set()
                return
            if stop.wait(WATCH_PERIOD):
                return

    thread = threading.Thread(target=watch, name="launcher-watch", daemon=True)
    thread.start()
    return thread


def finished() -> None:
    """The work is done and reported: a stop signal arriving now has nothing left to stop.

    Python restores the default handlers while the interpreter shuts down, so a launcher's SIGTERM
    landing then would turn a clean exit into death by signal (exit -15, seen under load when the world
    ended its own run just as the launcher stopped it). Ignoring them from here keeps the exit status true.
    """
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
