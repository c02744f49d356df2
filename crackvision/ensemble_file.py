"""An ensemble directory's ``ensemble.json``: its one writer and reader.

``crackvision simulate --ensemble`` (:func:`sim.ensemble.run_ensemble`) writes it
with the ensemble's options, sweep, seeds and members; ``crackvision compare``
reads it to find the members. It lives in the core so that the core reads what
the simulator writes without importing the simulator.
"""

from __future__ import annotations

import json
from pathlib import Path

from .errors import InputFileError
from .io import atomic_write

__all__ = ["read_ensemble", "write_ensemble", "ENSEMBLE_FORMAT", "ENSEMBLE_VERSION", "ENSEMBLE_FILE"]

ENSEMBLE_FORMAT = "crackvision-ensemble"
ENSEMBLE_VERSION = 1
ENSEMBLE_FILE = "ensemble.json"


def write_ensemble(path, data: dict) -> None:
    """Write `data` as the ``ensemble.json`` of the ensemble directory `path`, atomically.

    `data` holds ``format`` (:data:`ENSEMBLE_FORMAT`) and ``version`` (:data:`ENSEMBLE_VERSION`).
    """
    with atomic_write(Path(path) / ENSEMBLE_FILE) as f:
        json.dump(data, f, indent=2, allow_nan=False)


def read_ensemble(path) -> dict:
    """The ``ensemble.json`` of the ensemble directory `path`.

    Raises
    ------
    InputFileError
        Missing, not JSON, or not an ensemble of a version this code knows.

    Examples
    --------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> write_ensemble(d, {"format": ENSEMBLE_FORMAT, "version": ENSEMBLE_VERSION, "members": []})
    >>> read_ensemble(d)["members"]
    []
    """
    p = Path(path) / ENSEMBLE_FILE
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputFileError(f"{path}: not an ensemble directory (no {ENSEMBLE_FILE})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(f"{p}: cannot be read as JSON ({type(exc).__name__}); the ensemble is corrupt") from None
    if not isinstance(data, dict) or data.get("format") != ENSEMBLE_FORMAT:
        raise InputFileError(f"{p}: not an {ENSEMBLE_FILE} of crackvision simulate --ensemble")
    if data.get("version") != ENSEMBLE_VERSION:
        raise InputFileError(f"{p}: ensemble format version {data.get('version')!r}, this crackvision reads "
                             f"version {ENSEMBLE_VERSION}; use the crackvision that wrote it")
    return data
