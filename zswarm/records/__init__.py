"""What a run writes to disk, in one place for every writer and reader (pure: numpy and the standard library).

| module | what |
|---|---|
| :mod:`.npylog` | a growing ``.npy`` log: rows appended as a run goes, readable after a crash |
| :mod:`.exits` | the world's and each agent's exit record (their last line), strictly read back |
| :mod:`.tick_log` | an agent's command log, a line per tick (``zswarm agent --tick-log``) |
"""
