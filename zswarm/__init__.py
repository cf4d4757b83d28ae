"""zswarm: decentralised, collision-free formation control (K.D. Do, "Formation Control of Mobile Robots").

The repository's folders install under this one namespace (README "Layout"):

- :mod:`zswarm.agent` (``agent/``) -- the law (:mod:`zswarm.agent.law`, pure numpy) and the agent process;
- :mod:`zswarm.protocol` (``protocol/``) -- Zenoh key space, message codecs, CAN frames and the DBC;
- :mod:`zswarm.scenarios` (``scenarios/``) -- scenario files and the built-in presets;
- :mod:`zswarm.sim_bridge` (``sim_bridge/``) -- the pymunk world and its CAN side;
- :mod:`zswarm.deploy` (``deploy/``) -- the launcher and the deployment files;
- in ``zswarm/``: :mod:`zswarm.cli` (the command line), :mod:`zswarm.runtime` (pacing, stop signals),
  :mod:`zswarm.analysis` (metrics, disturbances, figures), :mod:`zswarm.reference` (the ideal closed
  loop), :mod:`zswarm.recording` (what crossed the network and the buses), :mod:`zswarm.results`
  (a launched run's results), :mod:`zswarm.bench` (benchmarks), :mod:`zswarm.errors`, :mod:`zswarm.extras`.
"""

from zswarm.errors import ConditionError, ScenarioError, ZswarmError

__all__ = ["ConditionError", "ScenarioError", "ZswarmError", "__version__"]


def __getattr__(name: str) -> str:
    """``zswarm.__version__``, read from the installed metadata when asked (the one version source is
    pyproject.toml); importing importlib.metadata costs every zswarm process ~30 ms at start-up otherwise."""
    if name != "__version__":
        raise AttributeError(f"module 'zswarm' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("zswarm")
    except PackageNotFoundError:  # imported from a source tree that was never installed
        return "0+unknown"
