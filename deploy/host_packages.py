"""The host's Debian packages a run needs: which are missing, and installing them (apt-get, as root).

Each user (the HIL VM, the containers) names the commands it runs and the package that has each; a
missing one is installed where we are root, and otherwise named with the exact command that installs it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Mapping


def missing(packages: Mapping[str, str]) -> list[str]:
    """The packages (sorted, each once) whose command of ``packages`` (command -> package) is not on PATH."""
    return sorted({pkg for cmd, pkg in packages.items() if shutil.which(cmd) is None})


def install_command(names: list[str]) -> str:
    """The one line that installs ``names`` (with sudo when we are not root)."""
    sudo = "sudo " if os.geteuid() != 0 else ""
    return f"{sudo}apt-get install -y --no-install-recommends {' '.join(names)}"


def install(names: list[str]) -> str | None:
    """Install ``names`` with apt-get; None when done (or nothing to do), else why it could not be done."""
    if not names:
        return None
    if os.geteuid() != 0:
        return f"needs {', '.join(names)}: run  {install_command(names)}"
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for step in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "--no-install-recommends", *names]):
        done = subprocess.run(step, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            return f"{' '.join(step)} failed: {done.stderr.strip()[-400:]}"
    return None
