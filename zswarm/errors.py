"""The one exception tree of zswarm.

Every error zswarm raises on purpose derives from :class:`ZswarmError` and also from the stdlib
base a caller would naturally catch (the python-can habit), so ``except ValueError`` still works.
The base classes live here; each adapter defines its own next to the code that raises it::

    ZswarmError(Exception)
    +-- ConditionError(ZswarmError, ValueError)     a formation/gains violate Theorem 1's conditions
    +-- ScenarioError(ZswarmError, ValueError)      a scenario file or value is malformed
    +-- FormationError(ZswarmError, ValueError)     (agent/law/formation.py) a formation or graph spec
    +-- DriveError(ZswarmError, ValueError)         (zswarm/robot/drive.py) an axis config or wheel command
    +-- ImpairmentError(ZswarmError, ValueError)    (agent/impairment.py) a link impairment spec
    +-- SettingsError(ZswarmError, ValueError)      (agent/settings.py) an agent setting out of its range
    +-- RecordError(ZswarmError, ValueError)        (zswarm/records/exits.py) a record's JSON is not that record
    +-- UsageError(ZswarmError, ValueError)         (zswarm/runtime/arguments.py) an option, against the others
    +-- ProtocolError(ZswarmError, ValueError)      a message or CAN frame failed strict decoding
    |   +-- CanFrameError                           (protocol/odrive.py) a CAN Simple frame
    +-- CanBusError(ZswarmError, OSError)           (protocol/canbus.py) a bus cannot be opened
    +-- ZenohConfigError(ZswarmError, ValueError)   (protocol/zenoh_session.py) a Zenoh config file or flag
    +-- IdentityError(ZswarmError, ValueError)      (protocol/identity.py) a TLS identity's files
    +-- NetnsError(ZswarmError, OSError)            (deploy/launch/netns.py) the namespace topology
    +-- VmError(ZswarmError, RuntimeError)          (deploy/hil/vm.py) the HIL VM cannot be built or booted
    +-- HilError(ZswarmError, RuntimeError)         (deploy/hil/run.py) a HIL run could not be made
    +-- ContainerError(ZswarmError, RuntimeError)   (deploy/containers/podman.py) no images or containers here
    +-- LiveViewError(ZswarmError, OSError)         (zswarm/recording/foxglove.py) the Foxglove live WebSocket
    +-- MissingExtraError(ZswarmError, ImportError) (zswarm/extras.py) a command needs an extra not installed
    +-- ExperimentError(ZswarmError, ValueError)    (zswarm/experiments/spec.py) an experiment spec
    +-- DocBlockError(ZswarmError, ValueError)      (zswarm/bench/doc_figures.py) a docs block or its result file

    ConditionWarning(UserWarning)                   (agent/law/conditions.py) a violation run anyway

The command line prints a deliberate error as one line (``zswarm: error: ...``; a :class:`UsageError` as
``zswarm CMD: error: argument --OPTION: ...``, as argparse does for a value its type refuses) and exits with
status 2.
A test keeps this tree complete. Errors raised while handling another one are chained with
``raise ... from err``.
"""

from __future__ import annotations


class ZswarmError(Exception):
    """Base class of every deliberate zswarm error."""


class ConditionError(ZswarmError, ValueError):
    """A theorem condition fails; the message names the condition and the numbers.

    ``violations`` holds one line per failed condition.
    """

    def __init__(self, violations: list[str]) -> None:
        self.violations = list(violations)
        super().__init__("; ".join(self.violations))


class ScenarioError(ZswarmError, ValueError):
    """A scenario file or value is malformed (the message names file, key and problem)."""


class ProtocolError(ZswarmError, ValueError):
    """A wire message or CAN frame failed strict decoding or encoding."""
