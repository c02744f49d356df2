"""Reading and writing mosaics: GeoJSON, compact JSON and npz; atomic file writes.

- **GeoJSON** (``.geojson``): a FeatureCollection of one layer that QGIS and
  geopandas open with no warning: the cells (one Polygon each, with its node ids,
  ``interior`` and per-cell metrics), or the nodes (Points, junction types) or
  the edges (LineStrings) by :func:`mosaic_to_geojson`. Unique feature ids, a
  local CRS in the mosaic's units, y up: a photo's mosaic (frame ``"image"``,
  y = row) is written as ``(x, -y)`` and read back exactly. The mosaic is read
  from its cells layer; a FeatureCollection of bare polygons, traced by hand, is
  read too (the cells are then noded by :meth:`Mosaic.from_polygons`), and so
  are crackvision's format-1 files (all features in one collection).
- **JSON** (``.json``): the arrays of the mosaic, compact, and its frame.
- **npz** (``.npz``): the same arrays in numpy's format.
- **Node history** (``nodes.npz`` of a simulation run): the node positions of a
  mosaic of fixed topology at several cycles, read and written only by
  :func:`read_node_history` and :func:`write_node_history`; cycle t's mosaic is
  ``initial.with_nodes(nodes[i])``.

Each round trip is lossless: floats are written with the shortest repr that
reads back to the same double.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import warnings
import zipfile
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon, shape

from .errors import InputFileError, MosaicError, ParameterError
from .mosaic import Mosaic, as_domain
from .schema import CELL, SCHEMA_VERSION, check_version, column_name

__all__ = ["atomic_write", "write_mosaic", "read_mosaic", "mosaic_to_geojson", "mosaic_from_geojson",
           "mosaic_to_dict", "mosaic_from_dict", "write_node_history", "read_node_history", "read_run_history",
           "unit_column", "read_cell_properties", "FORMAT", "FORMAT_VERSION", "FRAMES", "GEOJSON_LAYERS", "NODE_HISTORY_FORMAT",
           "NODE_HISTORY_VERSION"]

FORMAT = "crackvision.mosaic"
#: 2: GeoJSON of one layer, y up in the file, the frame stated (JSON, npz: the frame added); 1 is read too.
FORMAT_VERSION = 2
NODE_HISTORY_FORMAT = "crackvision.node_history"
NODE_HISTORY_VERSION = 2
#: The kinds of topology event a node history records (crackvision.topology), by their code.
EVENT_KINDS = ("T2", "absorb")


def usual_permissions(path, *, directory: bool = False) -> None:
    """Give a file (0666) or folder (0777) made by tempfile the permissions the umask allows.

    mkstemp and mkdtemp create them private (0600, 0700); an output renamed into
    place should look like any other file the user writes.
    """
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, (0o777 if directory else 0o666) & ~umask)


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", **kwargs):
    """Open a temporary file beside `path`; on success it replaces `path`, on error it vanishes.

    Examples
    --------
    >>> import os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "out.txt")
    >>> with atomic_write(p) as f:
    ...     _ = f.write("done")
    >>> from pathlib import Path
    >>> Path(p).read_text()
    'done'
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise InputFileError(f"cannot write {path}: the folder {directory} does not exist")
    if path.is_dir():
        raise InputFileError(f"cannot write {path}: it is a folder; give a file name")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise InputFileError(f"cannot write {path}: {exc.strerror or exc}") from None
    usual_permissions(tmp)
    try:
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


# ---------------------------------------------------------------------------
# dict / JSON


def _domain_to_lists(domain: Polygon) -> dict:
    return {
        "exterior": np.asarray(domain.exterior.coords).tolist(),
        "holes": [np.asarray(r.coords).tolist() for r in domain.interiors],
    }


def _check_mosaic(mosaic, function: str) -> None:
    if not isinstance(mosaic, Mosaic):
        raise ParameterError(f"{function} needs a Mosaic, got {type(mosaic).__name__}")


def mosaic_to_dict(mosaic: Mosaic, *, frame: str = "cartesian") -> dict:
    """The mosaic's arrays as a JSON-ready dict (the compact ``.json`` format), with its frame (:data:`FRAMES`)."""
    _check_mosaic(mosaic, "mosaic_to_dict")
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "frame": _check_frame(frame),
        "units": mosaic.units,
        "nodes": mosaic.nodes.tolist(),
        "cell_nodes": mosaic.cell_nodes.tolist(),
        "cell_offsets": mosaic.cell_offsets.tolist(),
        "interior": mosaic.interior.tolist(),
        "interior_explicit": bool(mosaic.interior_explicit),
        "domain": _domain_to_lists(mosaic.domain),
    }


def mosaic_from_dict(d: dict, *, with_frame: bool = False):
    """Inverse of :func:`mosaic_to_dict`; the mosaic passes :meth:`Mosaic.validate`.

    With `with_frame`, a (Mosaic, frame) pair: the frame the dict declares, else ``"cartesian"``.

    Raises
    ------
    InputFileError
        If `d` is not a crackvision mosaic of a version this crackvision reads, or is corrupt.
    MosaicError
        If its arrays do not make a valid mosaic.
    """
    if not isinstance(d, dict):
        raise InputFileError(f"a crackvision mosaic is a JSON object, got {type(d).__name__}")
    if d.get("format") != FORMAT:
        raise InputFileError(f"not a crackvision mosaic (format is {d.get('format')!r}, expected {FORMAT!r})")
    _check_version(d.get("version"))
    try:
        dom = d["domain"]
        domain = _polygon_of(dom["exterior"], dom.get("holes") or [])
        interior = d["interior"] if d.get("interior_explicit") else None
        nodes = np.asarray(d["nodes"], dtype=float)
        m = Mosaic(nodes.reshape(-1, 2) if nodes.size == 0 else nodes, _int_list(d["cell_nodes"], "cell_nodes"),
                   _int_list(d["cell_offsets"], "cell_offsets"), domain=domain, units=_file_units(d.get("units")),
                   interior=interior)
    except (InputFileError, MosaicError):
        raise
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
        raise InputFileError(f"corrupt crackvision mosaic: {exc.__class__.__name__}: {exc}") from None
    m = m.validate()
    return (m, _file_frame(d.get("frame"))) if with_frame else m


def _file_frame(frame) -> str:
    """The frame a file declares (:data:`FRAMES`), ``"cartesian"`` when it declares none."""
    if frame is None:
        return "cartesian"
    if frame not in FRAMES:
        raise InputFileError(f"the file's frame is {frame!r}; crackvision writes {' or '.join(FRAMES)}")
    return frame


