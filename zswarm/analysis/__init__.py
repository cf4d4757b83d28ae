"""Measuring and judging a run, whatever produced it (the reference, the sampled model, a networked launch): every
judgement of results lives here, and the launcher, the HIL and container runs and the tests call it.

- :mod:`.metrics` -- formation error, distances, settle time, the run summary;
- :mod:`.disturbances` -- what disturbed a run from outside the law, and judging it outside them;
- :mod:`.outputs` -- the results folder's files (trajectory.csv, summary.json, scenario.toml);
- :mod:`.figures` -- its PNG figures (matplotlib: the ``viz`` extra);
- :mod:`.overload` -- whether the machine carried the swarm; :mod:`.network` -- the network's view against the
  truth;
- :mod:`.hil` and :mod:`.containers` -- the checks of a HIL run and of a containers run.
"""
