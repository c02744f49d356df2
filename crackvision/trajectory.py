"""Per-cycle records of a simulation run: the one writer and reader of ``trajectory.csv``.

A trajectory has one row per recorded cycle and the columns of
:data:`crackvision.schema.TRAJECTORY_KEYS` in order, a length named with its unit
(:func:`crackvision.schema.column_name`: ``d_H_px`` for a run in pixels, ``d_H`` for
a unitless one), then the junction-angle histogram, one column per bin
(``angle_90_95`` counts the angles in [90°, 95°)), then ``units`` (the mosaic's
length unit) and ``schema_version`` (:data:`crackvision.schema.SCHEMA_VERSION`).
It opens in pandas as it is (``pandas.read_csv``); empty cells are metrics not
measured at that cycle.

:func:`write_trajectory` writes it atomically; :func:`read_trajectory` reads it
back, refusing a file of another schema version in one line.
"""

from __future__ import annotations

import csv
import io as _io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputFileError
from .io import atomic_write
from .schema import MOSAIC, RUN, SCHEMA_VERSION, TRAJECTORY_KEYS, check_version, column_name

__all__ = ["TrajectoryTable", "write_trajectory", "read_trajectory", "angle_columns", "TRAJECTORY_FILE"]

TRAJECTORY_FILE = "trajectory.csv"
_FIELDS = {**MOSAIC, **RUN}
_REWRITE = "run 'crackvision simulate' again to write it with this crackvision"


@dataclass
class TrajectoryTable:
    """A run's per-cycle records.

    Attributes
    ----------
    cycles : (T,) int64
    table : dict of str to (T,) float
        One entry per :data:`crackvision.schema.TRAJECTORY_KEYS` (NaN: not measured).
    angle_counts : (T, B) int64
    angle_bin_edges : (B + 1,) float, degrees
    units : str
        The mosaic's length unit (``"1"``: none).
    """

    cycles: np.ndarray
    table: dict
    angle_counts: np.ndarray
    angle_bin_edges: np.ndarray
    units: str = "1"


def angle_columns(edges) -> list[str]:
    """The histogram's column names for bin edges `edges` (degrees).

    Examples
    --------
    >>> angle_columns([0.0, 5.0, 10.0])
    ['angle_0_5', 'angle_5_10']
    """
    edges = np.asarray(edges, dtype=float)
    return [f"angle_{lo:g}_{hi:g}" for lo, hi in zip(edges[:-1], edges[1:])]


def _text(key: str, x) -> str:
    x = float(x)
    if not math.isfinite(x):
        return ""
    return str(int(x)) if _FIELDS[key].integer else repr(x)


def write_trajectory(path, table: dict, *, angle_counts=None, angle_bin_edges=(), units: str = "1") -> Path:
    """Write per-cycle records as ``trajectory.csv``, atomically.

    Parameters
    ----------
    path : str or os.PathLike
    table : dict of str to (T,) array
        Every key of :data:`crackvision.schema.TRAJECTORY_KEYS` (NaN where not measured).
    angle_counts : (T, B) int, optional
    angle_bin_edges : (B + 1,) float, degrees
    units : str
        The mosaic's length unit.

    Examples
    --------
    >>> import tempfile, os
    >>> from crackvision.schema import TRAJECTORY_KEYS
    >>> t = {k: np.array([0.0, 1.0]) for k in TRAJECTORY_KEYS}
    >>> p = write_trajectory(os.path.join(tempfile.mkdtemp(), "trajectory.csv"), t, units="px")
    >>> r = read_trajectory(p)
    >>> r.cycles.tolist(), r.units, r.table["d_H"].tolist()
    ([0, 1], 'px', [0.0, 1.0])
    """
    missing = [k for k in TRAJECTORY_KEYS if k not in table]
    if missing:
        raise ValueError(f"a trajectory needs the columns {', '.join(missing)}")
    rows = len(np.asarray(table["cycle"]))
    counts = np.zeros((rows, 0), np.int64) if angle_counts is None else np.asarray(angle_counts)
    header = [column_name(k, units) for k in TRAJECTORY_KEYS]
    header += angle_columns(angle_bin_edges) if counts.shape[1] else []
    header += ["units", "schema_version"]
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    columns = [np.asarray(table[k]) for k in TRAJECTORY_KEYS]
    for i in range(rows):
        w.writerow([_text(k, c[i]) for k, c in zip(TRAJECTORY_KEYS, columns)]
                   + [int(x) for x in counts[i]] + [units, SCHEMA_VERSION])
    with atomic_write(path, newline="", encoding="utf-8") as f:
        f.write(buf.getvalue())
    return Path(path)