def _check_version(version) -> None:
    if version is None:
        return
    if isinstance(version, bool) or not isinstance(version, (int, np.integer)) or not 1 <= version <= FORMAT_VERSION:
        raise InputFileError(f"crackvision mosaic version {version!r} is not one this crackvision reads (1 to "
                             f"{FORMAT_VERSION}); a newer crackvision wrote it: update crackvision")


def _file_units(units) -> str:
    """The units a file declares: a non-empty string, or '1' (unitless) when it declares none."""
    if units is None:
        return "1"
    if not isinstance(units, str) or not units.strip():
        raise InputFileError(f"the file's units must be a non-empty string such as 'px' or 'mm', got {units!r}")
    return units


def _int_list(values, name: str) -> np.ndarray:
    """A JSON list of whole numbers as int64, or an InputFileError (floats, strings, booleans refused)."""
    arr = np.asarray(values)
    if arr.size == 0:
        return np.zeros(arr.shape, np.int64)
    if arr.dtype.kind not in "iu":
        raise InputFileError(f"corrupt crackvision mosaic: {name} must be a list of integers, got {arr.dtype} values")
    return arr.astype(np.int64)


def _polygon_of(exterior, holes) -> Polygon:
    """A shapely polygon from ring coordinates read from a file; MosaicError if they are not numbers."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # complex numbers: refused, not silently truncated
        try:
            ext = np.asarray(exterior, dtype=float)
            hs = [np.asarray(h, dtype=float) for h in holes]
        except (TypeError, ValueError, OverflowError, Warning) as exc:
            raise MosaicError(f"the domain's rings must be lists of (x, y) numbers ({type(exc).__name__})") from None
    for r in [ext, *hs]:
        if r.ndim != 2 or r.shape[1] < 2 or len(r) < 3:
            raise MosaicError(f"the domain's rings must be lists of at least 3 (x, y) points, got shape {r.shape}")
        if not np.isfinite(r).all():
            raise MosaicError("the domain has non-finite coordinates")
    return Polygon(ext[:, :2], [h[:, :2] for h in hs] or None)


# ---------------------------------------------------------------------------
# GeoJSON

#: The coordinate frames of a mosaic. ``"image"``: a photo's pixel frame, x = column and y = row (down);
#: ``"cartesian"``: y up (simulations, synthetic mosaics, hand-traced files).
FRAMES = ("cartesian", "image")
#: The layers of a mosaic's GeoJSON, one geometry type each.
GEOJSON_LAYERS = {"cells": "Polygon", "nodes": "Point", "edges": "LineString"}
_METRES = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "nm": 1e-9, "km": 1e3}


def unit_column(key: str, units: str) -> str:
    """The name of column `key` with its unit, as the CSV and GeoJSON write it (:func:`crackvision.schema.column_name`).

    A column with a length gets the unit and its power (``area`` in mm is ``area_mm2``);
    counts, flags and ratios keep their name, and so does every column of a
    unitless mosaic (units ``"1"``).

    Examples
    --------
    >>> unit_column("area", "mm"), unit_column("perimeter", "px"), unit_column("epsilon", "px")
    ('area_mm2', 'perimeter_px', 'epsilon_px4')
    >>> unit_column("v_N", "mm"), unit_column("area", "1")
    ('v_N', 'area')
    """
    return column_name(key, units)


def _check_frame(frame) -> str:
    if frame not in FRAMES:
        raise ParameterError(f"frame must be one of {', '.join(map(repr, FRAMES))} ('image': y is the photo's row, "
                             f"down), got {frame!r}")
    return frame


def _file_xy(xy, frame: str) -> np.ndarray:
    """Coordinates between the mosaic and its GeoJSON: y -> 0 - y in the image frame (its own inverse, exact)."""
    out = np.array(xy, dtype=float)
    if frame == "image" and out.size:
        out[..., 1] = 0.0 - out[..., 1]
    return out


def _file_ring(coords, frame: str) -> list:
    """A closed ring as the file holds it: flipped and reversed in the image frame, so it stays counter-clockwise."""
    c = _file_xy(coords, frame)
    return (c[::-1] if frame == "image" else c).tolist()


def _file_ring_nodes(ring: np.ndarray, frame: str) -> np.ndarray:
    """A cell's node ring in the order of its file ring (the reversal keeps the first node; its own inverse)."""
    return np.concatenate([ring[:1], ring[:0:-1]]) if frame == "image" else ring


def _unflip(g, frame: str):
    """A shapely geometry read from the file, back in the mosaic's frame."""
    if frame != "image":
        return g
    import shapely

    return shapely.reverse(shapely.transform(g, lambda c: np.column_stack([c[:, 0], 0.0 - c[:, 1]])))


def _crs_member(units: str, frame: str) -> dict:
    """A local (engineering) CRS in the mosaic's units, so that GIS software assumes no longitude and latitude.

    RFC 7946 takes coordinates without a ``crs`` member as WGS 84 degrees; GDAL (QGIS,
    geopandas) reads this legacy member. The unit's factor is its length in metres for
    m, cm, mm, µm, nm and km, else 1 (pixels and unitless coordinates have none).
    """
    unit = units.replace('"', '""')
    what = "photo pixel frame, x = column, y = -row" if frame == "image" else "cartesian frame"
    wkt = (f'LOCAL_CS["crackvision {what} ({unit})",LOCAL_DATUM["{frame}",0],UNIT["{unit}",'
           f'{_METRES.get(units, 1.0)!r}],AXIS["x",EAST],AXIS["y",NORTH]]')
    return {"type": "name", "properties": {"name": wkt}}


def _finite(x) -> float | None:
    """A float for JSON, None for NaN."""
    x = float(x)
    return x if np.isfinite(x) else None


