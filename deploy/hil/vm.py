"""A Linux VM with SocketCAN, for hardware-in-the-loop runs on a kernel without CAN (adapter: QEMU).

Built from Debian's packages, nothing else: the kernel of ``linux-image-amd64`` (fetched with ``apt-get
download`` and unpacked, not installed), an initramfs of static busybox, :file:`vm_init.sh` and the modules
it needs (virtio, 9p, CAN, vcan, resolved from each module's own ``depends=``), written here in the cpio
``newc`` format. The guest runs no distribution of its own: it mounts the host's root read-only over
virtio-9p (the same Python, the same ``.venv``, the same can-utils) and the run's folder read-write at its
own path, and runs that folder's ``guest.sh`` in a chroot. QEMU's software emulation (TCG): this machine's
``/dev/kvm`` does not boot a stock kernel.

Networking is QEMU's user mode with ``restrict=on``: the guest reaches nothing but one forwarded port
(``ROUTER_ADDRESS:port`` in the guest, a relay to the host's loopback), or no NIC at all.
"""

from __future__ import annotations

import gzip
import re
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from zswarm.deploy import host_packages
from zswarm.errors import ZswarmError

# the host's commands the VM needs -> the Debian package that has it (the guest uses the host's root)
PACKAGES = {"qemu-system-x86_64": "qemu-system-x86", "busybox": "busybox-static", "candump": "can-utils",
            "socat": "socat"}
MODULES = ("virtio_pci", "virtio_net", "9p", "9pnet_virtio", "vcan", "can-raw")
KERNEL_META = "linux-image-amd64"
GUEST_ADDRESS = "10.0.2.15"
ROUTER_ADDRESS = "10.0.2.100"  # where the guest finds the host's router (QEMU guestfwd)
GUEST_TMPFS = (Path("/tmp"), Path("/run"))  # the guest mounts its own tmpfs there (vm_init.sh)
INIT = Path(__file__).with_name("vm_init.sh")


class VmError(ZswarmError, RuntimeError):
    """The VM cannot be built or booted here (the message says what is missing and how to get it)."""


def missing_packages() -> list[str]:
    return host_packages.missing(PACKAGES)


def ensure_packages() -> None:
    """Install what is missing with apt-get (root), or say exactly what to install."""
    problem = host_packages.install(missing_packages())
    if problem is not None:
        raise VmError(f"the HIL VM {problem}")


def kernel_package() -> str:
    """The versioned kernel package that Debian's ``linux-image-amd64`` depends on now."""
    done = subprocess.run(["apt-cache", "depends", KERNEL_META], capture_output=True, text=True)
    found = re.findall(r"Depends:\s*(linux-image-\S+)", done.stdout)
    if done.returncode != 0 or not found:
        raise VmError(f"apt-cache depends {KERNEL_META} names no kernel (is apt's package list there? "
                      f"run apt-get update): {done.stderr.strip()}")
    return found[0]


def fetch_kernel(cache: Path) -> Path:
    """The unpacked kernel package in ``cache`` (downloaded once; no root needed)."""
    package = kernel_package()
    root = cache / package
    if (root / ".unpacked").exists():
        return root
    download = cache / "download"
    shutil.rmtree(download, ignore_errors=True)
    download.mkdir(parents=True)
    done = subprocess.run(["apt-get", "download", package], cwd=download, capture_output=True, text=True)
    debs = list(download.glob("*.deb"))
    if done.returncode != 0 or not debs:
        raise VmError(f"apt-get download {package} failed: {done.stderr.strip()[-400:]}")
    shutil.rmtree(root, ignore_errors=True)
    subprocess.run(["dpkg-deb", "-x", str(debs[0]), str(root)], check=True)
    shutil.rmtree(download)
    (root / ".unpacked").touch()
    return root


def _modules_dir(kernel_root: Path) -> Path:
    found = sorted((kernel_root / "lib" / "modules").glob("*/kernel"))
    if not found:
        raise VmError(f"no lib/modules/*/kernel in {kernel_root}")
    return found[0]


