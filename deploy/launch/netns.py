"""The multi-host topology on one machine: Linux network namespaces over a bridge (needs root); and a namespace
with loopback alone (:func:`make_loopback_only`), where ``zswarm hil`` runs the host's side of a VM run.

One namespace per host -- ``<prefix>-router``, ``<prefix>-world``, ``<prefix>-agent<i>`` and the launcher's
``<prefix>-ctl`` -- each with its own address on 10.77.0.0/24, joined by veth pairs to a bridge that
lives in its own ``<prefix>-hub`` namespace. No namespace has a default route and the bridge has no
physical port, so nothing can leave the project's namespaces. Zenoh runs over those addresses and the
CAN bus (``zswarm_udp`` with ``@ADDR``) as multicast across the bridge.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass

from zswarm.errors import ZswarmError
from zswarm.protocol.zenoh_session import PORT

SUBNET = "10.77.0"
ROUTER_PORT = PORT  # (Zenoh's, in the namespaces' own network)


class NetnsError(ZswarmError, OSError):
    """The namespaces cannot be created here (not root, no iproute2, ...)."""


def unavailable_reason() -> str | None:
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add); run as root or skip the multi-host topology"
    if shutil.which("ip") is None:
        return "iproute2's `ip` is not installed (Debian: apt install iproute2)"
    return None


@dataclass(frozen=True)
class Topology:
    prefix: str
    n_agents: int

    def ns(self, role: str) -> str:
        return f"{self.prefix}-{role}"

    @property
    def roles(self) -> dict[str, str]:
        """role -> address"""
        out = {"router": f"{SUBNET}.1", "ctl": f"{SUBNET}.2", "world": f"{SUBNET}.3"}
        out.update({f"agent{i}": f"{SUBNET}.{10 + i}" for i in range(1, self.n_agents + 1)})
        return out

    def address(self, role: str) -> str:
        return self.roles[role]

    @property
    def router_endpoint(self) -> str:
        return f"tcp/{self.address('router')}:{ROUTER_PORT}"

    def wrap(self, role: str, command: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.ns(role), *command]

    def namespaces(self) -> list[str]:
        return [self.ns("hub"), *(self.ns(r) for r in self.roles)]


def _ip(*args: str) -> None:
    result = subprocess.run(["ip", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise NetnsError(f"`ip {' '.join(args)}` failed: {result.stderr.strip()}")


def existing() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def up(topology: Topology) -> None:
    """Create every namespace, the bridge and the links; on any failure remove what was made."""
    reason = unavailable_reason()
    if reason:
        raise NetnsError(reason)
    if len(topology.roles) > 240 or len(topology.prefix) > 6:
        raise NetnsError("at most 230 agents and a prefix of at most 6 characters (interface names are short)")
    try:
        hub = topology.ns("hub")
        _ip("netns", "add", hub)
        _ip("-n", hub, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
        _ip("-n", hub, "link", "set", "br0", "up")
        for role, address in topology.roles.items():
            ns = topology.ns(role)
            _ip("netns", "add", ns)
            port = f"h{address.rsplit('.', 1)[1]}"
            _ip("-n", hub, "link", "add", port, "type", "veth", "peer", "name", "veth0", "netns", ns)
            _ip("-n", hub, "link", "set", port, "master", "br0", "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "addr", "add", f"{address}/24", "dev", "veth0")
            _ip("-n", ns, "link", "set", "veth0", "multicast", "on", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "veth0")
    except NetnsError:
        down(topology)
        raise


def down(topology: Topology) -> None:
    """Remove every namespace of the topology (their links go with them). Safe to repeat."""
    present = existing()
    for ns in topology.namespaces():
        if ns in present:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def make_loopback_only(name: str) -> None:
    """A namespace ``name`` with nothing but its own loopback, up: what runs in it has no way off the machine
    (``zswarm hil`` runs the host's router, QEMU and its relays there)."""
    reason = unavailable_reason()
    if reason:
        raise NetnsError(reason)
    _ip("netns", "add", name)
    try:
        _ip("-n", name, "link", "set", "lo", "up")
    except NetnsError:
        subprocess.run(["ip", "netns", "del", name], capture_output=True)
        raise


def remove(name: str) -> None:
    """Remove namespace ``name`` if it is there. Safe to repeat."""
    if name in existing():
        _ip("netns", "del", name)


def wrap(name: str, command: list[str]) -> list[str]:
    """``command`` run in namespace ``name``."""
    return ["ip", "netns", "exec", name, *command]


def transmitted(name: str) -> dict[str, int]:
    """Interface -> packets it sent, for the interfaces of namespace ``name`` that are up or have sent anything
    (``ip -s -j link``; a kernel with tunnel modules gives every namespace their fallback devices, down)."""
    result = subprocess.run(["ip", "-n", name, "-s", "-j", "link", "show"], capture_output=True, text=True)
    if result.returncode != 0:
        raise NetnsError(f"`ip -n {name} -s -j link show` failed: {result.stderr.strip()}")
    out = {}
    for link in json.loads(result.stdout):
        sent = int(link.get("stats64", {}).get("tx", {}).get("packets", 0))
        if sent or "UP" in link.get("flags", []):
            out[link["ifname"]] = sent
    return out


def holds(name: str, pid: int) -> bool:
    """Whether process ``pid`` lives in namespace ``name`` (the same namespace inode)."""
    try:
        return os.stat(f"/proc/{pid}/ns/net").st_ino == os.stat(f"/run/netns/{name}").st_ino
    except OSError:
        return False
