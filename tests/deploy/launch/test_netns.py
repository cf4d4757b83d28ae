"""The multi-host topology in network namespaces: paper-unicycle converges with every process on its own host."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from zswarm.analysis.disturbances import RECOVERY_TIME, judge
from zswarm.deploy.launch import netns

REPO = Path(__file__).resolve().parents[3]
REASON = netns.unavailable_reason()


@pytest.mark.skipif(REASON is not None, reason=REASON or "")
def test_paper_unicycle_converges_across_namespaces(tmp_path) -> None:
    topo = netns.Topology(f"zt{os.getpid() % 1000}", 4)
    try:
        netns.up(topo)
        for ns in topo.namespaces():
            routes = subprocess.run(["ip", "-n", ns, "route"], capture_output=True, text=True).stdout
            assert "default" not in routes  # nothing can leave the project's namespaces
        links = subprocess.run(["ip", "-n", topo.ns("hub"), "-o", "link"], capture_output=True, text=True).stdout
        assert all(("veth" in line or "bridge" in line or "lo:" in line or " br0" in line) for line in
                   links.strip().splitlines())
        run = subprocess.run(topo.wrap("ctl", [sys.executable, "-m", "zswarm.cli", "launch", "paper-unicycle",
                                               "--duration", "12", "--netns", topo.prefix, "--out", str(tmp_path),
                                               "--quiet"]), cwd=REPO, capture_output=True, text=True, timeout=240)
        assert run.returncode == 0, run.stdout + run.stderr
        stats = subprocess.run(["ip", "-n", topo.ns("hub"), "-s", "-j", "link", "show", "br0"],
                               capture_output=True, text=True).stdout
        bridged = json.loads(stats)[0]["stats64"]["rx"]["packets"]
    finally:
        netns.down(topo)
    assert not set(topo.namespaces()) & netns.existing()  # removed, also on failure
    summary = json.loads((tmp_path / "summary.json").read_text())
    d = np.loadtxt(tmp_path / "formation_error.csv", delimiter=",", skiprows=1)
    j = judge(d[:, 0], d[:, 1], summary["disturbances"], after=8.0, bound=0.05)  # see test_launch.py
    assert j.undisturbed_time >= 1.0 and j.max_error < 0.05 and j.worst_recovery <= RECOVERY_TIME, str(j)
    assert summary["contacts"] == [] and summary["crashes"] == []
    for rid, a in summary["agents"].items():  # every agent kept time (as in test_launch.py: at most 5 % missed)
        assert a["ticks"] and a["missed_ticks"] <= 0.05 * a["ticks"], (rid, a)
    assert summary["zenoh"]["router"] == topo.router_endpoint.replace("tcp/", "tls/")  # secure across hosts too
    assert summary["zenoh"]["security"].startswith("mutual TLS")
    # results from the world's ground truth, written in its own namespace; the network's view beside it
    assert summary["results_source"].startswith("ground truth") and summary["truth"]["world_closed_cleanly"]
    poses = summary["network"]["poses"]
    assert poses["received"] + poses["missing"] == poses["published"] > 4 * 100 * 12
    assert summary["network"]["foreign_poses"]["count"] == 0
    assert bridged > 1000  # the processes really talked across the bridge, host to host


def test_without_root_the_topology_explains_itself(monkeypatch) -> None:
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    assert "need root" in netns.unavailable_reason()
    with pytest.raises(netns.NetnsError, match="need root"):
        netns.up(netns.Topology("zx", 1))


@pytest.mark.skipif(REASON is not None, reason=REASON or "")
def test_a_loopback_only_namespace_has_no_way_off_the_machine_and_counts_what_its_processes_send() -> None:
    name = f"zl{os.getpid() % 10000}"
    netns.make_loopback_only(name)
    try:
        assert subprocess.run(["ip", "-n", name, "route"], capture_output=True, text=True).stdout.strip() == ""
        echo = ("import socket; s = socket.socket(); s.bind(('127.0.0.1', 0)); s.listen(); "
                "c = socket.create_connection(s.getsockname()); c.sendall(b'x' * 100); "
                "import sys; sys.exit(0)")
        assert subprocess.run(netns.wrap(name, [sys.executable, "-c", echo]), timeout=30).returncode == 0
        sent = netns.transmitted(name)
        assert set(sent) == {"lo"} and sent["lo"] >= 3  # (the handshake and the data, over its own loopback)
        outside = subprocess.run(netns.wrap(name, [sys.executable, "-c", "import socket; socket.create_connection("
                                                   "('10.0.2.2', 9), timeout=2)"]), capture_output=True, text=True)
        assert outside.returncode != 0 and "unreachable" in outside.stderr  # no route: refused by its own kernel
        with subprocess.Popen(netns.wrap(name, ["sleep", "30"])) as inside:
            try:
                deadline = time.monotonic() + 10
                while not netns.holds(name, inside.pid) and time.monotonic() < deadline:
                    time.sleep(0.02)  # (until `ip netns exec` has entered the namespace)
                assert netns.holds(name, inside.pid)
                assert not netns.holds(name, os.getpid())
            finally:
                inside.kill()
    finally:
        netns.remove(name)
    assert name not in netns.existing()
