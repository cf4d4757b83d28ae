"""The code's shape: layering between packages, the exception tree, function size, docs that stand alone.

Read from the source files with ``ast`` (imports inside functions count too): what a module could
import at any time, not only at its top.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import re
from collections import defaultdict
from pathlib import Path

import pytest

from zswarm.errors import ZswarmError

ROOT = Path(__file__).resolve().parents[1]
# the repository's folders and the packages they install as (pyproject.toml's package-dir)
FOLDERS = {"zswarm": ROOT / "zswarm", "zswarm.agent": ROOT / "agent", "zswarm.sim_bridge": ROOT / "sim_bridge",
           "zswarm.protocol": ROOT / "protocol", "zswarm.scenarios": ROOT / "scenarios",
           "zswarm.deploy": ROOT / "deploy"}
# The layering, bottom first, as the README states it: a unit imports only units in tiers below its own, never
# one beside it or above it. (The units are sub-packages, and the base package's own modules.)
TIERS = [
    ["zswarm.errors"],
    ["zswarm.runtime", "zswarm.extras"],
    ["zswarm.robot", "zswarm.records"],
    ["zswarm.agent.law", "zswarm.protocol"],
    ["zswarm.scenarios"],
    ["zswarm.mission"],
    ["zswarm.agent", "zswarm.sim_bridge", "zswarm.analysis", "zswarm.recording",  # (the agent and the world: peers)
     "zswarm.ros2"],
    ["zswarm.reference"],
    ["zswarm.results"],
    ["zswarm.deploy"],
    ["zswarm.experiments"],
    ["zswarm.bench"],
    ["zswarm.cli"],
    ["zswarm"],
]
UNITS = sorted((u for tier in TIERS for u in tier), key=lambda u: -u.count("."))  # the most specific first
TIER_OF = {u: k for k, tier in enumerate(TIERS) for u in tier}
PURE = ("zswarm.agent.law", "zswarm.robot", "zswarm.mission", "zswarm.records")  # numpy and the stdlib only
THIRD_PARTY_OF_THE_PURE = {"numpy", "_typeshed"}  # (_typeshed: type hints only, never imported at run time)


def _modules() -> dict[str, Path]:
    out = {}
    for package, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            if package == "zswarm" and parts and parts[0] in {"agent", "sim_bridge", "protocol", "scenarios"}:
                continue
            out[".".join([package, *parts])] = path
    return out


MODULES = _modules()


def _imports(path: Path, module: str) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = module.split(".")
                is_pkg = path.name == "__init__.py"
                base = base if is_pkg else base[:-1]
                base = base[: len(base) - node.level + 1]
                found.add(".".join(base + ([node.module] if node.module else [])))
            elif node.module:
                found.add(node.module)
                found.update(f"{node.module}.{a.name}" for a in node.names)
    return found


def _unit(module: str) -> str | None:
    for unit in UNITS:
        if module == unit or module.startswith(unit + "."):
            return unit
    return None


def test_every_module_is_in_a_unit() -> None:
    assert all(_unit(m) for m in MODULES), [m for m in MODULES if not _unit(m)]


def test_the_pure_packages_import_no_third_party_but_numpy() -> None:
    """The law, the robot model, the mission and the run records: plain functions over numpy arrays, never zenoh,
    python-can or pymunk (which they would drag into every process and test that imports them)."""
    import sys

    for module, path in MODULES.items():
        if not module.startswith(PURE):
            continue
        for target in _imports(path, module):
            top = target.split(".")[0]
            if top != "zswarm":
                assert top in sys.stdlib_module_names or top in THIRD_PARTY_OF_THE_PURE, f"{module} imports {target}"


def test_the_law_is_the_law_alone() -> None:
    """``agent/law`` imports only itself, the robot model and the errors."""
    for module, path in MODULES.items():
        if module.startswith("zswarm.agent.law"):
            for target in _imports(path, module):
                if target.startswith("zswarm"):
                    assert target.startswith(("zswarm.agent.law", "zswarm.robot", "zswarm.errors")), \
                        f"{module} imports {target}"


def _arrows() -> dict[tuple[str, str], list[str]]:
    """(importing unit, imported unit) -> the imports that make the arrow."""
    arrows: dict[tuple[str, str], list[str]] = defaultdict(list)
    for module, path in MODULES.items():
        src = _unit(module)
        for target in _imports(path, module):
            dst = _unit(target) if target.startswith("zswarm") else None
            if src and dst and dst != src:
                arrows[(src, dst)].append(f"{module} imports {target}")
    return arrows


def test_every_import_points_down_the_tiers() -> None:
    wrong = [f"{src} (tier {TIER_OF[src]}) -> {dst} (tier {TIER_OF[dst]}): {why[0]}"
             for (src, dst), why in sorted(_arrows().items()) if TIER_OF[dst] >= TIER_OF[src]]
    assert not wrong, "\n".join(wrong)


def test_the_world_imports_nothing_of_the_agent() -> None:
    """The world and the agent are peers over the robot model and the mission (both below them)."""
    wrong = [why for (src, dst), why in _arrows().items()
             if src == "zswarm.sim_bridge" and dst in ("zswarm.agent", "zswarm.agent.law")]
    assert not wrong, wrong


def test_the_readme_states_the_tiers_of_this_test() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("Layering (checked by `tests/test_layout.py`)", 1)[1].split("\n\n", 1)[0]
    stated = [re.findall(r"`([\w.]+)`", line) for line in section.split(";")]
    expected = [[u.removeprefix("zswarm.") if u != "zswarm" else "zswarm" for u in tier] for tier in TIERS]
    assert [s for s in stated if s] == expected, "README's layering paragraph differs from TIERS"


def test_no_function_over_60_lines() -> None:
    long = []
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno - node.lineno + 1 > 60:
                long.append(f"{module}.{node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not long


def _error_classes() -> set[type]:
    found = set()
    for name in MODULES:
        if name.startswith(("zswarm.bench", "zswarm.cli")) or name.endswith("__main__"):
            continue
        try:
            mod = importlib.import_module(name)
        except ImportError:  # an optional extra is missing: its module's classes are named in the tree anyway
            continue
        for _, cls in inspect.getmembers(mod, inspect.isclass):
            if issubclass(cls, ZswarmError) and cls.__module__ == mod.__name__:
                found.add(cls)
    return found


def test_the_exception_tree_lists_every_error_class() -> None:
    import zswarm.errors

    doc = zswarm.errors.__doc__ or ""
    classes = _error_classes()
    assert len(classes) >= 12
    for cls in classes:
        bases = ", ".join(b.__name__ for b in cls.__bases__)
        assert re.search(rf"\b{cls.__name__}\b", doc), f"{cls.__name__} is missing from zswarm.errors' tree"
        if len(cls.__bases__) > 1:
            assert f"{cls.__name__}({bases})" in doc, f"{cls.__name__}'s bases differ from the tree: {bases}"


def test_the_project_stands_alone() -> None:
    """Every document a shipped file points at is in the repository (a user has only the repository): no
    path climbs out of it, every ``*.md`` named in code or docs exists, and so does every Markdown link."""
    texts = [ROOT / "README.md", *ROOT.joinpath("docs").glob("*.md"), *MODULES.values(),
             *ROOT.joinpath("deploy").rglob("*.json5"), ROOT / "deploy" / "Dockerfile"]
    for path in texts:
        text = path.read_text(encoding="utf-8")
        for ref in re.findall(r"(?:\.\./)+[\w./-]+", text):  # a relative path that climbs
            assert (path.parent / ref).resolve().is_relative_to(ROOT), f"{path.name} points outside: {ref}"
        for ref in re.findall(r"[\w./-]+/[\w.-]+\.md\b", text):  # a document named by its path
            assert (ROOT / ref).exists() or (path.parent / ref).exists(), f"{path.name} names {ref}, not in the repo"
        for link in re.findall(r"\]\(([^)#]+)", text) if path.suffix == ".md" else []:
            if not link.startswith(("http://", "https://")):
                assert (path.parent / link).exists(), f"{path.name} links to {link}, which does not exist"


def _readme_layout() -> dict[str, str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    return {m.group(1): m.group(2) for m in re.finditer(r"^\| `([^`]+)/` \|[^|]*\| (.*) \|$", section, flags=re.M)}


def test_the_readme_layout_table_matches_the_tree() -> None:
    import subprocess

    rows = _readme_layout()
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if tracked.returncode != 0:
        pytest.skip("not a git checkout: the tracked tree is unknown")
    folders = {Path(f).parts[0] for f in tracked.stdout.split() if len(Path(f).parts) > 1}
    folders -= {".ci"}
    assert set(rows) == folders, f"README rows {sorted(rows)} vs folders {sorted(folders)}"
    subpackages = {p.name for p in (ROOT / "zswarm").iterdir() if (p / "__init__.py").is_file()}
    for name in subpackages:
        assert f"`{name}/`" in rows["zswarm"], f"README's zswarm/ row does not name {name}/"
    for name in ("law", ):
        assert f"`agent/{name}/`" in rows["agent"]
