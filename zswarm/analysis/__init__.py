"""Measuring a run, whatever produced it (the reference, the sampled model, a networked launch).

- :mod:`.metrics` -- formation error, distances, settle time, the run summary;
- :mod:`.disturbances` -- what disturbed a run from outside the law, and judging it outside them;
- :mod:`.outputs` -- the results folder's files (trajectory.csv, summary.json, scenario.toml);
- :mod:`.figures` -- its PNG figures (matplotlib: the ``viz`` extra).
"""
