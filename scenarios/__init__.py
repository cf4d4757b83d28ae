"""Scenarios: the typed model (:mod:`.model`), the strict TOML loader and writer (:mod:`.loader`,
:mod:`.reader`; schema in ``docs/scenarios.md``), generated rings (:mod:`.generate`) and the built-in
presets (the :mod:`zswarm.scenarios.presets` package's ``*.toml``)."""
