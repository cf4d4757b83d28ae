"""``zswarm reference``: the paper's ideal closed loop integrated to convergence (:mod:`.integrate`),
measured and drawn (:mod:`.run`). The yardstick every networked run is compared with."""
