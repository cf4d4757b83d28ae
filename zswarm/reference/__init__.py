"""``zswarm reference``: the paper's ideal closed loop, integrated to convergence, with its figures."""
