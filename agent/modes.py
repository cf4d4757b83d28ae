"""The agent's choices the command line offers, in a module that imports nothing (``zswarm --help`` and
``zswarm router`` build every parser without loading numpy or the law).

alpha_dot: ``analytic`` (default) from what the others share, or ``numerical`` from the agent's own
successive alpha values (:mod:`zswarm.agent.core`).
"""

ALPHA_DOT_MODES = ("analytic", "numerical")
