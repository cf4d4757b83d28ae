"""``make containers``: zswarm's images built with podman and the swarm run as containers (adapter: podman CLI).

Where no registry can be pulled from (CI here), the base is made from Debian's packages: ``debootstrap
--variant=minbase`` of bookworm with Python 3.11 (cached as a tarball), ``podman import``ed; the Dockerfile
takes it as ``--build-arg BASE=`` (a user with Docker Hub keeps ``python:3.11-slim``). The images install
pinned wheels (the files of the project's wheelhouse, nothing fetched in a build): ``zswarm-agent`` (the base
install: agent, router, mission, certs) and ``zswarm`` (the world, the recorder, figures), built in the docker
format (podman keeps a HEALTHCHECK only there).

podman runs here with its own configuration (``CONTAINERS_CONF``, ``CONTAINERS_STORAGE_CONF`` in the cache):
runc (crun refuses this host's hybrid cgroups), the cgroupfs manager, no default ulimits (setrlimit is not
permitted here), the vfs storage driver in a storage of the project's own, and a pause image made from the
base for pods. Nothing of it touches the user's podman storage.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from zswarm.deploy import host_packages
from zswarm.errors import ZswarmError

REPO = Path(__file__).resolve().parents[2]
SUITE = "bookworm"
MIRROR = "http://deb.debian.org/debian"
BASE, PAUSE = f"localhost/zswarm-base:{SUITE}", f"localhost/zswarm-pause:{SUITE}"
AGENT_IMAGE, FULL_IMAGE = "localhost/zswarm-agent:latest", "localhost/zswarm:latest"
PACKAGES = {"podman": "podman", "runc": "runc", "debootstrap": "debootstrap"}
_CONF = """[containers]
default_ulimits = []
[engine]
runtime = "runc"
cgroup_manager = "cgroupfs"
events_logger = "file"
infra_image = "{pause}"
"""
_STORAGE = """[storage]
driver = "vfs"
runroot = "{root}/run"
graphroot = "{root}/storage"
"""
_PAUSE = """FROM {base}
ENTRYPOINT ["sh", "-c", "trap 'exit 0' TERM INT; sleep infinity & wait"]
"""


class ContainerError(ZswarmError, RuntimeError):
    """The images cannot be built or the containers run here (the message says why and what to install)."""


@dataclass
class Podman:
    """podman with the project's configuration; every call timed (``steps``: what took how long)."""

    cache: Path
    steps: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.cache.mkdir(parents=True, exist_ok=True)
        conf, storage = self.cache / "containers.conf", self.cache / "storage.conf"
        conf.write_text(_CONF.format(pause=PAUSE), encoding="utf-8")
        storage.write_text(_STORAGE.format(root=self.cache), encoding="utf-8")
        self.env = {**os.environ, "CONTAINERS_CONF": str(conf), "CONTAINERS_STORAGE_CONF": str(storage)}

    def __call__(self, *args: str, check: bool = True, timeout: float = 900.0) -> subprocess.CompletedProcess[str]:
        done = subprocess.run(["podman", *args], env=self.env, capture_output=True, timeout=timeout, text=True)
        if check and done.returncode != 0:
            raise ContainerError(f"podman {' '.join(args[:3])}...: {done.stderr.strip()[-600:]}")
        return done

    def timed(self, step: str, *args: str, check: bool = True,
              timeout: float = 900.0) -> subprocess.CompletedProcess[str]:
        start = time.monotonic()
        try:
            return self(*args, check=check, timeout=timeout)
        finally:
            self.steps[step] = self.steps.get(step, 0.0) + time.monotonic() - start

    def exists(self, image: str) -> bool:
        return self("image", "exists", image, check=False).returncode == 0

    def size(self, image: str) -> int:
        return int(self("image", "inspect", image, "--format", "{{.Size}}").stdout.strip())


