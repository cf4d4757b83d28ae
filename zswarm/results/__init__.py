"""A launched run's results: computed from its poses at the end of ``zswarm launch``
(:mod:`.compute`), described in a few lines (:mod:`.describe`), and recomputed later by
``zswarm plot`` from what the run left behind (:mod:`.replot`)."""
