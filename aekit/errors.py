"""Exceptions raised by aekit.

Every error that aekit raises on purpose derives from :class:`AEKitError`, so a caller (and the
``aekit`` command line, which prints one line and exits with status 2) can tell a problem with the
input apart from a bug.

Examples
--------
>>> from aekit.errors import ParameterError, AEKitError
>>> try:
...     raise ParameterError("threshold", -1.0, "must be positive")
... except AEKitError as exc:
...     print(exc)
parameter 'threshold' = -1.0: must be positive
"""

from __future__ import annotations

import os

__all__ = ["AEKitError", "FormatError", "ParameterError", "DatasetError", "SimulationError",
           "OutputError", "AEKitWarning"]


class AEKitError(Exception):
    """Base class of all errors raised by aekit on purpose."""


class FormatError(AEKitError, ValueError):
    """A file is truncated, empty, corrupted, mislabelled or otherwise not what it claims to be.

    Parameters
    ----------
    path : str or os.PathLike or None
        The offending file.
    reason : str
        What was wrong, in words a user can act on.
    """

    def __init__(self, path: str | os.PathLike | None, reason: str):
        self.path = None if path is None else os.fspath(path)
        self.reason = reason
        where = f"{self.path}: " if self.path is not None else ""
        super().__init__(f"{where}{reason}")


class ParameterError(AEKitError, ValueError):
    """A parameter (argument, setting, column) has a value that cannot be used.

    Parameters
    ----------
    name : str
        Name of the parameter, field or column.
    value : object
        The value that was given (shown with ``repr``; long values are shortened).
    reason : str
        What is wrong with it and, where possible, what would be right.
    """

    def __init__(self, name: str, value: object, reason: str):
        self.name = name
        self.value = value
        self.reason = reason
        shown = repr(value)
        if len(shown) > 60:
            shown = shown[:57] + "..."
        super().__init__(f"parameter {name!r} = {shown}: {reason}")


class DatasetError(AEKitError):
    """A built-in dataset could not be obtained or failed its checksum."""


class SimulationError(AEKitError):
    """A simulation became unstable (NaN, blow-up) or was set up inconsistently."""


class OutputError(AEKitError, OSError):
    """An output file or folder cannot be written (read-only folder, a parent that is a file,
    disk full, ...).

    Parameters
    ----------
    path : str or os.PathLike
        The output that could not be written.
    reason : str
        What was wrong.
    """

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path = os.fspath(path)
        self.reason = reason
        super().__init__(f"cannot write {self.path}: {reason}")

    def __str__(self) -> str:  # OSError's own str would show the errno tuple
        return f"cannot write {self.path}: {self.reason}"


class AEKitWarning(UserWarning):
    """A result that aekit computed but that deserves doubt (too few events, dropped rows...).

    Filter it like any warning: ``warnings.simplefilter("ignore", AEKitWarning)``.
    """
