"""The exceptions of :mod:`rackfeeder.identify` (all ValueErrors)."""

from __future__ import annotations

from collections.abc import Sequence


class IdentificationError(ValueError):
    """Identification failed (base class)."""


class LogError(IdentificationError):
    """The log is unusable: missing columns, non-finite values, too short."""


class NotIdentifiableError(IdentificationError):
    """The log does not excite the named free parameters enough."""

    def __init__(self, parameters: Sequence[str], reason: str) -> None:
        self.parameters = tuple(parameters)
        names = ", ".join(self.parameters)
        super().__init__(f"not identifiable from this log: {names}: {reason}")
