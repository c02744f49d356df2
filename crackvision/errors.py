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
    "WorkLimitError",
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


class WorkLimitError(ParameterError):
    """The work asked for is estimated to exceed a stated limit (time or memory) that the caller can raise."""


@contextlib.contextmanager
def reading(source, *, memory_hint: str = ""):
    """Turn any failure while reading or measuring `source` into a :class:`CrackvisionError` naming it.

    Our own errors pass with their type, `source` put in front of a message that
    does not name it; KeyboardInterrupt passes unchanged. MemoryError becomes a
    CrackvisionError that says `source` needs more memory than there is, followed by
    `memory_hint` (what to try). Anything else (a decoder's error, RecursionError
    from deeply nested JSON, OverflowError from a huge number, GEOS's
    TopologyException, a library warning turned into an error, ...) becomes one
    message that names `source`.

    Examples
    --------
    >>> with reading("cells.geojson"):
    ...     float(10 ** 400)
    Traceback (most recent call last):
    ...
    crackvision.errors.CrackvisionError: cells.geojson: cannot read or measure it (OverflowError: int too large to convert to float)
    >>> with reading("cells.geojson"):
    ...     raise ParameterError("no cell polygon")
    Traceback (most recent call last):
    ...
    crackvision.errors.ParameterError: cells.geojson: no cell polygon
    """
    name = str(source)
    try:
        yield
    except CrackvisionError as exc:
        if name in str(exc):
            raise
        try:
            renamed = type(exc)(f"{name}: {exc}")
        except Exception:  # an error type with other constructor arguments: as it is
            raise exc from None
        raise renamed from None
    except MemoryError:
        hint = f"; {memory_hint}" if memory_hint else ""
        raise CrackvisionError(f"{name}: reading or measuring it needs more memory than this machine has{hint}") \
            from None
    except Exception as exc:  # never a traceback for a bad input
        raise CrackvisionError(f"{name}: cannot read or measure it ({type(exc).__name__}: {exc})") from None