def module_closure(modules: Path, names: tuple[str, ...]) -> list[Path]:
    """The ``.ko`` files for ``names`` and everything they depend on, dependencies first (read from each
    module's ``.modinfo`` ``depends=``, as depmod would; names compare with ``-`` and ``_`` alike)."""
    index = {p.name.removesuffix(".ko").replace("-", "_"): p for p in modules.rglob("*.ko")}
    order: list[Path] = []
    seen: set[str] = set()

    def visit(name: str, chain: tuple[str, ...]) -> None:
        key = name.replace("-", "_")
        if key in seen:
            return
        if key not in index:
            raise VmError(f"kernel module {name!r} (needed by {' <- '.join(chain) or 'the VM'}) is not in {modules}")
        seen.add(key)
        found = re.search(rb"(?:^|\0)depends=([^\0]*)\0", index[key].read_bytes())
        for dep in (found.group(1).decode().split(",") if found else []):
            if dep:
                visit(dep, (name, *chain))
        order.append(index[key])

    for n in names:
        visit(n, ())
    return order


def newc(entries: list[tuple[str, int, bytes | None]]) -> bytes:
    """A cpio archive in the kernel's ``newc`` format: (path, mode bits, data; None for a directory)."""
    out = bytearray()

    def record(ino: int, name: str, mode: int, data: bytes) -> None:
        name_b = name.encode() + b"\0"
        fields = (ino, mode, 0, 0, 1, 0, len(data), 0, 0, 0, 0, len(name_b), 0)
        out.extend(b"070701" + b"".join(b"%08X" % f for f in fields) + name_b)
        out.extend(b"\0" * (-len(out) % 4))
        out.extend(data)
        out.extend(b"\0" * (-len(out) % 4))

    for ino, (path, perm, data) in enumerate(entries, start=1):
        record(ino, path, (0o040000 if data is None else 0o100000) | perm, data or b"")
    record(0, "TRAILER!!!", 0, b"")
    return bytes(out)


def build_initramfs(kernel_root: Path, out: Path) -> Path:
    busybox = shutil.which("busybox")
    if busybox is None:
        raise VmError("busybox is not installed (Debian: apt-get install busybox-static)")
    if b"/ld-linux" in Path(busybox).read_bytes()[:4096]:  # a program interpreter: dynamically linked
        raise VmError(f"{busybox} is dynamically linked; the initramfs needs Debian's busybox-static")
    modules = module_closure(_modules_dir(kernel_root), MODULES)
    entries: list[tuple[str, int, bytes | None]] = [(d, 0o755, None) for d in ("bin", "proc", "sys", "dev", "lib")]
    entries += [("bin/busybox", 0o755, Path(busybox).read_bytes()), ("init", 0o755, INIT.read_bytes())]
    entries += [(f"lib/{m.name}", 0o644, m.read_bytes()) for m in modules]
    entries.append(("modules", 0o644, "".join(f"/lib/{m.name}\n" for m in modules).encode()))
    out.write_bytes(gzip.compress(newc(entries), compresslevel=6))
    return out


@dataclass(frozen=True)
class VmAssets:
    kernel: Path
    initrd: Path


def prepare(cache: Path) -> VmAssets:
    """Install the host's packages if missing (root), fetch the kernel, build the initramfs: cached in
    ``cache`` (rebuilt when the init script or the kernel changes)."""
    ensure_packages()
    cache.mkdir(parents=True, exist_ok=True)
    root = fetch_kernel(cache)
    kernels = sorted((root / "boot").glob("vmlinuz-*"))
    if not kernels:
        raise VmError(f"no boot/vmlinuz-* in {root}")
    initrd = cache / f"initrd-{root.name}.gz"
    if not initrd.exists() or initrd.stat().st_mtime < INIT.stat().st_mtime:
        build_initramfs(root, initrd)
    return VmAssets(kernels[0], initrd)


@dataclass
class VmRun:
    exit_status: int | None  # the guest script's (None: the guest never said: crashed, timed out)
    console: str
    wall: float
    timed_out: bool


