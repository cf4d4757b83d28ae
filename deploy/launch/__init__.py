"""``zswarm launch``: the plan, its context-managed parts, the launcher, child processes, CPU accounting and
the network-namespace topology (``--netns``)."""
