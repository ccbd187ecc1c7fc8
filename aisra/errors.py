"""The one error type that the command-line tools turn into a one-line message and exit 2."""

from __future__ import annotations

from os import PathLike


class AisraError(Exception):
    """A problem with the user's input: a bag, a dataset, a model or an option.

    ``str(error)`` is one line that names the file (when there is one) and what is wrong.
    """

    def __init__(self, message: str, path: str | PathLike[str] | None = None) -> None:
        self.path = None if path is None else str(path)
        self.message = " ".join(message.split())
        super().__init__(self.message if self.path is None else f"{self.path}: {self.message}")


class ScanError(AisraError, ValueError):
    """A LaserScan whose geometry or ranges cannot be used."""


class ModelError(AisraError):
    """A model directory whose files are missing, corrupt or inconsistent."""
