"""What every long-running zswarm process shares: drift-free pacing on absolute deadlines
(:mod:`.pacer`) and how a process stops -- signals and a launcher's death (:mod:`.lifecycle`)."""
