"""The optional parts of the installation, and the one-line error when a command needs a missing one.

The base install (numpy, eclipse-zenoh, python-can, cantools, tomli-w) is what a robot's computer
runs: ``zswarm agent``, ``router``, ``mission``, ``netns``. The rest comes in extras (``pyproject.toml``):

| extra | modules | for |
|---|---|---|
| ``sim`` | pymunk, scipy, tqdm | the world (``zswarm sim``), the reference, the launcher |
| ``viz`` | matplotlib | figures of every results folder, the world's window |
| ``record`` | foxglove, mcap | MCAP recordings, ``zswarm replay``, the Foxglove live view |
| ``ros2`` | rosbags, xxhash | the swarm in a ROS 2 graph (``zswarm ros2``, ``zswarm launch --ros2``) |
| ``all`` | all of the above | what ``make`` installs |
"""

from __future__ import annotations

import importlib.util

from zswarm.errors import ZswarmError

EXTRAS: dict[str, tuple[str, ...]] = {
    "sim": ("pymunk", "scipy", "tqdm"),
    "viz": ("matplotlib",),
    "record": ("foxglove", "mcap"),
    "ros2": ("rosbags", "xxhash"),
}


class MissingExtraError(ZswarmError, ImportError):
    """A command needs an optional part of zswarm that is not installed (the message names the extra)."""


def _message(what: str, extra: str, module: str) -> str:
    return (f"{what} needs the [{extra}] extra ({module} is not installed): "
            f"pip install 'zswarm[{extra}]' (or 'zswarm[all]')")


def extra_of(module: str) -> str | None:
    """The extra that provides top-level module ``module`` (None: not one of ours)."""
    top = module.split(".")[0]
    return next((name for name, modules in EXTRAS.items() if top in modules), None)


def require(what: str, *extras: str) -> None:
    """Raise :class:`MissingExtraError` naming the first missing extra that ``what`` needs."""
    for extra in extras:
        for module in EXTRAS[extra]:
            if importlib.util.find_spec(module) is None:
                raise MissingExtraError(_message(what, extra, module))


def explain(what: str, err: ModuleNotFoundError) -> MissingExtraError | None:
    """An import that failed deeper down, as the same one-line error when an extra provides it."""
    extra = extra_of(err.name or "")
    return None if extra is None else MissingExtraError(_message(what, extra, err.name or "?"))
