"""A process's health file (``--health-file``, env ``ZSWARM_HEALTH_FILE``): rewritten by its loop with its
latest diagnostics every second, so a container's HEALTHCHECK can tell a running loop from a paused,
stopped or hung one by the file's age alone (``find FILE -newermt '-3 seconds'``), without a Python start
or a Zenoh session of its own."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


class HealthFile:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._tmp = path.with_name(f".{path.name}.{os.getpid()}")
        path.parent.mkdir(parents=True, exist_ok=True)

    def beat(self, facts: dict[str, Any]) -> None:
        """Replace the file at once (a reader never sees half of it); an error is ignored (health is advice)."""
        try:
            self._tmp.write_text(json.dumps(facts) + "\n", encoding="utf-8")
            os.replace(self._tmp, self.path)
        except OSError:
            pass


def health_file(path: str | os.PathLike[str] | None) -> HealthFile | None:
    return None if not path else HealthFile(Path(path))
