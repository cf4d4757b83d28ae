"""The package as a user installs it: a wheel built from the source tree, installed (not editable) into
fresh virtual environments from the wheels ``make`` already downloaded (``.venv/wheels``), so it costs
seconds, not a download.

- the base install (what a robot's computer runs) has the agent and the protocol, not the simulator;
  a command that needs an extra says which one, in one line;
- the full install runs ``zswarm demo`` end to end and writes its results under the current directory.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WHEELS = Path(sys.prefix) / "wheels"
pytestmark = pytest.mark.skipif(not WHEELS.is_dir(), reason=f"no wheelhouse at {WHEELS} (make test creates it)")
# pip without this machine's own pip configuration (its index and find-links settings)
PIP_ENV = {**os.environ, "PIP_CONFIG_FILE": os.devnull, "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
SKIP = {".venv", ".git", "__pycache__", ".pytest_cache", ".ruff_cache"}
# a user's run results, a previous build, the HIL and container caches (podman's storage holds device nodes a
# copy may not make) and the sweeps' specs with their results: none of it is in the wheel
SKIP_AT_ROOT = {"results", "build", ".cache", "experiments"}


def _run(*args: str | Path, cwd: Path | None = None, check: bool = True, timeout: float = 600
         ) -> subprocess.CompletedProcess[str]:
    out = subprocess.run([str(a) for a in args], capture_output=True, text=True, cwd=cwd, env=PIP_ENV,
                         timeout=timeout)
    if check and out.returncode != 0:
        pytest.fail(f"{' '.join(map(str, args))} exited {out.returncode}:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """zswarm's wheel, built from a copy of the source tree (a build writes into the tree it builds)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    def ignore(folder: str, names: list[str]) -> list[str]:
        at_root = Path(folder) == ROOT
        return [n for n in names if n in SKIP or n.endswith(".egg-info") or (at_root and n in SKIP_AT_ROOT)]

    shutil.copytree(ROOT, src, ignore=ignore)
    out = _run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
               "--wheel-dir", tmp / "dist", src)
    assert "warning" not in (out.stdout + out.stderr).lower(), out.stdout + out.stderr
    (built,) = (tmp / "dist").glob("zswarm-*.whl")
    return built


def _venv(where: Path, wheel: Path, extras: str = "") -> Path:
    _run(sys.executable, "-m", "venv", "--without-pip", where)
    python = where / "bin" / "python"
    out = _run(sys.executable, "-m", "pip", "--python", python, "install", "--no-index", "--find-links", WHEELS,
               f"{wheel}{extras}")
    assert "warning" not in out.stderr.lower(), out.stderr
    return where / "bin"


def test_the_base_install_runs_the_agent_and_names_missing_extras(wheel: Path, tmp_path: Path) -> None:
    bin_ = _venv(tmp_path / "base", wheel)
    assert "--can-interface" in _run(bin_ / "zswarm", "agent", "--help").stdout
    probe = ("import importlib.util, zswarm, zswarm.agent.process, zswarm.protocol.canbus, zswarm.protocol.odrive, "
             "zswarm.scenarios.loader as l;"
             "assert [m for m in ('pymunk', 'matplotlib', 'scipy', 'foxglove', 'mcap') if importlib.util.find_spec(m)]"
             " == [];"
             "assert l.load_scenario('paper-unicycle').n_robots == 4;"
             "assert zswarm.protocol.odrive.database().get_message_by_name('Axis0_Set_Input_Vel');"
             "print(zswarm.__version__)")
    version = _run(bin_ / "python", "-c", probe, cwd=tmp_path).stdout.strip()
    assert version == _project_version()
    (tmp_path / "x.mcap").write_bytes(b"")  # (a file there: its options are valid, so the extra is what is missing)
    for command, extra in ((["sim", "paper-unicycle"], "[sim]"), (["demo"], "[sim]"),
                           (["replay", "x.mcap"], "[record]"), (["bench", "world"], "[sim]")):
        out = _run(bin_ / "zswarm", *command, cwd=tmp_path, check=False)
        assert out.returncode == 2, (command, out.stderr)
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and extra in lines[0] and f"pip install 'zswarm{extra}'" in lines[0], out.stderr


def test_a_full_install_runs_the_demo_into_the_current_directory(wheel: Path, tmp_path: Path) -> None:
    bin_ = _venv(tmp_path / "full", wheel, "[all]")
    work = tmp_path / "work"
    work.mkdir()
    out = _run(bin_ / "zswarm", "demo", cwd=work, timeout=300)
    assert "paper-unicycle: 4 robots, 4 agent processes" in out.stdout, out.stdout
    for name in ("summary.json", "trajectory.csv", "paths.png", "logs/agent1.log"):
        assert (work / "results" / "demo" / name).is_file(), name
    site = next((tmp_path / "full" / "lib").glob("python3*/site-packages"))
    assert not list(site.rglob("summary.json")), "the demo wrote into site-packages"


def _project_version() -> str:
    import tomllib

    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_the_wheel_holds_every_module_of_the_source_tree(wheel: Path) -> None:
    """A subpackage missing from pyproject's package list works from the tree (and an editable install) but
    is absent from a user's wheel: every .py under each mapped folder must be in the wheel."""
    import tomllib
    import zipfile

    mapping = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = []
    for package, folder in mapping.items():
        for source in (ROOT / folder).rglob("*.py"):
            if SKIP & set(source.relative_to(ROOT).parts):
                continue
            inside = Path(*package.split(".")) / source.relative_to(ROOT / folder)
            if str(inside) not in names:
                missing.append(f"{source.relative_to(ROOT)} (as {inside})")
    assert not missing, f"not in the wheel: {missing}; add their packages to pyproject's [tool.setuptools]"
