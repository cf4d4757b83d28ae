"""zswarm's build backend: setuptools' own (``setuptools.build_meta``), with one notice silenced.

Every setuptools editable install of a project whose packages do not sit under one folder ends with
an informational "Editable installation" notice (``setuptools.warnings.InformationOnly``): a folder
in the working directory named like the package may shadow the installed one. zswarm maps the design
card's folders (``agent/``, ``protocol/``, ...) under the ``zswarm`` namespace (``pyproject.toml``), so
setuptools always prints it; but the only folder named ``zswarm`` here *is* the package, so it never
applies. This backend filters exactly that notice (its class and summary) and nothing else: every
other warning of a build still shows.
"""

from __future__ import annotations

import warnings
from typing import Any

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403  (the PEP 517 hooks, unchanged)
from setuptools.warnings import InformationOnly


def build_editable(wheel_directory: str, config_settings: dict[str, Any] | None = None,
                   metadata_directory: str | None = None) -> str:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Editable installation", category=InformationOnly)
        return _setuptools.build_editable(wheel_directory, config_settings, metadata_directory)
