"""The HIL VM's parts that need no VM: the initramfs archive, the module closure, QEMU's command line."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from zswarm.deploy.hil import vm
from zswarm.deploy.hil.run import HilOptions, guest_script


def _ko(path: Path, depends: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"\x7fELF....\0license=GPL\0depends=" + depends.encode() + b"\0name=x\0vermagic=6.1\0")
    return path


def test_the_module_closure_puts_dependencies_first_and_names_a_missing_one(tmp_path: Path) -> None:
    mods = tmp_path / "kernel"
    _ko(mods / "net/can/can.ko", "")
    _ko(mods / "net/can/can-raw.ko", "can")
    _ko(mods / "drivers/net/can/vcan.ko", "can-dev")
    _ko(mods / "drivers/net/can/dev/can-dev.ko", "")
    _ko(mods / "drivers/virtio/virtio.ko", "")
    _ko(mods / "drivers/virtio/virtio_ring.ko", "")
    _ko(mods / "drivers/virtio/virtio_pci.ko", "virtio,virtio_ring")
    order = [p.stem for p in vm.module_closure(mods, ("virtio_pci", "vcan", "can_raw"))]
    assert order == ["virtio", "virtio_ring", "virtio_pci", "can-dev", "vcan", "can", "can-raw"]
    _ko(mods / "fs/9p/9p.ko", "netfs,9pnet")
    with pytest.raises(vm.VmError, match=r"'netfs' \(needed by 9p\)"):
        vm.module_closure(mods, ("9p",))


@pytest.mark.skipif(shutil.which("busybox") is None, reason="busybox (busybox-static) is not installed")
def test_the_newc_archive_is_what_cpio_reads(tmp_path: Path) -> None:
    entries = [("bin", 0o755, None), ("bin/tool", 0o755, b"#!/bin/sh\necho hi\n"), ("init", 0o755, b"x" * 4097),
               ("modules", 0o644, b"")]
    archive = tmp_path / "a.cpio"
    archive.write_bytes(vm.newc(entries))
    listed = subprocess.run(["busybox", "cpio", "-t"], stdin=archive.open("rb"), capture_output=True, text=True)
    assert listed.stdout.split() == ["bin", "bin/tool", "init", "modules"], listed.stderr
    out = tmp_path / "x"
    out.mkdir()
    subprocess.run(["busybox", "cpio", "-i", "-d"], stdin=archive.open("rb"), cwd=out, check=True,
                   capture_output=True)
    assert (out / "init").read_bytes() == b"x" * 4097 and (out / "bin" / "tool").stat().st_mode & 0o777 == 0o755


def test_qemu_runs_emulated_with_the_host_read_only_and_one_restricted_forward(tmp_path: Path) -> None:
    assets = vm.VmAssets(tmp_path / "vmlinuz", tmp_path / "initrd.gz")
    cmd = vm.boot_command(assets, tmp_path, router_port=7555)
    text = " ".join(cmd)
    assert "-accel tcg" in text and "kvm" not in text
    assert "local,id=host,path=/,security_model=none,readonly=on" in text
    net = cmd[cmd.index("-netdev") + 1]
    assert net.startswith("user,") and "restrict=on" in net and "hostfwd" not in net
    assert f"guestfwd=tcp:{vm.ROUTER_ADDRESS}:7555-cmd:socat STDIO TCP:127.0.0.1:7555" in net
    assert "-nic none" in " ".join(vm.boot_command(assets, tmp_path, router_port=None))


def test_the_guest_runs_the_same_zswarm_inside_with_the_hosts_router(tmp_path: Path) -> None:
    opts = HilOptions(out=tmp_path, time_scale=10.0, router=f"tls/{vm.ROUTER_ADDRESS}:7555", certs=tmp_path / "c")
    script = guest_script(opts, {"HOME": "/tmp"})
    assert "export HOME=/tmp" in script
    assert "-m zswarm.cli hil --inside" in script and "--time-scale 10.0" in script
    assert f"--router tls/{vm.ROUTER_ADDRESS}:7555" in script and f"--certs {tmp_path / 'c'}" in script


def test_the_guest_gives_the_kernels_softirq_threads_a_priority_above_the_swarms() -> None:
    from zswarm.deploy.hil.run import VM_SOFTIRQ_REALTIME, softirq_threads
    from zswarm.runtime.priority import AGENT_REALTIME, WORLD_REALTIME

    assert max(WORLD_REALTIME, AGENT_REALTIME) < VM_SOFTIRQ_REALTIME
    assert "--softirq-realtime 50" in guest_script(HilOptions(out=Path("/x"), softirq_realtime=50), {})
    names = {Path(f"/proc/{pid}/comm").read_text().strip() for pid in softirq_threads()}
    assert names and all(n.startswith("ksoftirqd/") for n in names)  # (Linux has one per CPU)


@pytest.mark.skipif(os.geteuid() != 0, reason="setting SCHED_FIFO needs root (or CAP_SYS_NICE)")
def test_threads_are_real_time_for_the_block_and_as_they_were_after() -> None:
    from zswarm.deploy.hil.run import realtime_for

    proc = subprocess.Popen(["sleep", "30"])  # a thread of our own stands in for ksoftirqd
    try:
        before = (os.sched_getscheduler(proc.pid), os.sched_getparam(proc.pid).sched_priority)
        with realtime_for([proc.pid], 3) as said:
            assert said == [f"{proc.pid}: SCHED_FIFO 3"]
            assert (os.sched_getscheduler(proc.pid), os.sched_getparam(proc.pid).sched_priority) == (os.SCHED_FIFO, 3)
        assert (os.sched_getscheduler(proc.pid), os.sched_getparam(proc.pid).sched_priority) == before
        with realtime_for([proc.pid], 0) as said:  # 0: untouched
            assert said == [] and os.sched_getscheduler(proc.pid) == before[0]
    finally:
        proc.kill()
        proc.wait()


def test_a_second_run_starts_from_empty_folders(tmp_path: Path) -> None:
    from zswarm.deploy.hil.run import fresh_folders

    (tmp_path / "run" / "logs").mkdir(parents=True)
    (tmp_path / "run" / "logs" / "agent2-ticks.csv").write_text("t,v,r\n")  # an earlier run's tick log
    (tmp_path / "candump").mkdir()
    (tmp_path / "candump" / "candump-2026-12-19_182500.log").write_text("")
    (tmp_path / "certs").mkdir()  # made for this run before it: kept
    run, logs = fresh_folders(tmp_path)
    assert not run.exists() and logs.is_dir() and list(logs.iterdir()) == [] and (tmp_path / "certs").is_dir()


def test_missing_packages_are_named_with_the_command_that_installs_them(monkeypatch) -> None:
    from zswarm.deploy import host_packages

    monkeypatch.setattr(host_packages.shutil, "which", lambda cmd: None if cmd in ("socat", "candump") else "/x")
    assert vm.missing_packages() == ["can-utils", "socat"]
    monkeypatch.setattr(host_packages.os, "geteuid", lambda: 1000)
    with pytest.raises(vm.VmError, match=r"sudo apt-get install -y --no-install-recommends can-utils socat"):
        vm.ensure_packages()


def test_a_process_the_run_left_behind_is_found_named_and_killed() -> None:
    from zswarm.deploy.hil.run import _leftovers

    mark = "987.654321"  # a relay or QEMU would carry the router's port or the initramfs path in its command line
    proc = subprocess.Popen(["sleep", mark])
    try:
        found = _leftovers([mark], grace=0.2)
        assert len(found) == 1 and found[0].startswith(f"{proc.pid}: sleep {mark}")
        assert proc.wait(5) == -9
    finally:
        proc.kill()
    assert _leftovers([mark], grace=0.2) == []



def test_folders_under_the_guests_tmpfs_are_shown_to_it_at_their_own_paths(tmp_path: Path) -> None:
    # seen in CI's clone under /tmp: the guest's tmpfs on /tmp hid the checkout's .venv (exit 127)
    clone = Path("/tmp/ci-clone")
    keep = vm.hidden_folders([clone, clone / ".venv", Path("/usr"), Path("/run/x"), clone / ".cache" / "hil"])
    assert keep == [Path("/run/x"), clone]  # outermost once, only what a tmpfs hides
    with pytest.raises(vm.VmError, match="space or a comma"):
        vm.hidden_folders([Path("/tmp/a b")])
    assets = vm.VmAssets(tmp_path / "vmlinuz", tmp_path / "initrd.gz")
    cmd = vm.boot_command(assets, tmp_path, router_port=None, keep=keep)
    text = " ".join(cmd)
    assert f"local,id=keep1,path={clone},security_model=none,readonly=on" in text
    assert f"zswarm.keep=/run/x,{clone}" in cmd[cmd.index("-append") + 1]
    assert "zswarm.keep" not in " ".join(vm.boot_command(assets, tmp_path, router_port=None))
