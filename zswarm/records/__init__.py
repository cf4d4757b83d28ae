"""What a run writes to disk, in one place for every writer and reader (pure: numpy and the standard library).

| module | what |
|---|---|
| :mod:`.npylog` | a growing ``.npy`` log: rows appended as a run goes, readable after a crash |
| :mod:`.tick_log` | an agent's command log, a line per tick (``zswarm agent --tick-log``) |
"""
