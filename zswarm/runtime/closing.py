"""One way for a resource with ``close()`` to be a context manager too (entered on a launch's ``ExitStack``)."""

from __future__ import annotations

from typing import Self


class Closing:
    """Mixin: ``with resource:`` closes it on exit, whatever ended the block. Subclasses define ``close``."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
