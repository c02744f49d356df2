"""Every number crackvision writes, named once: its key, unit, description and file spelling.

One table per kind of record:

- :data:`MOSAIC` — the metrics of one mosaic (:class:`crackvision.metrics.MosaicMetrics`):
  the JSON of ``crackvision measure --json``, the batch results table, compare's
  observations and, with :data:`RUN`, every row of a run's ``trajectory.csv`` and of
  an ensemble's ``summary.csv``;
- :data:`RUN` — what a simulation records beside the metrics at every cycle;
- :data:`CELL`, :data:`EDGE` — the per-cell and per-edge columns (the per-cell CSV
  and the GeoJSON properties).

A unit is relative to the mosaic's length unit (:attr:`Field.dimension`):
:func:`unit_of` turns it into a unit string for a mosaic in ``px`` or ``mm``, and
:func:`column_name` into the CSV column or GeoJSON property name, which carries a
length's unit (``area_px2``, ``d_H_mm``). Every writer takes its keys from these
tables and every reader checks :data:`SCHEMA_VERSION` (:func:`check_version`), so a
metric is added by one :class:`Field` here (docs/schema.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputFileError

__all__ = ["Field", "MOSAIC", "RUN", "CELL", "EDGE", "TRAJECTORY_KEYS", "OBSERVATION_KEYS", "SCHEMA_VERSION",
           "READABLE_VERSIONS", "DIMENSIONS", "unit_of", "column_name", "metric_record", "json_metrics",
           "check_version", "field_of"]

#: The version of the schema every file carries (``schema_version``); files without one are version 1.
SCHEMA_VERSION = 2
#: The schema versions this crackvision reads.
READABLE_VERSIONS = (2,)

#: The dimensions a field can have, with the power of the mosaic's length unit in each.
DIMENSIONS = {"dimensionless": 0, "count": 0, "degrees": 0, "flag": 0, "length": 1, "area": 2, "length4": 4}
_UNIT_WORDS = {"dimensionless": "1", "count": "count", "degrees": "deg", "flag": "bool"}


@dataclass(frozen=True)
class Field:
    """One named number.

    Attributes
    ----------
    key : str
        Its name in records, CSV headers (before the unit) and trajectories.
    dimension : str
        One of :data:`DIMENSIONS`: ``"length"``, ``"area"`` and ``"length4"`` are
        powers of the mosaic's length unit; the others carry no length.
    description : str
    json : tuple of str, optional
        Its path in the measure JSON (default ``(key,)``).
    attr : str or callable, optional
        The :class:`~crackvision.metrics.MosaicMetrics` attribute holding it
        (default `key`); ``"junctions.T"`` reads item T of ``junctions``; a callable
        computes it from the MosaicMetrics (whose ``resolution.mosaic`` is the mosaic measured).
    interval : bool
        Whether the metrics carry a confidence interval and standard error of it.
    trajectory : bool
        Whether a simulation records it at every cycle.
    integer : bool
    """

    key: str
    dimension: str
    description: str
    json: tuple = ()
    attr: object = ""
    interval: bool = False
    trajectory: bool = True
    integer: bool = False

    @property
    def power(self) -> int:
        """The power of the mosaic's length unit (0: no length)."""
        return DIMENSIONS[self.dimension]

    @property
    def path(self) -> tuple:
        return self.json or (self.key,)


def _fields(*fields: Field) -> dict:
    return {f.key: f for f in fields}


