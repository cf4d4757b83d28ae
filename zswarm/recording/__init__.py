"""Capturing what crossed the network and the buses during a run.

- :mod:`.recorder` -- the launcher's recorder: poses streamed to ``poses.csv``, diagnostics, fail-safe episodes;
- :mod:`.foxglove` -- everything on Zenoh as Foxglove topics, into MCAP and/or the live WebSocket
  (the ``record`` extra), and reading such a file back;
- :mod:`.canlog` -- every robot's CAN bus as a candump log;
- :mod:`.replay` -- ``zswarm replay``: a recording re-published on its Zenoh keys.
"""
