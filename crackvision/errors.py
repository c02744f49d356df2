"""The exceptions crackvision raises.

Every error that a user can cause (bad input, invalid parameters, a mosaic that
cannot be measured) is a :class:`CrackvisionError`, whose message says what was
wrong and what to do. The CLI prints that message as one line on stderr.
"""

from __future__ import annotations

import contextlib

__all__ = [
    "CrackvisionError",
    "MosaicError",
    "NoInteriorCellsError",
    "ParameterError",
    "InputFileError",
    "UsageError",
    "reading",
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


class UsageError(ParameterError):
    """The command line contradicts itself, e.g. an output file that is also an input (CLI exit code 2)."""


@contextlib.contextmanager
def reading(source):
    """Turn any failure while reading or measuring `source` into a :class:`CrackvisionError` naming it.

    Our own errors, MemoryError and KeyboardInterrupt pass unchanged; anything else (a
    decoder's error, RecursionError from deeply nested JSON, OverflowError from a huge
    number, GEOS's TopologyException, ...) becomes one message that names `source`.

    Examples
    --------
    >>> with reading("cells.geojson"):
    ...     float(10 ** 400)
    Traceback (most recent call last):
    ...
    crackvision.errors.CrackvisionError: cells.geojson: cannot read or measure it (OverflowError: int too large to convert to float)
    """
    try:
        yield
    except (CrackvisionError, MemoryError):
        raise
    except Exception as exc:  # never a traceback for a bad input
        raise CrackvisionError(f"{source}: cannot read or measure it ({type(exc).__name__}: {exc})") from None
