"""The mission, as every process shares it (pure: numpy and the standard library, below the agent and the world).

| module | what |
|---|---|
| :mod:`.clock` | mission time from the wall clock: the start epoch and the time scale |
| :mod:`.gate` | which mission a process takes, decided once, where it is accepted |
"""
