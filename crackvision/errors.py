"""The exceptions crackvision raises.

Every error that a user can cause (bad input, invalid parameters, a mosaic that
cannot be measured) is a :class:`CrackvisionError`, whose message says what was
wrong and what to do. The CLI prints that message as one line on stderr.
"""

from __future__ import annotations

__all__ = [
    "CrackvisionError",
    "MosaicError",
    "NoInteriorCellsError",
    "ParameterError",
    "InputFileError",
]


class CrackvisionError(Exception):
    """Base class of all errors crackvision raises on purpose."""


class MosaicError(CrackvisionError, ValueError):
    """A mosaic is malformed: empty, non-finite, crossing edges, broken invariants."""


class NoInteriorCellsError(MosaicError):
    """A mosaic has no interior cell, so cell statistics are undefined."""


class ParameterError(CrackvisionError, ValueError):
    """A parameter is outside its valid range."""


class InputFileError(CrackvisionError, OSError):
    """An input file is missing, unreadable, corrupt or of an unknown kind."""