def _rows(csv_path: Path) -> list:
    try:
        with open(csv_path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{csv_path}: cannot be read ({exc.__class__.__name__})") from None
    if not rows:
        raise InputFileError(f"{csv_path}: the trajectory is empty; the run directory is corrupt")
    return rows


def _numbers(csv_path: Path, body: list, columns: list) -> np.ndarray:
    try:
        return np.array([[float(r[i]) if r[i] != "" else np.nan for i in columns] for r in body], dtype=float)
    except ValueError:
        raise InputFileError(f"{csv_path}: a value is not a number; the run directory is corrupt") from None


def read_trajectory(path) -> TrajectoryTable:
    """Read a ``trajectory.csv`` (or the one of a run directory `path`) written by :func:`write_trajectory`.

    Raises
    ------
    InputFileError
        No trajectory, another schema version, missing columns, values that are not
        numbers, no cycle with metrics: one line naming the file and what to do.
    """
    path = Path(path)
    csv_path = path / TRAJECTORY_FILE if path.is_dir() else path
    if not csv_path.is_file():
        raise InputFileError(f"{path}: run directory has no {TRAJECTORY_FILE}; run 'crackvision simulate' again")
    rows = _rows(csv_path)
    header, body = rows[0], rows[1:]
    if any(len(r) != len(header) for r in body):
        raise InputFileError(f"{csv_path}: rows of unequal length; the run directory is corrupt")
    check_version(csv_path, body[0][header.index("schema_version")] if "schema_version" in header and body else None,
                  rewrite=_REWRITE)
    if not body:
        raise InputFileError(f"{csv_path}: the trajectory has no cycle; the run directory is corrupt")
    units = body[0][header.index("units")] if "units" in header else "1"
    names = {column_name(k, units): k for k in TRAJECTORY_KEYS}
    missing = [k for k in TRAJECTORY_KEYS if column_name(k, units) not in header]
    if missing:
        raise InputFileError(f"{csv_path}: missing column(s) {', '.join(column_name(k, units) for k in missing)}; "
                             "the run directory is corrupt")
    numeric = [i for i, k in enumerate(header) if k not in ("units", "schema_version")]
    data = _numbers(csv_path, body, numeric)
    col = {header[i]: data[:, j] for j, i in enumerate(numeric)}
    table = {names[h]: v for h, v in col.items() if h in names}
    angle = [h for h in col if h.startswith("angle_")]
    try:
        bins = [tuple(float(x) for x in h.split("_")[1:3]) for h in angle]
    except ValueError:
        raise InputFileError(f"{csv_path}: angle column {angle[0]!r} is not angle_LO_HI; the run directory is "
                             "corrupt") from None
    edges = np.array([b[0] for b in bins] + ([bins[-1][1]] if bins else []))
    counts = np.column_stack([col[h] for h in angle]).astype(np.int64) if angle else np.zeros((len(data), 0),
                                                                                               np.int64)
    if not np.isfinite(table["lambda"]).any():
        raise InputFileError(f"{csv_path}: no cycle has metrics; run the simulation with metrics on")
    return TrajectoryTable(cycles=table["cycle"].astype(np.int64), table=table, angle_counts=counts,
                           angle_bin_edges=edges, units=units)
