"""A process's health file (``--health-file``, env ``ZSWARM_HEALTH_FILE``): rewritten by its loop with its
latest diagnostics every second, so a container's HEALTHCHECK can tell a running loop from a paused,
stopped or hung one by the file's age alone (``find FILE -newermt '-3 seconds'``), without a Python start
or a Zenoh session of its own."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from zswarm.errors import ZswarmError
from zswarm.runtime.arguments import writable_file


class HealthFile:
    """The file is replaced by a rename, so it is written only while the path is a regular file or absent: a
    device, a folder or a socket put there is never replaced (refused at the start; skipped if it appears later)."""

    def __init__(self, path: Path) -> None:
        if not writable_file(path):
            raise ZswarmError(f"health file {path}: exists and is not a regular file; it is rewritten by rename, "
                              "which would replace it")
        self.path = path
        self._tmp = path.with_name(f".{path.name}.{os.getpid()}")
        path.parent.mkdir(parents=True, exist_ok=True)

    def beat(self, facts: dict[str, Any]) -> None:
        """Replace the file at once (a reader never sees half of it); an error is ignored (health is advice)."""
        if not writable_file(self.path):
            return
        try:
            self._tmp.write_text(json.dumps(facts) + "\n", encoding="utf-8")
            os.replace(self._tmp, self.path)
        except OSError:
            pass


def health_file(path: str | os.PathLike[str] | None) -> HealthFile | None:
    return None if not path else HealthFile(Path(path))