#: The metrics of one mosaic, in the order the JSON and the tables give them.
MOSAIC = _fields(
    Field("n", "dimensionless", "mean node corner degree n_k over interior nodes", interval=True),
    Field("v", "dimensionless", "mean cell corner degree v_N over interior cells", interval=True),
    Field("D", "dimensionless", "mean regularity D_N of the interior cells (1: regular polygons)", interval=True),
    Field("lambda", "dimensionless", "mean roundness 4 pi A / l^2 of the interior cells", attr="lambda_",
          interval=True),
    Field("p", "dimensionless", "fraction of centroid triangles whose circumcircle holds another centroid"),
    Field("d_H", "length", "Hausdorff distance between the cracks and the centroidal Voronoi diagram"),
    Field("d_H_rel", "dimensionless", "d_H over sqrt(mean interior-cell area)"),
    Field("d_M", "length", "mean distance between the cracks and the centroidal Voronoi diagram"),
    Field("d_M_rel", "dimensionless", "d_M over sqrt(mean interior-cell area)"),
    Field("cells", "count", "interior cells measured", integer=True),
    Field("d_H_error_bound", "length", "the largest error of d_H (half the subdivision spacing)", attr="d_H_error",
          trajectory=False),
    Field("interior_nodes", "count", "interior nodes (nodes of three or more cells, all interior)", attr="nodes",
          integer=True),
    Field("total_cells", "count", "all cells of the mosaic, border cells included", integer=True),
    Field("triangles", "count", "centroid triangles of p", integer=True, trajectory=False),
    Field("T_junctions", "count", "interior T-junctions", json=("junctions", "T"), attr="junctions.T",
          integer=True, trajectory=False),
    Field("Y_junctions", "count", "interior Y-junctions", json=("junctions", "Y"), attr="junctions.Y",
          integer=True, trajectory=False),
    Field("X_junctions", "count", "interior X-junctions (four or more cells)", json=("junctions", "X"),
          attr="junctions.X", integer=True, trajectory=False),
    Field("T_fraction", "dimensionless", "share of the interior nodes that are T-junctions",
          json=("junction_fractions", "T"), attr="fraction.T"),
    Field("Y_fraction", "dimensionless", "share of the interior nodes that are Y-junctions",
          json=("junction_fractions", "Y"), attr="fraction.Y"),
    Field("X_fraction", "dimensionless", "share of the interior nodes that are X-junctions",
          json=("junction_fractions", "X"), attr="fraction.X"),
    Field("crack_length", "length", "total length of the cracks (edges between two cells)"),
    Field("E", "length", "crack energy gamma * (sum of cell areas) + eta * (crack length); a length with the "
                         "default gamma = 0, eta = 1"),
    Field("epsilon", "length4", "geometrical energy, summed over the interior cells"),
    Field("epsilon_hat", "dimensionless", "epsilon / sum of G_hex A_i^2 over interior cells (1: a honeycomb)"),
    Field("node_sigma", "length", "the nodes' localisation error per axis (0: exact nodes; null: not known)",
          trajectory=False),
    Field("D_upper", "dimensionless", "the largest D the nodes' localisation error allows: the error-free D lies "
                                      "between D and D_upper", trajectory=False),
    Field("lambda_upper", "dimensionless", "lambda less the expected shift from the nodes' localisation error "
                                           "(second order): where the error-free lambda is expected", trajectory=False),
)

#: What a simulation records at every cycle beside :data:`MOSAIC` (``total_cells`` is in both: recorded
#: at every cycle, measured or not).
RUN = _fields(
    Field("cycle", "count", "wetting-drying cycle (0: the initial mosaic)", integer=True),
    Field("T", "dimensionless", "maturity time: cycle times the model's maturity step"),
    Field("max_displacement", "length", "largest node move in the cycle"),
    Field("max_change", "length", "largest change of a node's move from the cycle before"),
    Field("residual", "dimensionless", "largest distance of a node from its fixed point over the mean cell size"),
    MOSAIC["total_cells"],
    Field("t2_events", "count", "T2 events so far", integer=True),
)

#: The columns of a run's trajectory, in order (the angle histogram follows them).
TRAJECTORY_KEYS = tuple(RUN) + tuple(k for k, f in MOSAIC.items() if f.trajectory and k not in RUN)
#: The metrics of compare's observations.
OBSERVATION_KEYS = ("n", "v", "D", "lambda", "p", "d_H", "d_H_rel", "d_M", "d_M_rel", "epsilon_hat", "cells",
                    "node_sigma", "D_upper", "lambda_upper")

#: One row per cell (:func:`crackvision.metrics.cell_table`): the per-cell CSV and the GeoJSON cell properties.
CELL = _fields(
    Field("cell", "count", "cell id", integer=True),
    Field("interior", "flag", "whether the cell touches no domain boundary"),
    Field("area", "area", "area of the chord polygon"),
    Field("perimeter", "length", "perimeter of the chord polygon"),
    Field("centroid_x", "length", "area centroid, x"),
    Field("centroid_y", "length", "area centroid, y (in the file's frame: up in GeoJSON, the row in the CSV of a "
                                  "photo)"),
    Field("n_sides", "count", "nodes of the cell's ring", integer=True),
    Field("neighbours", "count", "cells sharing an edge with it", integer=True),
    Field("v_N", "count", "corners of the cell (interior angle below 180 - tau degrees)", integer=True),
    Field("D_N", "dimensionless", "regularity 1 / (1 + sum of corner-angle deviations)"),
    Field("lambda_N", "dimensionless", "roundness 4 pi A / l^2"),
    Field("epsilon", "length4", "geometrical energy of the cell"),
)

#: One row per edge: the GeoJSON edges layer.
EDGE = _fields(
    Field("edge", "count", "edge id", integer=True),
    Field("length", "length", "chord length"),
    Field("traced_length", "length", "length along the traced crack (photos)"),
    Field("width", "length", "crack width (photos)"),
    Field("generation", "count", "crack generation (1: the primary network; photos)", integer=True),
    Field("evidence", "dimensionless", "mean ridge evidence along the crack (photos)"),
)

_ALL = {**EDGE, **CELL, **RUN, **MOSAIC}


def field_of(key: str, table: dict | None = None) -> Field:
    """The :class:`Field` of `key` (in `table`, else in any table; a KeyError if none has it)."""
    return (table if table is not None else _ALL)[key]


