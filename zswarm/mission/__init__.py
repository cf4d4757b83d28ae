"""The mission, as every process shares it, below the agent and the world (no third party of its own: the gate
parses a mission's scenario with :mod:`zswarm.scenarios`).

| module | what |
|---|---|
| :mod:`.clock` | mission time from the wall clock: the start epoch and the time scale |
| :mod:`.gate` | which mission a process takes, decided once, where it is accepted |
"""