def mosaic_to_geojson(mosaic: Mosaic, *, layer: str = "cells", frame: str = "cartesian", tau: float | None = None,
                      cell_properties: dict | None = None, network=None) -> dict:
    """One layer of the mosaic as a GeoJSON FeatureCollection: its cells, nodes or edges.

    Every feature of a layer has the same geometry type and a unique ``id``; the
    collection holds a ``crackvision`` member (format, version, layer, frame, units,
    the domain) and a local ``crs`` in the mosaic's units, so that QGIS and geopandas
    open it with no warning and do not take the coordinates for degrees. The file's
    y axis points up: in the ``"image"`` frame (a photo's pixels, y = row) the file
    holds ``(x, -y)``, so the photo's top is the map's top, and
    :func:`mosaic_from_geojson` turns it back exactly.

    Parameters
    ----------
    mosaic : Mosaic
    layer : {"cells", "nodes", "edges"}
        ``"cells"``: one Polygon per cell with its node ids (``nodes``), ``interior``
        and per-cell metrics; the mosaic is read back from this layer alone.
        ``"nodes"``: one Point per node with its junction ``type`` (T, Y, X, ...).
        ``"edges"``: one LineString per edge with its end nodes ``u``, ``v``, its two
        ``cells`` (-1 off the domain) and its length.
    frame : {"cartesian", "image"}
        The frame of the mosaic's coordinates: ``"image"`` for a photo's mosaic
        (y down), ``"cartesian"`` (y up, written as it is) otherwise.
    tau : float, optional
        Corner tolerance (degrees) for the per-cell and per-node metrics written
        as properties; default that of :mod:`crackvision.metrics`.
    cell_properties : dict of (F,) arrays, optional
        Extra per-cell columns (cells layer).
    network : crackvision.image.network.CrackNetwork, optional
        The traced cracks of the mosaic's edges (:attr:`MeasureResult.network`): each
        edge's LineString then follows its crack, and carries its ``width``,
        ``generation``, ``evidence`` and ``traced_length`` beside the chord's ``length``.
        Cells stay the chord polygons.

    Lengths and areas are properties named with their unit (:func:`unit_column`:
    ``area_px2``, ``perimeter_mm``); ``centroid_y`` is in the file's frame, as the
    geometry is.

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> fc = mosaic_to_geojson(square_lattice(2, 2, units="px"), frame="image")
    >>> {f["geometry"]["type"] for f in fc["features"]}, [f["id"] for f in fc["features"]]
    ({'Polygon'}, [0, 1, 2, 3])
    >>> fc["crackvision"]["frame"], sorted(fc["features"][0]["properties"])[:3]
    ('image', ['D_N', 'area_px2', 'cell'])
    >>> mosaic_to_geojson(square_lattice(2, 2), layer="nodes")["features"][0]["geometry"]["type"]
    'Point'
    """
    from . import metrics

    _check_mosaic(mosaic, "mosaic_to_geojson")
    if layer not in GEOJSON_LAYERS:
        raise ParameterError(f"layer must be one of {', '.join(map(repr, GEOJSON_LAYERS))}, got {layer!r}")
    _check_frame(frame)
    tau = metrics.DEFAULT_TAU if tau is None else tau
    units = mosaic.units
    if layer == "cells":
        features = _cell_features(mosaic, frame, units, metrics.cell_table(mosaic, tau=tau), cell_properties)
    elif layer == "nodes":
        features = _node_features(mosaic, frame, metrics.node_table(mosaic, tau=tau))
    else:
        features = _edge_features(mosaic, frame, units, network)
    meta = {"format": FORMAT, "version": FORMAT_VERSION, "layer": layer, "frame": frame,
            "axes": "x = column, y = -row of the photo, in units" if frame == "image" else "x, y (y up), in units",
            "units": units, "schema_version": SCHEMA_VERSION, "tau_deg": float(tau),
            "interior_explicit": bool(mosaic.interior_explicit),
            "n_cells": mosaic.n_cells, "n_nodes": mosaic.n_nodes, "n_edges": mosaic.n_edges}
    if layer == "cells":
        dom = mosaic.domain
        meta["domain"] = {"exterior": _file_ring(dom.exterior.coords, frame),
                          "holes": [_file_ring(r.coords, frame) for r in dom.interiors]}
    return {"type": "FeatureCollection", "name": layer, "crs": _crs_member(units, frame), "crackvision": meta,
            "features": features}


def _cell_features(mosaic: Mosaic, frame: str, units: str, cells: dict, extra: dict | None) -> list:
    cells = dict(cells)
    cells["centroid_y"] = _file_xy(np.column_stack([cells["centroid_x"], cells["centroid_y"]]), frame)[:, 1]
    cols = {unit_column(k, units): np.asarray(v).tolist() for k, v in cells.items() if k not in ("cell", "interior")}
    cols.update({k: np.asarray(v).tolist() for k, v in (extra or {}).items()})
    interior = mosaic.interior.tolist()
    xy = mosaic.nodes
    features = []
    for f in range(mosaic.n_cells):
        ring = mosaic.cell(f)
        coords = _file_ring(np.vstack([xy[ring], xy[ring[:1]]]), frame)
        props = {"cell": f, "interior": interior[f], "nodes": _file_ring_nodes(ring, frame).tolist()}
        props.update({k: v[f] for k, v in cols.items()})
        features.append({"type": "Feature", "id": f, "geometry": {"type": "Polygon", "coordinates": [coords]},
                         "properties": props})
    return features