def unit_of(key: str, units: str, table: dict | None = None) -> str:
    """The unit of `key` for a mosaic whose length unit is `units`.

    Examples
    --------
    >>> unit_of("d_H", "px"), unit_of("epsilon", "mm"), unit_of("area", "mm"), unit_of("n", "px")
    ('px', 'mm4', 'mm2', '1')
    >>> unit_of("cells", "px"), unit_of("d_H", "1")
    ('count', '1')
    """
    f = field_of(key, table)
    if not f.power:
        return _UNIT_WORDS[f.dimension]
    if units in ("1", ""):
        return "1"
    return f"{units}{f.power if f.power > 1 else ''}"


def column_name(key: str, units: str, table: dict | None = None) -> str:
    """The CSV column (GeoJSON property) of `key`: a length carries its unit and power, all else its key.

    A key no table holds keeps its name.

    Examples
    --------
    >>> column_name("area", "mm"), column_name("d_H", "px"), column_name("epsilon", "px")
    ('area_mm2', 'd_H_px', 'epsilon_px4')
    >>> column_name("v_N", "mm"), column_name("area", "1"), column_name("source", "mm")
    ('v_N', 'area', 'source')
    """
    try:
        power = field_of(key, table).power
    except KeyError:
        return key
    tag = "".join(c if c.isalnum() else "_" for c in str(units))
    if not power or units == "1" or not tag.strip("_"):
        return key
    return f"{key}_{tag}{power if power > 1 else ''}"


def _attr(metrics, name):
    if callable(name):
        return name(metrics)
    if name.startswith("junctions."):
        return metrics.junctions[name.split(".")[1]]
    if name.startswith("fraction."):
        return metrics.junctions[name.split(".")[1]] / metrics.nodes if metrics.nodes else math.nan
    return getattr(metrics, name)


def metric_record(metrics, keys=None) -> dict:
    """The flat record of a :class:`~crackvision.metrics.MosaicMetrics`: key -> int or float (NaN: not measured).

    Parameters
    ----------
    metrics : MosaicMetrics
    keys : iterable of str, optional
        The keys of :data:`MOSAIC` to give (default all of them).

    Examples
    --------
    >>> from crackvision.metrics import compute_metrics
    >>> from crackvision.synth import square_lattice
    >>> r = metric_record(compute_metrics(square_lattice(4, 4), n_boot=0))   # 2 x 2 interior squares, 1 inner node
    >>> r["n"], r["cells"], r["X_junctions"], r["X_fraction"]
    (4.0, 4, 1, 1.0)
    """
    out = {}
    for k in (MOSAIC if keys is None else keys):
        f = MOSAIC[k]
        x = _attr(metrics, f.attr or k)
        out[k] = int(x) if f.integer else float(x)
    return out


def json_metrics(record: dict) -> dict:
    """The metrics of a flat record placed at their JSON paths (nested where a path has two parts), NaN as None.

    Examples
    --------
    >>> json_metrics({"n": 3.0, "T_junctions": 2, "T_fraction": float("nan")})
    {'n': 3.0, 'junctions': {'T': 2}, 'junction_fractions': {'T': None}}
    """
    out: dict = {}
    for k, x in record.items():
        *parents, last = MOSAIC[k].path
        d = out
        for p in parents:
            d = d.setdefault(p, {})
        d[last] = x if isinstance(x, int) or math.isfinite(x) else None
    return out


def check_version(path, version, *, rewrite: str) -> None:
    """Refuse a file of a schema this crackvision does not read, in one line naming what to do.

    Parameters
    ----------
    path : str or os.PathLike
        The file, for the message.
    version : int, str or None
        Its ``schema_version`` (None or "": a file without one, version 1).
    rewrite : str
        How to write the file again with this crackvision (e.g. ``"run 'crackvision simulate' again"``).

    Raises
    ------
    InputFileError

    Examples
    --------
    >>> check_version("run/trajectory.csv", "2", rewrite="simulate again")
    >>> check_version("run/trajectory.csv", None, rewrite="run 'crackvision simulate' again")
    Traceback (most recent call last):
    ...
    crackvision.errors.InputFileError: run/trajectory.csv: written with schema version 1 (no schema_version), older than this crackvision reads (version 2); run 'crackvision simulate' again
    """
    found = 1 if version in (None, "") else version
    try:
        number = int(found)
    except (TypeError, ValueError):
        raise InputFileError(f"{path}: schema_version {found!r} is not a number; the file is corrupt: {rewrite}") \
            from None
    if number in READABLE_VERSIONS:
        return
    reads = f"version{'s' if len(READABLE_VERSIONS) > 1 else ''} {', '.join(map(str, READABLE_VERSIONS))}"
    if number < min(READABLE_VERSIONS):
        how = " (no schema_version)" if version in (None, "") else ""
        raise InputFileError(f"{path}: written with schema version {number}{how}, older than this crackvision "
                             f"reads ({reads}); {rewrite}")
    raise InputFileError(f"{path}: written with schema version {number}, newer than this crackvision reads "
                         f"({reads}); upgrade crackvision (pip install -U crackvision) to read it")
