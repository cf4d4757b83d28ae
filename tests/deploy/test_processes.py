"""Children never outlive the run: a router whose parent is gone stops by itself."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_an_orphaned_router_stops_by_itself() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    pattern = f"router --listen tcp/127.0.0.1:{port}"
    parent = ("import subprocess, sys, time; "
              f"subprocess.Popen([sys.executable, '-m', 'zswarm.cli', 'router', '--listen', 'tcp/127.0.0.1:{port}']);"
              " time.sleep(2)")  # then exit without signalling it (no parent-death signal either)
    subprocess.run([sys.executable, "-c", parent], cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    left = ["?"]
    while left and time.monotonic() < deadline:
        left = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True).stdout.split()
        time.sleep(0.2)
    assert not left, f"the router outlived its parent: {left}"