def hidden_folders(folders: list[Path]) -> list[Path]:
    """Of the host folders the guest needs, those its own tmpfs on /tmp and /run would hide (a checkout or a venv
    under /tmp): outermost first, each once. Refused: a path the kernel command line cannot carry."""
    keep: list[Path] = []
    for folder in sorted({f.resolve() for f in folders}):
        if not any(folder.is_relative_to(t) for t in GUEST_TMPFS) or any(folder.is_relative_to(k) for k in keep):
            continue
        if any(c.isspace() or c == "," for c in str(folder)):
            raise VmError(f"the HIL VM cannot show {folder} to the guest: its path has a space or a comma")
        keep.append(folder)
    return keep


def boot_command(assets: VmAssets, share: Path, *, router_port: int | None, memory: str = "2G",
                 cpus: int = 2, keep: list[Path] | None = None) -> list[str]:
    """QEMU's command line: TCG, serial console on stdio, the host's root and ``share`` over 9p, and
    either no network or user mode restricted to one forward (guest ``ROUTER_ADDRESS:port`` -> the host's
    ``127.0.0.1:port``, through socat, a connection each). ``keep``: host folders under /tmp or /run
    (:func:`hidden_folders`), shown read-only at their own paths over the guest's tmpfs."""
    if router_port is None:
        net = ["-nic", "none"]
    else:
        relay = f"cmd:socat STDIO TCP:127.0.0.1:{router_port}"
        net = ["-netdev", f"user,id=n0,restrict=on,net=10.0.2.0/24,guestfwd=tcp:{ROUTER_ADDRESS}:{router_port}-{relay}",
               "-device", "virtio-net-pci,netdev=n0,romfile="]  # (no iPXE: nothing boots from the network)
    kept: list[str] = []
    for k, folder in enumerate(keep or []):
        kept += ["-fsdev", f"local,id=keep{k},path={folder},security_model=none,readonly=on,multidevs=remap",
                 "-device", f"virtio-9p-pci,fsdev=keep{k},mount_tag=keep{k}"]
    append = f"console=ttyS0 quiet panic=-1 zswarm.share={share} zswarm.address={GUEST_ADDRESS}"
    if keep:
        append += f" zswarm.keep={','.join(map(str, keep))}"
    return ["qemu-system-x86_64", "-M", "pc", "-accel", "tcg,thread=multi", "-cpu", "max", "-m", memory,
            "-smp", str(cpus), "-nographic", "-no-reboot", "-serial", "stdio", "-monitor", "none",
            "-kernel", str(assets.kernel), "-initrd", str(assets.initrd), "-append", append,
            "-fsdev", "local,id=host,path=/,security_model=none,readonly=on,multidevs=remap",
            "-device", "virtio-9p-pci,fsdev=host,mount_tag=host",
            "-fsdev", f"local,id=share,path={share},security_model=none,multidevs=remap",
            "-device", "virtio-9p-pci,fsdev=share,mount_tag=share", *kept, *net]


def run(assets: VmAssets, share: Path, script: str, *, router_port: int | None = None, timeout: float = 1200.0,
        cpus: int = 2, memory: str = "2G", needs: list[Path] | None = None, prefix: list[str] | None = None) -> VmRun:
    """Boot, run ``script`` (sh) as the guest's ``share/guest.sh``, power off; the console is kept in
    ``share/console.log``. The guest's processes end with it: nothing it started outlives the run.
    ``needs``: the host folders the script uses (the checkout, the venv, the cache), wherever they are;
    ``prefix``: what QEMU's command runs under (``ip netns exec NAME``)."""
    share = share.resolve()
    (share / "guest.sh").write_text(script, encoding="utf-8")
    (share / "guest.exit").unlink(missing_ok=True)
    command = [*(prefix or []), *boot_command(assets, share, router_port=router_port, cpus=cpus, memory=memory,
                                              keep=hidden_folders(needs or []))]
    start = time.monotonic()
    with (share / "console.log").open("w", encoding="utf-8") as log:
        proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        try:
            proc.wait(timeout)
            timed_out = False
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            timed_out = True
    console = (share / "console.log").read_text(encoding="utf-8", errors="replace")
    try:
        status: int | None = int((share / "guest.exit").read_text().strip())
    except (OSError, ValueError):
        status = None
    return VmRun(status, console, time.monotonic() - start, timed_out)
