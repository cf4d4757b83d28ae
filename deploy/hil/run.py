"""``zswarm hil``: the swarm's wheel commands on a real Linux SocketCAN bus, one vcan per robot, checked.

Where this kernel has vcan (``ip link add ... type vcan`` works: root or CAP_NET_ADMIN) it runs here. Otherwise
it boots the VM of :mod:`.vm` and runs there (:func:`inside`): the world's emulated ODrive axes and every
agent on ``socketcan`` ``vcan<id>``, can-utils' ``candump -l`` logging every bus, one launch with an agent
killed (SIGKILL) and restarted. In the VM, where Python runs some 25 times slower under emulation, the mission
clock runs ``time_scale`` times slower than the wall clock (every rate, timeout and watchdog with it: the same
closed loop, only slower), and the processes reach the host's router, the only thing outside, through QEMU's
user-mode network restricted to that one forwarded port. The host then checks the logs
(:mod:`zswarm.analysis.hil`) and that nothing of the run could leave the machine: as root its host side runs in
a network namespace with loopback alone.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from zswarm.errors import ZswarmError

SWARM = "hil"


class HilError(ZswarmError, RuntimeError):
    """A HIL run could not be made (vcan, candump or the router would not start; the VM's run failed)."""


VCAN = "vcan{id}"


@dataclass(frozen=True)
class HilOptions:
    out: Path
    scenario: str = "paper-unicycle"
    duration: float = 28.0  # mission s
    kill: float = 20.0  # mission s: SIGKILL of agent KILLED ...
    restart: float = 21.0  # ... and its restart
    killed: int = 2
    time_scale: float = 1.0
    router: str | None = None  # inside the VM: the host's router; None: the launch starts its own
    certs: Path | None = None
    ready_timeout: float = 600.0  # s for every process to start (Python under emulation is slow)
    softirq_realtime: int = 0  # SCHED_FIFO for the kernel's ksoftirqd threads during the run (the VM); 0: leave them


# In the VM, the kernel's softirq threads above the world's and the agents' SCHED_FIFO (10, 5), as PREEMPT_RT
# systems run their interrupt threads at 50. A frame written to a vcan is handed to the sockets by the NET_RX
# softirq; under emulation a softirq pass often runs out of its time and the rest is left to ksoftirqd, which at
# normal priority waits for the real-time processes: measured, frames reached candump (and the world) up to
# 42 ms (mission) late, and one restarted axis was re-armed two heartbeats late.
VM_SOFTIRQ_REALTIME = 50


def vcan_unavailable_reason() -> str | None:
    """None when vcan interfaces can be made here, else why not (probed with a throwaway interface)."""
    if os.geteuid() != 0:
        return "making vcan interfaces needs root (or CAP_NET_ADMIN)"
    if shutil.which("ip") is None:
        return "iproute2's ip is not installed (Debian: apt-get install iproute2)"
    if shutil.which("modprobe") is not None:
        subprocess.run(["modprobe", "vcan"], capture_output=True)
    probe = "zswarmprobe0"
    done = subprocess.run(["ip", "link", "add", "dev", probe, "type", "vcan"], capture_output=True, text=True)
    if done.returncode != 0:
        return f"this kernel has no vcan ({done.stderr.strip() or 'ip link add ... type vcan failed'})"
    subprocess.run(["ip", "link", "del", probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise HilError(f"ip {' '.join(args)}: {done.stderr.strip()}")


def make_vcans(ids: list[int]) -> list[str]:
    names = [VCAN.format(id=i) for i in ids]
    for name in names:
        subprocess.run(["ip", "link", "del", name], capture_output=True)  # (left over from a stopped run)
        _ip("link", "add", "dev", name, "type", "vcan")
        _ip("link", "set", "up", name)
    return names


def remove_vcans(names: list[str]) -> None:
    for name in names:
        subprocess.run(["ip", "link", "del", name], capture_output=True)


def softirq_threads() -> list[int]:
    """The kernel's softirq threads (``ksoftirqd/N``), by pid."""
    pids = []
    for proc in Path("/proc").iterdir():
        with contextlib.suppress(OSError):
            if proc.name.isdigit() and (proc / "comm").read_text().startswith("ksoftirqd/"):
                pids.append(int(proc.name))
    return sorted(pids)


@contextlib.contextmanager
def realtime_for(pids: list[int], priority: int) -> Iterator[list[str]]:
    """SCHED_FIFO ``priority`` for these threads while the block runs (0: untouched), their policies restored
    after; what was done, in words (``make hil`` gives it the VM's ksoftirqd threads)."""
    if priority <= 0:
        yield []
        return
    before, said = {}, []
    for pid in pids:
        try:
            before[pid] = (os.sched_getscheduler(pid), os.sched_getparam(pid).sched_priority)
            os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
            said.append(f"{pid}: SCHED_FIFO {priority}")
        except OSError as err:
            said.append(f"{pid}: {err}")
    try:
        yield said
    finally:
        for pid, (policy, prio) in before.items():
            with contextlib.suppress(OSError):
                os.sched_setscheduler(pid, policy, os.sched_param(prio))


def fresh_folders(out: Path) -> tuple[Path, Path]:
    """The launch's folder and candump's, emptied of an earlier run's: the agents append to their tick logs
    (a restarted agent's second run follows its first), so a second ``make hil`` would read two runs per agent."""
    run, logs = out / "run", out / "candump"
    shutil.rmtree(run, ignore_errors=True)
    logs.mkdir(parents=True, exist_ok=True)
    for old in logs.glob("candump-*.log"):
        old.unlink()
    return run, logs


def inside(opts: HilOptions) -> dict[str, Any]:
    """The run where vcan exists (natively or in the VM): buses up, candump on, one launch, buses down."""
    from zswarm.deploy.launch.launcher import launch
    from zswarm.deploy.launch.plan import Fault, LaunchOptions
    from zswarm.scenarios.loader import load_scenario, with_time_scale

    scenario = with_time_scale(load_scenario(opts.scenario), opts.time_scale)
    ids = list(range(1, scenario.n_robots + 1))
    run, logs = fresh_folders(opts.out)
    buses = make_vcans(ids)
    dump = subprocess.Popen(["candump", "-l", *buses], cwd=logs, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    started = time.time()
    with contextlib.ExitStack() as stack:
        stack.callback(_stop_candump, dump, buses)
        softirqs = stack.enter_context(realtime_for(softirq_threads(), opts.softirq_realtime))
        time.sleep(0.5)
        if dump.poll() is not None:
            raise HilError(f"candump exited at once: {dump.stderr.read().decode() if dump.stderr else ''}")
        summary = launch(scenario, LaunchOptions(
            out=run, duration=opts.duration, swarm=SWARM, progress=False, reference=False,
            faults=[Fault("kill", opts.killed, opts.kill), Fault("restart", opts.killed, opts.restart)],
            agent_args=["--tick-log", str(run / "logs" / "agent{id}-ticks.csv")],
            router=opts.router, certs=opts.certs,
            can_interface="socketcan", can_channel=VCAN, ready_timeout=opts.ready_timeout))
    facts = {"buses": buses, "time_scale": opts.time_scale, "wall_s": time.time() - started, "softirqs": softirqs,
             "options": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(opts).items()},
             "summary": {k: summary.get(k) for k in ("contacts", "min_distance", "settle_time", "exit_codes",
                                                     "crashes", "events", "overload", "end_time", "disturbances",
                                                     "watchdog_trips")}}
    (opts.out / "inside.json").write_text(json.dumps(facts, indent=1) + "\n", encoding="utf-8")
    return facts


def _stop_candump(dump: subprocess.Popen[bytes], buses: list[str]) -> None:
    dump.send_signal(signal.SIGINT)  # candump flushes its log and exits
    try:
        dump.wait(10)
    except subprocess.TimeoutExpired:
        dump.kill()
    remove_vcans(buses)


def _tx_packets() -> dict[str, int]:
    """Transmit counters of the interfaces the default routes go out of (eth0 here): the way off the machine."""
    devices = set()
    try:
        for line in Path("/proc/net/route").read_text().splitlines()[1:]:
            fields = line.split()
            if len(fields) > 1 and fields[1] == "00000000":
                devices.add(fields[0])
    except OSError:
        pass
    out = {}
    for dev in sorted(devices or {"eth0"}):
        try:
            out[dev] = int(Path(f"/sys/class/net/{dev}/statistics/tx_packets").read_text())
        except (OSError, ValueError):
            continue
    return out


def guest_script(opts: HilOptions, environment: dict[str, str]) -> str:
    """``guest.sh``: the same zswarm, from the host's root, with ``--inside``."""
    args = ["-m", "zswarm.cli", "hil", "--inside", "--out", str(opts.out), "--scenario", opts.scenario,
            "--duration", repr(opts.duration), "--kill", repr(opts.kill), "--restart", repr(opts.restart),
            "--time-scale", repr(opts.time_scale), "--ready-timeout", repr(opts.ready_timeout),
            "--softirq-realtime", str(opts.softirq_realtime)]
    if opts.router:
        args += ["--router", opts.router]
    if opts.certs:
        args += ["--certs", str(opts.certs)]
    env = " ".join(f"{k}={shlex.quote(v)}" for k, v in environment.items())
    return f"export {env}\ncd /tmp\nexec {shlex.quote(sys.executable)} {' '.join(map(shlex.quote, args))}\n"


def _font_cache(cache: Path) -> Path:
    """Matplotlib's font cache, built here once: under emulation building it takes minutes at every boot."""
    folder = cache / "matplotlib"
    if not any(folder.glob("fontlist-*.json")):
        subprocess.run([sys.executable, "-c", "import matplotlib.font_manager"], check=True, capture_output=True,
                       env={**os.environ, "MPLCONFIGDIR": str(folder)})
    return folder


def in_vm(opts: HilOptions, cache: Path, timeout: float) -> dict[str, Any]:
    """Boot the VM with the host's router on a forwarded port, run :func:`inside` there, report the boot.

    As root the host's side of the run (the router, QEMU and its socat relays) lives in a network namespace of
    its own with nothing but loopback, so no packet of the run can leave the machine; without root it runs in
    the host's namespace and only the machine's transmit counters speak for it
    (:func:`zswarm.analysis.hil.network_check`)."""
    from zswarm.deploy.certs.make import make_certs
    from zswarm.deploy.hil import vm
    from zswarm.deploy.launch import netns
    from zswarm.deploy.launch.processes import Child, free_port, stop_in_order, zswarm_command
    from zswarm.scenarios.loader import load_scenario

    t0 = time.monotonic()
    assets = vm.prepare(cache)  # (in the host's namespace: it may fetch packages)
    prepared = time.monotonic() - t0
    n = load_scenario(opts.scenario).n_robots
    certs = opts.out / "certs"
    make_certs(certs, SWARM, n, router_names=[vm.ROUTER_ADDRESS])
    port = free_port()
    ns, no_netns = _own_namespace()
    wrap: Callable[[list[str]], list[str]] = (lambda c: c) if ns is None else (lambda c: netns.wrap(ns, c))
    router = Child("router", wrap(zswarm_command("router", "--listen", f"tls/127.0.0.1:{port}", "--zenoh-certs",
                                                 str(certs), "--swarm", SWARM, "--robots", str(n))),
                   opts.out / "router.log")
    guest = HilOptions(**{**asdict(opts), "router": f"tls/{vm.ROUTER_ADDRESS}:{port}", "certs": certs,
                          "softirq_realtime": VM_SOFTIRQ_REALTIME})
    fonts = _font_cache(cache)
    env = {"HOME": "/tmp", "MPLCONFIGDIR": "/tmp/matplotlib", "PYTHONDONTWRITEBYTECODE": "1",
           "ZSWARM_CERTS_CACHE": "/tmp/zswarm-certs", "PATH": os.environ.get("PATH", "/usr/bin:/bin")}
    try:
        router.start()
        try:
            _wait_for_router(wrap, port, router)
            router_in_netns = ns is not None and router.proc is not None and netns.holds(ns, router.proc.pid)
            before, ns_before = _tx_packets(), netns.transmitted(ns) if ns else {}
            script = f"cp -r {shlex.quote(str(fonts))} /tmp/matplotlib\n" + guest_script(guest, env)
            needs = [Path(__file__).resolve().parents[2], Path(sys.prefix), cache]  # the code, the venv, fonts
            run = vm.run(assets, opts.out, script, router_port=port, timeout=timeout, needs=needs,
                         prefix=wrap([]))
            after, ns_after = _tx_packets(), netns.transmitted(ns) if ns else {}
        finally:
            stop_in_order([[router]])
        network = {"netns": ns, "no_netns": no_netns, "host_tx_before": before, "host_tx_after": after,
                   "router_in_netns": router_in_netns,  # (what the VM's run sent, interface by interface)
                   "netns_tx": {dev: n - ns_before.get(dev, 0) for dev, n in ns_after.items()}}
    finally:
        if ns is not None:
            try:
                netns.remove(ns)
            except netns.NetnsError as err:  # (left behind, said; the run's own outcome is what is reported)
                print(f"zswarm hil: the network namespace {ns} could not be removed: {err}", file=sys.stderr)
    leftovers = _leftovers([f"TCP:127.0.0.1:{port}", str(assets.initrd)])
    if run.exit_status != 0:
        tail = "\n".join(run.console.splitlines()[-30:])
        raise HilError(f"the HIL run in the VM {'timed out' if run.timed_out else 'failed'} "
                          f"(guest exit {run.exit_status}; console: {opts.out / 'console.log'}):\n{tail}")
    return {"where": "vm", "prepare_s": prepared, "vm_wall_s": run.wall, "kernel": assets.kernel.name,
            "network": network, "leftovers": leftovers}


def _own_namespace() -> tuple[str | None, str | None]:
    """A network namespace for the host's side of the run, loopback alone (its name), or why there is none."""
    from zswarm.deploy.launch import netns

    reason = netns.unavailable_reason()
    if reason:
        return None, reason
    name = f"zswarm-hil-{os.getpid()}"
    netns.remove(name)  # (one a run killed before its cleanup left, under a pid used again)
    try:
        netns.make_loopback_only(name)
    except netns.NetnsError as err:
        return None, f"no network namespace could be made ({err})"
    return name, None


def _wait_for_router(wrap: Callable[[list[str]], list[str]], port: int, router: Any, timeout: float = 30.0) -> None:
    """Until the router accepts connections on 127.0.0.1:port of its namespace, asked from inside it."""
    probe = (f"import socket, sys, time\nend = time.monotonic() + {timeout!r}\nwhile time.monotonic() < end:\n"
             f"    with socket.socket() as s:\n        if s.connect_ex(('127.0.0.1', {port})) == 0:\n"
             "            sys.exit(0)\n    time.sleep(0.05)\nsys.exit(1)\n")
    try:
        done = subprocess.run(wrap([sys.executable, "-c", probe]), capture_output=True, text=True,
                              timeout=timeout + 30.0)
        ok, said = done.returncode == 0, done.stderr.strip()
    except subprocess.TimeoutExpired:
        ok, said = False, f"the probe itself did not end within {timeout + 30.0:g} s"
    if not ok:
        raise HilError(f"the host's router did not listen on 127.0.0.1:{port} within {timeout:g} s"
                       f"{f' ({said})' if said else ''}: {''.join(router.last_lines())}")


def _leftovers(marks: list[str], grace: float = 5.0) -> list[str]:
    """Processes of the run still alive on the host after it (QEMU, a socat relay): killed, and named."""
    deadline = time.monotonic() + grace
    while True:
        found = {}
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit() or int(proc.name) == os.getpid():
                continue
            try:
                cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if any(m in cmdline for m in marks):
                found[int(proc.name)] = cmdline.strip()
        if not found or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    for pid in found:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    return [f"{pid}: {cmd[:120]}" for pid, cmd in found.items()]
