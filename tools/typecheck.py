"""mypy over every zswarm package, as the installed ``zswarm`` namespace.

``pyproject.toml`` maps folders into one namespace (setuptools ``package-dir``: ``zswarm.agent`` ->
``agent/``, ...), which mypy cannot follow through setuptools' editable finder. This script builds that
namespace as a tree of symlinks under ``build/typecheck/`` (anew each run), runs ``mypy -p zswarm`` there
with the repository's ``[tool.mypy]`` config, rewrites the tree's paths in mypy's output back to the
repository's (``zswarm/agent/core.py`` -> ``agent/core.py``) and exits with mypy's status.

    python tools/typecheck.py [extra mypy options]
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = ROOT / "pyproject.toml"
TREE = ROOT / "build" / "typecheck"
CACHE = ROOT / "build" / "mypy_cache"  # outside the tree, so it survives the tree's rebuild
PACKAGE = "zswarm"


def package_dirs() -> dict[str, str]:
    """The package-dir mapping: import name -> folder, relative to the repository."""
    with PYPROJECT.open("rb") as f:
        config = tomllib.load(f)
    mapping = config["tool"]["setuptools"]["package-dir"]
    return {str(name): str(folder) for name, folder in mapping.items()}


def _link(link: Path, target: Path) -> None:
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(os.path.relpath(target, link.parent), target_is_directory=target.is_dir())


def build_tree(mapping: dict[str, str]) -> None:
    """``build/typecheck/zswarm/``: the root folder's entries, then every mapped subpackage, as symlinks."""
    shutil.rmtree(TREE, ignore_errors=True)
    root = TREE / PACKAGE
    root.mkdir(parents=True)
    children = {name.split(".", 1)[1] for name in mapping if name.startswith(PACKAGE + ".")}
    for entry in sorted((ROOT / mapping[PACKAGE]).iterdir()):
        if entry.name != "__pycache__" and entry.name not in children:
            _link(root / entry.name, entry)
    for name, folder in mapping.items():
        if name != PACKAGE:
            _link(TREE / name.replace(".", "/"), ROOT / folder)


def rewriter(mapping: dict[str, str]) -> re.Pattern[str]:
    """A pattern matching a tree path's mapped prefix (``zswarm/agent/``) where a path can begin."""
    prefixes = sorted((name.replace(".", "/") for name in mapping if name != PACKAGE), key=len, reverse=True)
    return re.compile(r"(?<![\w./])(" + "|".join(re.escape(p) for p in prefixes) + r")/")


def main(argv: list[str]) -> int:
    mapping = package_dirs()
    build_tree(mapping)
    folders = {name.replace(".", "/"): folder for name, folder in mapping.items()}
    pattern = rewriter(mapping)
    command = [sys.executable, "-m", "mypy", "--config-file", str(PYPROJECT), "--cache-dir", str(CACHE),
               *argv, "-p", PACKAGE]
    done = subprocess.run(command, cwd=TREE, capture_output=True, text=True, check=False)
    for stream, text in ((sys.stdout, done.stdout), (sys.stderr, done.stderr)):
        stream.write(pattern.sub(lambda m: folders[m.group(1)] + "/", text))
    return done.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
