"""What every long-running zswarm process shares: drift-free pacing on absolute deadlines (:mod:`.pacer`), how a
process stops -- signals and a launcher's death (:mod:`.lifecycle`), its health file (:mod:`.health`), real-time
priority (:mod:`.priority`), closing what it opened (:mod:`.closing`), and the value types of every command's
options (:mod:`.arguments`)."""