def unavailable_reason() -> str | None:
    """None when podman can build and run here, else exactly why and what to do."""
    missing = host_packages.missing(PACKAGES)
    if missing:
        return f"needs {', '.join(missing)}: run  {host_packages.install_command(missing)}"
    if os.geteuid() != 0:
        return ("needs root here: podman on this kind of host runs with runc, cgroupfs and vfs as root "
                "(rootless podman needs subuid/subgid ranges and a user session); run make containers as root")
    return None


def ensure_packages() -> None:
    """Install what is missing where we are root (elsewhere :func:`unavailable_reason` says what to run)."""
    if os.geteuid() != 0:
        return
    problem = host_packages.install(host_packages.missing(PACKAGES))
    if problem is not None:
        raise ContainerError(problem)


def base_tarball(cache: Path) -> Path:
    """Debian bookworm, minbase, with Python 3.11 and venv: made once with debootstrap, kept as a tarball."""
    tar = cache / f"base-{SUITE}.tar"
    if tar.exists():
        return tar
    root = cache / f"rootfs-{SUITE}"
    shutil.rmtree(root, ignore_errors=True)
    done = subprocess.run(["debootstrap", "--variant=minbase", "--include=python3,python3-venv", SUITE, str(root),
                           MIRROR], capture_output=True, text=True)
    if done.returncode != 0:
        raise ContainerError(f"debootstrap {SUITE} failed: {done.stdout.strip()[-400:]} {done.stderr.strip()[-400:]}")
    for junk in ("var/cache/apt/archives", "var/lib/apt/lists"):
        for f in (root / junk).glob("*"):
            if f.is_file():
                f.unlink()
    subprocess.run(["tar", "-C", str(root), "-cf", str(tar) + ".part", "."], check=True)
    os.replace(str(tar) + ".part", tar)
    shutil.rmtree(root)
    return tar


def wheelhouse(out: Path, venv_wheels: Path) -> Path:
    """The images' wheels: every dependency's file from the project's wheelhouse, and zswarm's own, built now."""
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    for whl in venv_wheels.glob("*.whl"):
        shutil.copy2(whl, out)
    done = subprocess.run([sys.executable, "-m", "pip", "wheel",
                           "--quiet", "--no-deps", "--no-build-isolation", "--wheel-dir", str(out), str(REPO)],
                          capture_output=True, text=True)
    if done.returncode != 0 or not list(out.glob("zswarm-*.whl")):
        raise ContainerError(f"building zswarm's wheel failed: {done.stderr.strip()[-400:]}")
    return out


def build_images(podman: Podman, wheels: Path) -> dict[str, int]:
    """The base (imported), the pause image for pods, the agent's and the full image; their sizes in bytes."""
    if not podman.exists(BASE):
        tar = base_tarball(podman.cache)
        podman.timed("import base", "import", str(tar), BASE)
    probe = podman("run", "--rm", "--network", "none", BASE, "true", check=False)
    if probe.returncode != 0:
        raise ContainerError(f"podman cannot run a container on this machine (its kernel or cgroups refuse): "
                             f"{probe.stderr.strip()[-400:]}")
    context = podman.cache / "pause"
    context.mkdir(exist_ok=True)
    (context / "Containerfile").write_text(_PAUSE.format(base=BASE), encoding="utf-8")
    podman.timed("build pause", "build", "--quiet", "--network", "none", "-t", PAUSE, str(context))
    rel = os.path.relpath(wheels, REPO)
    for image, extras in ((AGENT_IMAGE, ""), (FULL_IMAGE, "all")):
        podman.timed(f"build {image}", "build", "--quiet", "--format", "docker", "--network", "none",
                     "--build-arg", f"BASE={BASE}", "--build-arg", f"EXTRAS={extras}", "--build-arg", f"WHEELS={rel}",
                     "-f", str(REPO / "deploy" / "Dockerfile"), "-t", image, str(REPO), timeout=1800.0)
    return {image: podman.size(image) for image in (BASE, AGENT_IMAGE, FULL_IMAGE)}