def read_cell_properties(source) -> tuple[dict, str]:
    """The per-cell properties of a cells layer written by :func:`mosaic_to_geojson`, by key, and its units.

    Parameters
    ----------
    source : str, os.PathLike or dict
        A ``.geojson`` file or its FeatureCollection.

    Returns
    -------
    columns : dict of str to (F,) ndarray
        One entry per key of :data:`crackvision.schema.CELL` (``area``, not ``area_px2``),
        in the file's frame (``centroid_y`` up), plus any extra properties under their own names.
    units : str
        The mosaic's length unit: ``area`` is in ``units`` squared.

    Raises
    ------
    InputFileError
        Not a cells layer of crackvision, another schema version, or a property missing.

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> cols, units = read_cell_properties(mosaic_to_geojson(square_lattice(2, 2, units="mm")))
    >>> units, cols["area"].tolist(), cols["interior"].tolist()
    ('mm', [1.0, 1.0, 1.0, 1.0], [False, False, False, False])
    """
    name = "<geojson>" if isinstance(source, dict) else os.fspath(source)
    if isinstance(source, dict):
        fc = source
    else:
        try:
            fc = json.loads(Path(source).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputFileError(f"{name}: cannot be read as GeoJSON ({type(exc).__name__})") from None
    meta = fc.get("crackvision") if isinstance(fc, dict) else None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or meta.get("layer") != "cells":
        raise InputFileError(f"{name}: not a cells layer written by crackvision (measure --geojson, write_mosaic)")
    check_version(name, meta.get("schema_version"), rewrite="write it again with crackvision measure --geojson")
    units = str(meta.get("units", "1"))
    props = [f.get("properties") or {} for f in fc.get("features", [])]
    names = {column_name(k, units): k for k in CELL}
    missing = [c for c in names if props and c not in props[0]]
    if missing:
        raise InputFileError(f"{name}: the cells have no property {', '.join(missing)}; write the file again with "
                             "crackvision measure --geojson")
    keys = list(props[0]) if props else list(names)
    return {names.get(c, c): np.array([p.get(c) for p in props]) for c in keys if c != "nodes"}, units


def _node_features(mosaic: Mosaic, frame: str, nodes: dict) -> list:
    cols = {k: np.asarray(v).tolist() for k, v in nodes.items() if k not in ("x", "y")}
    xy = _file_xy(mosaic.nodes, frame).tolist()
    return [{"type": "Feature", "id": u, "geometry": {"type": "Point", "coordinates": xy[u]},
             "properties": {k: v[u] for k, v in cols.items()}} for u in range(mosaic.n_nodes)]


def _edge_features(mosaic: Mosaic, frame: str, units: str, network) -> list:
    if network is not None and len(network.edges) != mosaic.n_edges:
        raise ValueError("the network was traced for another mosaic (its edges differ)")
    ec = mosaic.edge_cells.tolist()
    lengths = mosaic.edge_lengths.tolist()
    length, traced, width = (unit_column(k, units) for k in ("length", "traced_length", "width"))
    traced_lengths = network.lengths.tolist() if network is not None else None
    features = []
    for e, (a, b) in enumerate(mosaic.edges.tolist()):
        props = {"edge": e, "u": a, "v": b, "cells": ec[e], length: lengths[e]}
        path = mosaic.nodes[[a, b]]
        if network is not None:
            path = network.path(e)
            props.update({traced: traced_lengths[e],
                          width: _finite(network.width[e]), "generation": int(network.generation[e]),
                          "evidence": _finite(network.ridge[e])})
        features.append({"type": "Feature", "id": e,
                         "geometry": {"type": "LineString", "coordinates": _file_xy(path, frame).tolist()},
                         "properties": props})
    return features


def _read_features(feats: list, frame: str):
    """The cells ``(polygon, properties, feature index)``, the domain and its feature index, and the node positions.

    Polygons and node positions are in the mosaic's frame (y = row again for the image
    frame); the domain is None when no feature has role ``"domain"``.
    """
    cells, domain, domain_k, node_xy = [], None, None, {}
    for k, feat in enumerate(feats):
        try:
            if not isinstance(feat, dict):
                raise InputFileError(f"GeoJSON feature {k} is not an object")
            props = feat.get("properties") or {}
            geom = feat.get("geometry")
            role = props.get("role", "cell")
            gtype = geom.get("type") if isinstance(geom, dict) else None
            if role == "cell" and gtype not in ("Polygon", "MultiPolygon"):
                raise InputFileError(f"GeoJSON feature {k} is a cell but its geometry is {gtype or 'missing'}; a cell "
                                     "is a Polygon (give other features a role such as 'node' or 'edge', or remove "
                                     "them)")
            if geom is None:
                continue
            if role == "domain":
                if domain is not None:
                    raise InputFileError(f"GeoJSON features {domain_k} and {k} both have role 'domain'; keep one")
                domain, domain_k = _unflip(_shape(geom, k), frame), k
                if domain.geom_type == "MultiPolygon" and len(domain.geoms) == 1:
                    domain = domain.geoms[0]
                if domain.geom_type != "Polygon":
                    raise InputFileError(f"GeoJSON feature {k} (the domain) is a {domain.geom_type}; the domain is "
                                         "one Polygon")
            elif role == "node":
                node_id = props["id"]
                if isinstance(node_id, bool) or not isinstance(node_id, int) or node_id < 0:
                    raise InputFileError(f"GeoJSON feature {k} (a node) has id {node_id!r}; node ids are 0..V-1")
                node_xy[node_id] = _file_xy(geom["coordinates"], frame)
            elif role == "cell":
                g = _shape(geom, k)
                if g.geom_type == "MultiPolygon":
                    if len(g.geoms) != 1:
                        raise InputFileError(f"GeoJSON feature {k} is a MultiPolygon of {len(g.geoms)} parts; one cell "
                                             "per feature")
                    g = g.geoms[0]
                cells.append((_unflip(g, frame), props, k))
        except (InputFileError, MosaicError):
            raise
        except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
            raise InputFileError(f"GeoJSON feature {k} is malformed: {exc}") from None
    return cells, domain, domain_k, node_xy


def mosaic_from_geojson(fc: dict, *, units: str | None = None, with_frame: bool = False):
    """A mosaic from a GeoJSON FeatureCollection.

    A cells layer written by :func:`mosaic_to_geojson` is rebuilt exactly (node ids,
    interior flags and, in the image frame, y = row again), and so is a file of
    crackvision's format 1 (cells, nodes, edges and the domain in one collection).
    Any other collection of Polygon features is taken as hand-traced cells, as they
    are (y up): a feature whose property ``role`` is ``"domain"`` gives the domain,
    else the outline of the union of the cells; vertices are merged and noded by
    :meth:`Mosaic.from_polygons`.

    Parameters
    ----------
    fc : dict
    units : str, optional
        The length unit of the coordinates; by default the one the file declares.
    with_frame : bool
        Also return the frame of the mosaic (``"image"`` or ``"cartesian"``, see
        :data:`FRAMES`): the one the file declares, ``"cartesian"`` if none.

    Returns
    -------
    Mosaic, or (Mosaic, str) with `with_frame`

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(2, 2)
    >>> back, frame = mosaic_from_geojson(mosaic_to_geojson(m, frame="image"), with_frame=True)
    >>> frame, bool((back.nodes == m.nodes).all())
    ('image', True)
    """
    if not isinstance(fc, dict) or fc.get("type") != "FeatureCollection":
        raise InputFileError("a GeoJSON mosaic must be a FeatureCollection of cell polygons")
    meta = fc.get("crackvision") or {}
    if not isinstance(meta, dict):
        raise InputFileError("the GeoJSON's 'crackvision' member must be an object")
    ours = meta.get("format") == FORMAT
    frame = "cartesian"
    if ours:
        _check_version(meta.get("version"))
        frame = _file_frame(meta.get("frame"))
        layer = meta.get("layer", "cells")
        if layer != "cells":
            raise InputFileError(f"this GeoJSON is the {layer} layer of a mosaic ({GEOJSON_LAYERS.get(layer, '?')} "
                                 "features); read the mosaic from its cells layer (the file of measure --geojson)")
    feats = fc.get("features")
    if not isinstance(feats, list):
        raise InputFileError("GeoJSON FeatureCollection has no 'features' list")
    if units is None:
        units = _file_units(meta.get("units"))
    cells, domain, domain_k, node_xy = _read_features(feats, frame)
    if not cells:
        raise InputFileError("the GeoJSON has no cell polygon; a mosaic needs at least one Polygon feature")
    labels = [f"GeoJSON feature {k}" for _, _, k in cells]
    if domain is None and ours and "domain" in meta:
        domain, domain_k = _meta_domain(meta["domain"], frame), "crackvision.domain"
    if domain is not None:
        try:
            domain = as_domain(domain)
        except MosaicError as exc:
            raise MosaicError(f"GeoJSON feature {domain_k} (the domain): {exc}") from None
    exact = _exact_rings(cells, node_xy, frame) if ours and all("nodes" in p for _, p, _ in cells) else None
    if exact is not None:
        nodes, order, rings = exact
        sizes = [len(r) for r in rings]
        interior = [bool(cells[i][1].get("interior")) for i in order] if meta.get("interior_explicit") else None
        m = Mosaic(nodes, np.concatenate(rings), np.concatenate([[0], np.cumsum(sizes)]),
                   domain=domain if domain is not None else _union_outline([c for c, _, _ in cells]),
                   units=units, interior=interior)
        problems = m.problems(names=lambda f: labels[order[f]])
        if problems:
            raise MosaicError("the GeoJSON's cells do not make a valid mosaic: " + "; ".join(problems))
        return (m, frame) if with_frame else m
    traced = Mosaic.from_polygons([c for c, _, _ in cells], domain=domain, units=units, labels=labels)
    m = traced.to_junctions()
    problems = m.problems(names=lambda f: labels[f])
    if problems:
        raise MosaicError("the cells, with their traced cracks straightened into chords between junctions, do not "
                          "make a valid mosaic (trace the cracks with vertices at their bends and junctions): "
                          + "; ".join(problems))
    return (m, frame) if with_frame else m


def _meta_domain(dom, frame: str) -> Polygon:
    """The domain of a cells layer's ``crackvision`` member, in the mosaic's frame."""
    if not isinstance(dom, dict) or "exterior" not in dom:
        raise InputFileError("the GeoJSON's crackvision domain must be an object with an 'exterior' ring")
    holes = dom.get("holes") or []
    if not isinstance(holes, list):
        raise InputFileError("the GeoJSON's crackvision domain holes must be a list of rings")
    return _unflip(_polygon_of(dom["exterior"], holes), frame)


def _exact_rings(cells: list, node_xy: dict, frame: str):
    """(nodes, cell order, node rings) of a file written by crackvision, or None if its cells were edited.

    The nodes come from the node features of format 1, else from the cell rings
    (their ``nodes`` ids and vertices); cells edited after writing (in QGIS, say)
    no longer match them, and are then rebuilt from their polygons.
    """
    try:
        order = sorted(range(len(cells)), key=lambda i: cells[i][1].get("cell", cells[i][1].get("id", i)))
        rings = [_file_ring_nodes(_int_list(cells[i][1]["nodes"], "a cell's nodes").ravel(), frame) for i in order]
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputFileError(f"GeoJSON nodes or cells are malformed: {exc}") from None
    coords = [np.asarray(cells[i][0].exterior.coords)[:-1, :2] for i in order]
    if any(len(r) != len(c) for r, c in zip(rings, coords)):
        return None
    from_cells = not node_xy
    if from_cells:  # format 2: the nodes are the cells' vertices
        for r, c in zip(rings, coords):
            for u, xy in zip(r.tolist(), c):
                node_xy.setdefault(u, xy)
    n_nodes = max(node_xy) + 1
    if len(node_xy) != n_nodes:  # ids are distinct and >= 0: 0..V-1 exactly when the largest is V-1
        if from_cells:
            return None  # a cell deleted in a GIS: its nodes are gone; rebuilt from the polygons
        raise InputFileError("GeoJSON node ids are not 0..V-1; the file is corrupt")
    try:
        nodes = np.array([node_xy[u] for u in range(n_nodes)], dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputFileError(f"GeoJSON nodes or cells are malformed: {exc}") from None
    edited = nodes.ndim != 2 or nodes.shape[1] != 2 or any(
        r.max(initial=-1) >= n_nodes or r.min(initial=0) < 0 or not np.array_equal(nodes[r], c)
        for r, c in zip(rings, coords))
    return None if edited else (nodes, order, rings)


def _shape(geom: dict, k: int):
    """shapely's geometry of a GeoJSON geometry, or an InputFileError naming feature `k`."""
    import shapely

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # shapely warns on NaN coordinates: refused below with one message
        try:
            g = shape(geom)
        except shapely.errors.GEOSException as exc:
            raise InputFileError(f"GeoJSON feature {k} has a malformed geometry ({exc})") from None
        if g.is_empty:
            raise InputFileError(f"GeoJSON feature {k} has an empty geometry")
        xy = shapely.get_coordinates(g)
    if not np.isfinite(xy).all():
        raise MosaicError(f"GeoJSON feature {k} has non-finite coordinates (NaN or infinite)")
    return g


def _union_outline(polys):
    import shapely

    u = shapely.union_all(polys)
    if not isinstance(u, Polygon):
        raise InputFileError("the cells do not form one connected region; add a feature with role 'domain'")
    return u


# ---------------------------------------------------------------------------
# files


def write_mosaic(mosaic: Mosaic, path, *, frame: str = "cartesian", tau: float | None = None,
                 cell_properties: dict | None = None) -> Path:
    """Write a mosaic atomically; the format follows the extension (.geojson, .json, .npz).

    A ``.geojson`` is the cells layer of :func:`mosaic_to_geojson`; `frame` is the
    frame of the mosaic's coordinates (:data:`FRAMES`: ``"image"`` for a photo's,
    y = row), which every format records and :func:`read_mosaic` returns with
    ``with_frame=True``.

    Examples
    --------
    >>> import os, tempfile
    >>> from crackvision.synth import hexagon_lattice
    >>> p = os.path.join(tempfile.mkdtemp(), "m.npz")
    >>> m = hexagon_lattice(3, 3)
    >>> bool((read_mosaic(write_mosaic(m, p)).nodes == m.nodes).all())
    True
    """
    _check_mosaic(mosaic, "write_mosaic")
    if not isinstance(path, (str, os.PathLike)):
        raise InputFileError(f"a mosaic file must be a path (str or os.PathLike), got {type(path).__name__}")
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".geojson":
        data = mosaic_to_geojson(mosaic, frame=frame, tau=tau, cell_properties=cell_properties)
        with atomic_write(path) as f:
            f.write(json.dumps(data, allow_nan=False))
    elif ext == ".json":
        with atomic_write(path) as f:
            f.write(json.dumps(mosaic_to_dict(mosaic, frame=frame), allow_nan=False))
    elif ext == ".npz":
        d = mosaic_to_dict(mosaic, frame=frame)
        holes = [np.asarray(h, dtype=float) for h in d["domain"]["holes"]]
        with atomic_write(path, "wb") as f:
            np.savez_compressed(
                f, format=np.array(FORMAT), version=np.array(FORMAT_VERSION), units=np.array(mosaic.units),
                frame=np.array(frame),
                nodes=mosaic.nodes, cell_nodes=mosaic.cell_nodes, cell_offsets=mosaic.cell_offsets,
                interior=mosaic.interior, interior_explicit=np.array(mosaic.interior_explicit),
                domain_exterior=np.asarray(d["domain"]["exterior"], dtype=float),
                domain_holes=np.concatenate(holes) if holes else np.zeros((0, 2)),
                domain_hole_sizes=np.array([len(h) for h in holes], dtype=np.int64),
            )
    else:
        raise InputFileError(f"cannot write {path}: use a .geojson, .json or .npz file name")
    return path


def read_mosaic(path, *, units: str | None = None, with_frame: bool = False):
    """Read a mosaic written by :func:`write_mosaic`, or a GeoJSON of hand-traced cell polygons.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.geojson``, ``.json`` or ``.npz`` file.
    units : str, optional
        The length unit of the coordinates; by default the one the file declares.
    with_frame : bool
        Also return the frame of the mosaic's coordinates (:data:`FRAMES`): the one
        the file declares, ``"cartesian"`` if none (hand-traced files, format 1).

    Returns
    -------
    Mosaic, or (Mosaic, str) with `with_frame`
        A mosaic that passes :meth:`Mosaic.validate`, in its own frame (a photo's
        mosaic with y = row again).

    Raises
    ------
    InputFileError
        If the file is missing, unreadable, of an unknown kind or corrupt.
    MosaicError
        If its cells do not make a valid mosaic (a cell that is not simple, a
        duplicate, overlapping cells, a domain that does not hold them, ...): the
        message names the feature and a point. Nothing is dropped silently.

    Examples
    --------
    >>> read_mosaic(123)
    Traceback (most recent call last):
    ...
    crackvision.errors.InputFileError: a mosaic file must be a path (str or os.PathLike), got int
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputFileError(f"a mosaic file must be a path (str or os.PathLike), got {type(path).__name__}")
    if units is not None and (not isinstance(units, str) or not units.strip()):
        raise ParameterError(f"units must be a non-empty string such as 'px' or 'mm', got {units!r}")
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"{path}: no such file")
    if not path.is_file():
        raise InputFileError(f"{path}: not a file")
    ext = path.suffix.lower()
    if ext == ".npz":
        try:
            _check_npz_size(path)
            with np.load(path, allow_pickle=False) as z:
                if not isinstance(z, np.lib.npyio.NpzFile):
                    raise InputFileError(f"{path}: not a crackvision mosaic (a bare .npy array, not an npz archive)")
                if "format" not in z.files or str(z["format"]) != FORMAT:
                    raise InputFileError(f"{path}: not a crackvision mosaic")
                if "version" in z.files:
                    _check_version(int(z["version"]))
                sizes = z["domain_hole_sizes"]
                holes = np.split(z["domain_holes"], np.cumsum(sizes)[:-1]) if len(sizes) else []
                domain = _polygon_of(z["domain_exterior"], holes)
                interior = z["interior"] if bool(z["interior_explicit"]) else None
                m = Mosaic(z["nodes"], z["cell_nodes"], z["cell_offsets"], domain=domain,
                           units=units or _file_units(str(z["units"])), interior=interior)
                frame = _file_frame(str(z["frame"]) if "frame" in z.files else None)
            m = m.validate()
            return (m, frame) if with_frame else m
        except (InputFileError, MosaicError) as exc:
            raise type(exc)(f"{path}: {exc}") from None
        except (OSError, KeyError, ValueError, TypeError, IndexError, zipfile.BadZipFile, EOFError) as exc:
            if isinstance(exc, ValueError) and "pickle" in str(exc):
                raise InputFileError(f"{path}: corrupt npz mosaic (an object array; crackvision never loads "
                                     "pickled data)") from None
            raise InputFileError(f"{path}: corrupt npz mosaic ({exc.__class__.__name__}: {exc})") from None
    if ext in (".json", ".geojson"):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputFileError(f"{path}: not valid JSON ({exc})") from None
        except RecursionError:
            raise InputFileError(f"{path}: JSON nested too deeply to be a mosaic") from None
        except OSError as exc:
            raise InputFileError(f"{path}: cannot read it ({exc.strerror or exc})") from None
        try:
            if isinstance(data, dict) and data.get("type") == "FeatureCollection":
                return mosaic_from_geojson(data, units=units, with_frame=with_frame)
            if isinstance(data, dict) and data.get("format") == FORMAT:
                m, frame = mosaic_from_dict(data, with_frame=True)
                if units is not None:
                    m = Mosaic(m.nodes, m.cell_nodes, m.cell_offsets, domain=m.domain, units=units,
                               interior=m.interior if m.interior_explicit else None)
                return (m, frame) if with_frame else m
        except (InputFileError, MosaicError) as exc:
            raise type(exc)(f"{path}: {exc}") from None
        except RecursionError:
            raise InputFileError(f"{path}: JSON nested too deeply to be a mosaic") from None
        raise InputFileError(f"{path}: neither a GeoJSON FeatureCollection nor a crackvision mosaic JSON")
    raise InputFileError(f"{path}: unknown mosaic file type {ext!r}; use .geojson, .json or .npz")


# More array elements than this in a mosaic npz are refused before loading (about 16 GB of float64).
NPZ_MAX_ELEMENTS = 2**31


def _check_npz_size(path: Path) -> None:
    """Refuse an npz whose array headers declare more than :data:`NPZ_MAX_ELEMENTS` elements, before allocating."""
    try:
        with zipfile.ZipFile(path) as zf:
            total = 0
            for info in zf.infolist():
                if not info.filename.endswith(".npy"):
                    continue
                with zf.open(info) as f:
                    version = np.lib.format.read_magic(f)
                    if version == (1, 0):
                        shape, _, _ = np.lib.format.read_array_header_1_0(f)
                    else:
                        shape, _, _ = np.lib.format.read_array_header_2_0(f)
                total += int(np.prod(shape, dtype=object))
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise InputFileError(f"{path}: corrupt npz mosaic ({exc.__class__.__name__}: {exc})") from None
    if total > NPZ_MAX_ELEMENTS:
        raise InputFileError(f"{path}: the npz declares {total:.3g} array elements, more than any mosaic crackvision "
                             f"measures ({NPZ_MAX_ELEMENTS:.3g}); the file is corrupt or crafted")


# ---------------------------------------------------------------------------
# node history (per-cycle node positions of a run, and its topology events)


def _check_node_history(cycles: np.ndarray, nodes: np.ndarray) -> str | None:
    """What is wrong with a (cycles, nodes) pair, or None."""
    if cycles.ndim != 1 or cycles.dtype.kind not in "iu":
        return f"cycles must be a 1-D integer array, got shape {cycles.shape} of {cycles.dtype}"
    if nodes.ndim != 3 or nodes.shape[2] != 2 or nodes.dtype.kind != "f":
        return f"nodes must be a (T, V, 2) float array, got shape {nodes.shape} of {nodes.dtype}"
    return _check_run_history(cycles, list(nodes), [])


def write_node_history(path, cycles, nodes, events=None) -> Path:
    """Write node positions at several cycles of a run (``nodes.npz``), atomically.

    Parameters
    ----------
    path : str or Path
        The file to write (by convention ``nodes.npz`` in a run directory).
    cycles : (T,) array_like of int
        The cycles, non-negative and strictly increasing.
    nodes : (T, V, 2) array_like of float, or a list of T (V_t, 2) arrays
        ``nodes[i]`` are the node positions after cycle ``cycles[i]``, in mosaic
        units, in the node order of the mosaic of that cycle: the run's initial
        mosaic after the `events` of the cycles up to ``cycles[i]``.
    events : list of crackvision.topology.TopologyEvent or dict, optional
        The run's T2 events (``cycle``, ``cell``, ``point``, ``removed``). A run
        without events and with one node count is written in version 1 layout
        (one (T, V, 2) array), read by every crackvision.

    Returns
    -------
    Path

    Raises
    ------
    ParameterError
        If the arrays do not have these shapes, or the cycles do not increase.
    InputFileError
        If the file cannot be written.

    Examples
    --------
    >>> import os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "nodes.npz")
    >>> xy = np.arange(12.0).reshape(3, 2, 2)
    >>> cycles, nodes = read_node_history(write_node_history(p, [0, 5, 9], xy))
    >>> cycles.tolist(), bool(np.array_equal(nodes, xy))
    ([0, 5, 9], True)
    """
    c = np.asarray(cycles)
    if c.size == 0 or (c.dtype.kind == "f" and np.isfinite(c).all() and (c == np.round(c)).all()):
        c = c.astype(np.int64)  # whole numbers given as floats (a trajectory column) are cycles too
    if isinstance(nodes, (list, tuple)):
        parts = [np.asarray(x) for x in nodes]
        same = len({x.shape for x in parts}) <= 1
        x = np.stack(parts) if parts and same else None
    else:
        parts, x = None, np.asarray(nodes)
    events = [e if isinstance(e, dict) else e.to_dict() for e in (events or [])]
    if x is not None and not events:
        if x.dtype.kind in "iu" or x.size == 0:
            x = x.astype(np.float64)
        problem = _check_node_history(c, x)
        if problem:
            raise ParameterError(f"cannot write a node history: {problem}")
        with atomic_write(Path(path), "wb") as f:
            np.savez(f, format=np.array(NODE_HISTORY_FORMAT), version=np.array(1), cycle=c.astype(np.int64),
                     nodes=x.astype(np.float64))
        return Path(path)
    if parts is None:
        parts = list(x)
    parts = [np.asarray(p, dtype=np.float64) for p in parts]
    problem = _check_run_history(c, parts, events)
    if problem:
        raise ParameterError(f"cannot write a node history: {problem}")
    flat = np.concatenate(parts) if parts else np.zeros((0, 2))
    with atomic_write(Path(path), "wb") as f:
        np.savez(f, format=np.array(NODE_HISTORY_FORMAT), version=np.array(2), cycle=c.astype(np.int64),
                 nodes_flat=flat, node_offsets=np.r_[0, np.cumsum([len(p) for p in parts])].astype(np.int64),
                 event_cycle=np.array([e["cycle"] for e in events], dtype=np.int64),
                 event_cell=np.array([e["cell"] for e in events], dtype=np.int64),
                 event_point=np.array([e["point"] for e in events], dtype=np.float64).reshape(-1, 2),
                 event_removed=np.array([e.get("removed", 1) for e in events], dtype=np.int64),
                 event_kind=np.array([EVENT_KINDS.index(e.get("kind", "T2")) for e in events], dtype=np.int64))
    return Path(path)


def _check_run_history(cycles: np.ndarray, parts: list, events: list) -> str | None:
    """What is wrong with a (cycles, positions, events) history, or None."""
    if cycles.ndim != 1 or cycles.dtype.kind not in "iu":
        return f"cycles must be a 1-D integer array, got shape {cycles.shape} of {cycles.dtype}"
    if len(cycles) != len(parts):
        return f"{len(cycles)} cycles for {len(parts)} sets of node positions"
    if len(cycles) and (cycles[0] < 0 or (np.diff(cycles) <= 0).any()):
        return "cycles must be non-negative and strictly increasing"
    for x in parts:
        if x.ndim != 2 or x.shape[1] != 2:
            return f"node positions must be (V, 2) arrays, got shape {x.shape}"
        if not np.isfinite(x).all():
            return "node positions must be finite"
    ec = [int(e["cycle"]) for e in events]
    if any(b < a for a, b in zip(ec, ec[1:])) or any(e < 1 for e in ec):
        return "event cycles must be positive and non-decreasing"
    if any(e.get("kind", "T2") not in EVENT_KINDS for e in events):
        return f"event kinds must be one of {', '.join(EVENT_KINDS)}"
    if any(int(e["cell"]) < 0 for e in events) or any(
            not np.isfinite(np.asarray(e["point"], dtype=float)).all() for e in events):
        return "events need a non-negative cell and a finite point"
    return None


def read_node_history(path) -> tuple[np.ndarray, np.ndarray]:
    """Read the node history of a run without topology events (:func:`write_node_history`).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    cycles : (T,) int64 ndarray
    nodes : (T, V, 2) float64 ndarray
        Node positions after each cycle, in mosaic units.

    Raises
    ------
    InputFileError
        If the file is missing, not a crackvision node history, of a newer
        version, or corrupt (arrays missing or inconsistent), or if the run had
        T2 events (read it with :func:`read_run_history`).

    Examples
    --------
    >>> import os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "nodes.npz")
    >>> _ = write_node_history(p, [0, 1], np.zeros((2, 4, 2)))
    >>> cycles, nodes = read_node_history(p)
    >>> cycles.dtype.name, nodes.shape
    ('int64', (2, 4, 2))
    """
    cycles, parts, events = read_run_history(path)
    if events or len({x.shape for x in parts}) > 1:
        raise InputFileError(f"{path}: the run changed its topology ({len(events)} T2 event(s)); read it with "
                             "crackvision.io.read_run_history")
    nodes = np.stack(parts) if parts else np.zeros((0, 0, 2))
    return cycles, nodes


def read_run_history(path) -> tuple[np.ndarray, list, list]:
    """Read a run's node history and its topology events (:func:`write_node_history`).

    Returns
    -------
    cycles : (T,) int64 ndarray
    positions : list of T (V_t, 2) float64 ndarrays
        Node positions after each cycle, in the node order of that cycle's mosaic.
    events : list of dict
        The T2 events (``cycle``, ``cell``, ``point``, ``removed``), in order:
        the mosaic of cycle t is :func:`crackvision.topology.replay` of the
        events with ``cycle <= t`` on the run's initial mosaic.

    Raises
    ------
    InputFileError
        As :func:`read_node_history`, for a missing, foreign, newer or corrupt file.

    Examples
    --------
    >>> import os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "nodes.npz")
    >>> ev = [{"cycle": 1, "cell": 0, "point": [0.5, 0.5], "removed": 1}]
    >>> _ = write_node_history(p, [0, 1], [np.zeros((4, 2)), np.zeros((3, 2))], events=ev)
    >>> cycles, positions, events = read_run_history(p)
    >>> [x.shape for x in positions], events[0]["cell"]
    ([(4, 2), (3, 2)], 0)
    """
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"{path}: no such file")
    if not path.is_file():
        raise InputFileError(f"{path}: not a file")
    try:
        # open the file here: np.load leaks its own handle when a zip archive is corrupt
        with open(path, "rb") as fh:
            z = np.load(fh, allow_pickle=False)
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise InputFileError(f"{path}: not a crackvision node history (a bare .npy array, not an npz "
                                     "archive)")
            with z:
                if "format" not in z.files or str(z["format"]) != NODE_HISTORY_FORMAT:
                    raise InputFileError(f"{path}: not a crackvision node history (expected format "
                                         f"{NODE_HISTORY_FORMAT!r}); it is written by crackvision simulate as "
                                         "nodes.npz")
                if "version" not in z.files:
                    raise InputFileError(f"{path}: corrupt node history (no version)")
                version = int(z["version"])
                if not 1 <= version <= NODE_HISTORY_VERSION:
                    raise InputFileError(f"{path}: node history version {version} is not one this crackvision "
                                         f"reads (1 to {NODE_HISTORY_VERSION}); a newer crackvision wrote it: "
                                         "update crackvision")
                need = ("cycle", "nodes") if version == 1 else ("cycle", "nodes_flat", "node_offsets", "event_cycle",
                                                                "event_cell", "event_point", "event_removed")
                missing = [k for k in need if k not in z.files]
                if missing:
                    raise InputFileError(f"{path}: corrupt node history (no {', '.join(missing)} array)")
                arrays = {k: z[k] for k in need}
                if "event_kind" in z.files:
                    arrays["event_kind"] = z["event_kind"]
    except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile, EOFError) as exc:
        if isinstance(exc, InputFileError):
            raise
        if isinstance(exc, ValueError) and "pickle" in str(exc):
            raise InputFileError(f"{path}: corrupt node history (not an npz archive of plain arrays; crackvision "
                                 "never loads pickled data)") from None
        raise InputFileError(f"{path}: corrupt node history ({exc.__class__.__name__}: {exc})") from None
    cycles = arrays["cycle"]
    if "nodes" in arrays:
        nodes = arrays["nodes"]
        problem = _check_node_history(cycles, nodes)
        if problem:
            raise InputFileError(f"{path}: corrupt node history ({problem})")
        return cycles.astype(np.int64, copy=False), list(nodes.astype(np.float64, copy=False)), []
    flat, off = arrays["nodes_flat"], arrays["node_offsets"]
    ok = (flat.ndim == 2 and flat.shape[1:] == (2,) and flat.dtype.kind == "f" and off.ndim == 1
          and off.dtype.kind in "iu" and len(off) == len(cycles) + 1 and len(off) and off[0] == 0
          and off[-1] == len(flat) and (np.diff(off) >= 0).all())
    n_ev = len(arrays["event_cycle"])
    ok = ok and all(len(arrays[k]) == n_ev for k in ("event_cell", "event_point", "event_removed"))
    if not ok:
        raise InputFileError(f"{path}: corrupt node history (inconsistent arrays)")
    parts = [flat[off[i]:off[i + 1]].astype(np.float64) for i in range(len(cycles))]
    kinds = arrays.get("event_kind", np.zeros(n_ev, dtype=np.int64))
    if len(kinds) != n_ev or (n_ev and not (0 <= np.min(kinds) and np.max(kinds) < len(EVENT_KINDS))):
        raise InputFileError(f"{path}: corrupt node history (unknown topology event kinds)")
    events = [{"cycle": int(c), "cell": int(f), "point": [float(p[0]), float(p[1])], "removed": int(r),
               "kind": EVENT_KINDS[int(k)]}
              for c, f, p, r, k in zip(arrays["event_cycle"], arrays["event_cell"],
                                       np.asarray(arrays["event_point"]).reshape(-1, 2), arrays["event_removed"],
                                       kinds)]
    problem = _check_run_history(np.asarray(cycles), parts, events)
    if problem:
        raise InputFileError(f"{path}: corrupt node history ({problem})")
    return cycles.astype(np.int64, copy=False), parts, events
