"""Measure a photo or a hand-traced GeoJSON: the library function behind ``crackvision measure``.

:func:`measure` takes a photo (path or array) or a GeoJSON FeatureCollection of
cell polygons, extracts (or reads) the :class:`~crackvision.mosaic.Mosaic` and
computes its metrics with :func:`crackvision.metrics.compute_metrics`, exactly as
for a simulated mosaic. :class:`MeasureResult` keeps the mosaic, the metrics and
what the image pipeline reported; :meth:`MeasureResult.to_dict` is the JSON that
the CLI prints, :func:`write_cells_csv` the one-row-per-cell table (also a pandas
DataFrame: :meth:`MeasureResult.cells_dataframe`) and :meth:`MeasureResult.geojson`
the GeoJSON layers.
"""

from __future__ import annotations

import csv
import io as _io
import os
from dataclasses import dataclass, field

import numpy as np

from .errors import InputFileError
from .mosaic import Mosaic
from .schema import CELL, SCHEMA_VERSION, check_version, column_name

__all__ = ["MeasureResult", "measure", "check_options", "write_cells_csv", "cells_csv_text", "read_cells_csv",
           "read_measure_json", "format_summary", "output_path", "is_mosaic_file", "MAX_N_BOOT"]

MOSAIC_SUFFIXES = (".geojson", ".json", ".npz")
TRACED_KEYS = ("lambda", "mean_area", "mean_perimeter", "cells")
PRIMARY_KEYS = ("cells", "n", "v", "D", "lambda", "p", "d_H_rel")
PHOTO_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
#: The most bootstrap resamples asked for: the 95 % interval's ends are then known to about 1e-3 of its
#: width, and memory grows with n_boot (8 bytes a resample per metric, more for the corner counts).
MAX_N_BOOT = 1_000_000


def is_mosaic_file(source) -> bool:
    """Whether `source` names a mosaic file (GeoJSON, JSON, npz) rather than a photo.

    Examples
    --------
    >>> is_mosaic_file("cells.geojson"), is_mosaic_file("photo.jpg")
    (True, False)
    """
    return isinstance(source, (str, os.PathLike)) and os.fspath(source).lower().endswith(MOSAIC_SUFFIXES)


@dataclass
class MeasureResult:
    """What :func:`measure` found for one source.

    Attributes
    ----------
    source : str
    kind : str
        ``"photo"`` or ``"mosaic"`` (GeoJSON / JSON / npz, no image step).
    mosaic : Mosaic
    metrics : crackvision.metrics.MosaicMetrics
    info : dict
        The image pipeline's report (empty for a mosaic file).
    params : dict
        The parameters used (preset, cracks, scale, roi, tau, ...).
    image : (H, W) float32 or None
        The grey photo (for overlays), when kept.
    network : crackvision.image.network.CrackNetwork or None
        For a photo, the traced crack of every edge of :attr:`mosaic` (path, width,
        evidence, generation).
    generations : dict
        For a photo: ``levels``, ``split_width`` (units of the mosaic), ``t_junctions``
        and ``primary``, the metrics of the first generation's network alone (when
        the photo has younger cracks).
    traced : dict or None
        With ``traced=True``: the cell areas, perimeters and λ of the polygons that
        follow the traced cracks instead of the chords.
    frame : {"image", "cartesian"}
        The frame of :attr:`mosaic`'s coordinates (:data:`crackvision.io.FRAMES`):
        ``"image"`` for a photo (x = column, y = row, down) and for a file that
        declares it, else ``"cartesian"`` (y up).
    """

    source: str
    kind: str
    mosaic: Mosaic
    metrics: object
    info: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    image: np.ndarray | None = None
    network: object = None
    generations: dict = field(default_factory=dict)
    traced: dict | None = None
    frame: str = "cartesian"

    def geojson(self, layer: str = "cells") -> dict:
        """One GeoJSON layer of the mosaic (:func:`crackvision.io.mosaic_to_geojson`), y up in the file.

        Parameters
        ----------
        layer : {"cells", "nodes", "edges"}
            The cells with their metrics (the mosaic is read back from this layer),
            the nodes with their junction types, or the edges (along the traced
            cracks, for a photo).

        Examples
        --------
        >>> from crackvision.synth import hexagon_lattice
        >>> fc = measure(hexagon_lattice(3, 3), n_boot=0).geojson("edges")
        >>> fc["crackvision"]["layer"], fc["features"][0]["geometry"]["type"]
        ('edges', 'LineString')
        """
        from .io import mosaic_to_geojson

        return mosaic_to_geojson(self.mosaic, layer=layer, frame=self.frame, tau=self.params.get("tau_deg"),
                                 network=self.network if layer == "edges" else None)

    def cells_dataframe(self):
        """The per-cell table (the rows of :func:`cells_csv_text`) as a pandas DataFrame, indexed by cell.

        Columns with a length carry its unit (``area_px2``, ``perimeter_mm``);
        ``interior`` is bool; ``centroid_y`` is in :attr:`frame` (the row, for a photo).

        Raises
        ------
        ParameterError
            If pandas is not installed (``pip install pandas``).

        Examples
        --------
        >>> from crackvision.synth import square_lattice
        >>> df = measure(square_lattice(3, 3, units="mm"), n_boot=0).cells_dataframe()
        >>> df.loc[df.interior, ["area_mm2", "perimeter_mm", "v_N"]].to_numpy().tolist()
        [[1.0, 4.0, 4.0]]
        """
        try:
            import pandas as pd
        except ImportError:
            from .errors import ParameterError

            raise ParameterError("cells_dataframe needs pandas: pip install pandas (or use cells_csv_text, "
                                 "which needs nothing more)") from None
        df = pd.DataFrame(_cell_columns(self, tau=self.params.get("tau_deg", 10.0)))
        return df.set_index("cell")

    def to_dict(self) -> dict:
        """A JSON-ready dict: the core metric keys first, then the image report and parameters."""
        d = self.metrics.to_dict()
        out = {"source": self.source, "kind": self.kind}
        out.update(d)
        params = dict(d.get("params", {}))
        params.update(self.params)
        out["params"] = params
        if self.kind == "photo":
            out["resolution"].update(px=self.info["resolution_px"],
                                     crack_widths=self.info["resolution_crack_widths"])
            out["preset"] = self.info["preset"]
            out["polarity"] = self.info["polarity"]
            out["crack_width"] = self.info["crack_width_px"]
            out["crack_width_units"] = self.info["crack_width_px"] * self.info["scale"]
            out["cell_size_px"] = self.info["cell_size_px"]
            out["image_size"] = self.info["image_size"]
            out["working_scale"] = self.info["working_scale"]
            out["near_limit_fraction"] = self.info["near_limit_fraction"]
            out["scene"] = self.info.get("scene", "cracks")
            off = self.info.get("off_lattice")   # a packing's cells set aside
            out["off_lattice_cells"] = None if off is None else int(np.sum(off))
            out["confidence"] = self.info.get("confidence")
            out["generations"] = self.generations
            if self.traced is not None:
                out["traced"] = {k: v for k, v in self.traced.items() if k in TRACED_KEYS}
            out["stages"] = self.info["stages"]
            out["seconds"] = self.info["seconds"]
        return out


#: The units of a mosaic that `scale` converts: pixels, or none stated. Any other unit is physical.
SCALABLE_UNITS = ("px", "1", "")


def _scaled(mosaic: Mosaic, scale, *, name: str) -> Mosaic:
    """`mosaic` with `scale` (units per pixel) applied; refused for a mosaic already in physical units."""
    from .errors import ParameterError
    from .image.pipeline import parse_scale

    factor, units = parse_scale(scale)
    if mosaic.units not in SCALABLE_UNITS:
        raise ParameterError(f"{name} is already in {mosaic.units}, and scale {scale} ({units} per pixel) would "
                             f"rescale it: a scale applies to pixels only; leave it out for this file")
    return mosaic.transformed(factor * np.eye(2), units=units)


def _number(name: str, value, what: str) -> float:
    from .errors import ParameterError

    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be {what}, got {value!r}") from None
    if not np.isfinite(x):
        raise ParameterError(f"{name} must be {what}, got {value!r}")
    return x


def _integer(name: str, value, low: int, high: float, what: str) -> int:
    from .errors import ParameterError

    if isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be {what}, got {value!r}")
    try:
        ok = float(value).is_integer() and low <= int(value) <= high
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ParameterError(f"{name} must be {what}, got {value!r}")
    return int(value)


def check_options(*, preset: str = "balanced", cracks: str = "auto", scale=None, tau: float = 10.0,
                  r_min: float | None = None, eps_p: float = 0.01, n_boot: int = 1000, max_pixels: int | None = None,
                  network="all", scene: str = "auto") -> None:
    """Check the options of :func:`measure` before any work, whatever the source.

    Every option is checked, also those that a mosaic file does not use (a preset
    misspelt is an error for a GeoJSON input too).

    Raises
    ------
    ParameterError
        Naming the first option out of its range, with the range.

    Examples
    --------
    >>> check_options(n_boot=10**12)
    Traceback (most recent call last):
    ...
    crackvision.errors.ParameterError: n_boot must be 0 (no intervals) or an integer from 2 to 1000000, got 1000000000000
    """
    from .errors import ParameterError
    from .image.pipeline import PRESETS, SCENES, parse_scale

    if preset not in PRESETS:
        raise ParameterError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    if cracks not in ("auto", "dark", "light"):
        raise ParameterError(f"cracks must be 'auto', 'dark' or 'light', got {cracks!r}")
    if scene not in SCENES:
        raise ParameterError(f"scene must be one of {', '.join(SCENES)}, got {scene!r}")
    numbered = (isinstance(network, str) and network.isdigit() and int(network) >= 1) or (
        isinstance(network, (int, np.integer)) and not isinstance(network, bool) and network >= 1)
    if not numbered and network not in ("all", "primary", None):
        raise ParameterError(f"network must be 'all', 'primary' or a generation number >= 1, got {network!r}")
    parse_scale(scale)
    if not 0 <= _number("tau", tau, "an angle in degrees in [0, 180)") < 180:
        raise ParameterError(f"tau must be an angle in degrees in [0, 180), got {tau!r}")
    if not 0 <= _number("eps_p", eps_p, "a relative tolerance in [0, 1)") < 1:
        raise ParameterError(f"eps_p must be a relative tolerance in [0, 1), got {eps_p!r}")
    if r_min is not None and _number("r_min", r_min, "a finite length >= 0 (mosaic units)") < 0:
        raise ParameterError(f"r_min must be a finite length >= 0 (mosaic units), got {r_min!r}")
    if _integer("n_boot", n_boot, 0, MAX_N_BOOT, f"0 (no intervals) or an integer from 2 to {MAX_N_BOOT}") == 1:
        raise ParameterError(f"n_boot must be 0 (no intervals) or an integer from 2 to {MAX_N_BOOT}, got 1")
    if max_pixels is not None:
        _integer("max_pixels", max_pixels, 64, float("inf"), "a number of pixels of at least 64 (8 x 8)")


def _params(preset, cracks, scale, roi, tau, n_boot) -> dict:
    return {"preset": preset, "cracks": cracks, "scale": None if scale is None else str(scale),
            "roi": None if roi is None or not isinstance(roi, (str, os.PathLike)) else os.fspath(roi),
            "tau_deg": float(tau), "n_boot": int(n_boot)}


def measure(source, *, preset: str = "balanced", cracks: str = "auto", scale=None, roi=None, tau: float = 10.0,
            r_min: float | None = None, eps_p: float = 0.01, delta: float | None = None, n_boot: int = 1000,
            rng=0, max_pixels: int | None = None, keep_image: bool = False, network="all", scene: str = "auto",
            traced: bool = False) -> MeasureResult:
    """Extract (or read) the mosaic of `source` and compute its metrics.

    Parameters
    ----------
    source : str, os.PathLike, array_like, dict or Mosaic
        A photo (PNG, JPEG, TIFF, BMP, or an image array); a GeoJSON
        FeatureCollection of cell polygons (file or dict) — a feature whose
        property ``role`` is ``"domain"`` gives the domain, else the outline of
        the union of the cells; a crackvision ``.json`` / ``.npz`` mosaic; or a Mosaic.
    preset : {"fast", "balanced", "accurate"}
        Image pipeline preset (photos only).
    cracks : {"auto", "dark", "light"}
        Crack polarity (photos only).
    scale : float or str, optional
        Units per pixel, e.g. ``"0.05mm"``; multiplies photo coordinates and the
        coordinates of a mosaic in pixels (units ``"px"``, or ``"1"`` / ``""``: none
        stated). A mosaic already in physical units is a ParameterError naming both.
    roi : optional
        Region of interest for a photo (mask image, GeoJSON polygon, array).
    r_min : float, optional
        Resolution in the mosaic's units: the ends of shorter edges are merged
        before any metric (:func:`crackvision.resolution.at_resolution`). Default:
        for a photo, the length below which its pipeline cannot separate two
        junctions (``info["r_min"]``, about one crack width); for a mosaic file, 0.
    tau, eps_p, delta, n_boot, rng
        Passed to :func:`crackvision.metrics.compute_metrics`.
    max_pixels : int, optional
        Pixel limit for photos (default :data:`crackvision.image.MAX_PIXELS`).
    keep_image : bool
        Keep the grey photo in the result (for :func:`crackvision.overlay.write_overlay`).
    network : {"all", "primary"} or int
        Photos: the crack generations that bound the cells
        (:func:`~crackvision.image.pipeline.extract_mosaic`).
    scene : {"auto", "cracks", "packing"}
        Photos: read as a crack network or as a packing of walled cells.
    traced : bool
        Photos: also measure the polygons that follow the traced cracks (λ, area,
        perimeter; :attr:`MeasureResult.traced`). The core metrics use the chord
        polygons, as the paper does.

    Returns
    -------
    MeasureResult

    Raises
    ------
    CrackvisionError
        Bad input (missing, corrupt, uniform, no closed cell, too large) or parameters.

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> from crackvision.render import render_mosaic
    >>> img, truth = render_mosaic(hexagon_lattice(domain=(0, 0, 200, 180), side=18.0), crack_width=3)
    >>> r = measure(img, n_boot=0)
    >>> r.to_dict()["n"], r.to_dict()["v"], r.to_dict()["polarity"]
    (3.0, 6.0, 'dark')
    """
    from .image import MAX_PIXELS, extract_mosaic
    from .image.load import load_image
    from .metrics import compute_metrics

    check_options(preset=preset, cracks=cracks, scale=scale, tau=tau, r_min=r_min, eps_p=eps_p, n_boot=n_boot,
                  max_pixels=max_pixels, network=network, scene=scene)
    params = _params(preset, cracks, scale, roi, tau, n_boot)
    image = None
    if isinstance(source, Mosaic) or isinstance(source, dict) or is_mosaic_file(source):
        from .errors import ParameterError
        from .io import mosaic_from_geojson, read_mosaic

        if roi is not None:
            raise ParameterError(f"{os.fspath(source) if is_mosaic_file(source) else 'a mosaic'}: a region of "
                                 "interest (roi) applies to photos; a mosaic is measured with all its cells "
                                 "(leave the cells outside the region out of the file)")

        if isinstance(source, Mosaic):
            (mosaic, frame), name = (source, "cartesian"), "<mosaic>"
        elif isinstance(source, dict):
            (mosaic, frame), name = mosaic_from_geojson(source, with_frame=True), "<geojson>"
        else:
            (mosaic, frame), name = read_mosaic(source, with_frame=True), os.fspath(source)
        if scale is not None:
            mosaic = _scaled(mosaic, scale, name=name)
        kind, info = "mosaic", {}
    else:
        limit = MAX_PIXELS if max_pixels is None else int(max_pixels)
        options = dict(preset=preset, cracks=cracks, scale=scale, roi=roi, max_pixels=limit, network=network,
                       scene=scene)
        if keep_image:
            loaded = load_image(source, max_pixels=limit)
            image = loaded.grey
            mosaic, info = extract_mosaic(loaded, **options)
        else:
            mosaic, info = extract_mosaic(source, **options)
        name = info["source"] if isinstance(source, (str, os.PathLike)) else "<array>"
        kind, frame = "photo", "image"
    if r_min is None:
        r_min = info.get("r_min", 0.0)
    metrics = compute_metrics(mosaic, tau=tau, r_min=r_min, eps_p=eps_p, delta=delta, n_boot=n_boot, rng=rng,
                              node_sigma=info.get("node_sigma", 0.0))
    measured = metrics.resolution.mosaic
    net, generations, traced_cells_ = None, {}, None
    if kind == "photo":
        from .image.network import network_for, traced_cells

        net = network_for(measured, info["crack_network"], metrics.resolution.input_cells)
        report = info.get("generations", {})
        generations = {k: report.get(k) for k in ("levels", "split_width", "t_junctions")}
        primary = report.get("level_mosaics", {}).get(1)
        if primary is not None:
            pm = compute_metrics(primary, tau=tau, r_min=r_min, eps_p=eps_p, delta=delta, n_boot=0, rng=rng).to_dict()
            generations["primary"] = {k: pm.get(k) for k in PRIMARY_KEYS}
        if traced:
            areas, perims = traced_cells(measured, net)
            inner = measured.interior
            lam = 4.0 * np.pi * areas[inner] / np.maximum(perims[inner], 1e-300) ** 2
            traced_cells_ = {"lambda": float(lam.mean()) if lam.size else None,
                             "mean_area": float(areas[inner].mean()) if lam.size else None,
                             "mean_perimeter": float(perims[inner].mean()) if lam.size else None,
                             "cells": int(inner.sum()), "areas": areas, "perimeters": perims}
    params.update(network=network, scene=scene, traced=bool(traced))
    return MeasureResult(name, kind, measured, metrics, info, params, image, net, generations, traced_cells_, frame)


#: The columns of the per-cell table (:data:`crackvision.schema.CELL`), before their units are added.
CSV_COLUMNS = tuple(CELL)


def _cell_columns(result: MeasureResult, *, tau: float) -> dict:
    """The per-cell table of one result, its columns named with their units (:func:`crackvision.schema.column_name`)."""
    from .metrics import cell_table

    t = cell_table(result.mosaic, tau=tau)
    return {column_name(c, result.mosaic.units): np.asarray(t[c]) for c in CSV_COLUMNS}


def _csv_value(x):
    if isinstance(x, (bool, np.bool_)):
        return "true" if x else "false"
    if isinstance(x, (float, np.floating)):
        return repr(float(x))
    return int(x) if isinstance(x, np.integer) else x


def cells_csv_text(results: list[MeasureResult], *, tau: float = 10.0) -> str:
    """One row per cell of every result, with a ``source`` column, as CSV text.

    Columns with a length are named with their unit and power (``area_px2``,
    ``perimeter_px``, ``centroid_x_px``, ``epsilon_px4``; ``_mm`` after ``--scale
    0.05mm``; no suffix for a unitless mosaic); ``interior`` is ``true`` or
    ``false``; ``centroid_y`` is in the mosaic's frame (the row, for a photo); the
    last columns are ``units`` (the length unit) and ``schema_version``. The
    lengths and areas of one table are in one unit: results in different units are
    a ParameterError naming two of them (:func:`read_cells_csv` reads it back).

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> r = measure(square_lattice(3, 3, units="px"), n_boot=0)
    >>> lines = cells_csv_text([r]).splitlines()
    >>> lines[0].split(",")[:5]
    ['source', 'cell', 'interior', 'area_px2', 'perimeter_px']
    >>> lines[5].split(",")[:4]
    ['<mosaic>', '4', 'true', '1.0']
    """
    from .errors import ParameterError

    for r in results[1:]:
        if r.mosaic.units != results[0].mosaic.units:
            raise ParameterError(f"{results[0].source} is in {results[0].mosaic.units} but {r.source} in "
                                 f"{r.mosaic.units}: one cell table cannot mix units; give --scale so that both are "
                                 "in the same units, or write the tables separately")
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for k, r in enumerate(results):
        cols = _cell_columns(r, tau=tau)
        if k == 0:
            w.writerow(["source", *cols, "units", "schema_version"])
        for row in zip(*cols.values()):
            w.writerow([r.source] + [_csv_value(x) for x in row] + [r.mosaic.units, SCHEMA_VERSION])
    if not results:
        w.writerow(("source",) + CSV_COLUMNS + ("units", "schema_version"))
    return buf.getvalue()


def _cell_value(key: str, text: str):
    f = CELL[key]
    if f.dimension == "flag":
        return text == "true"
    if text == "":
        return float("nan")
    return int(text) if f.integer else float(text)


def read_cells_csv(path) -> tuple[dict, str]:
    """Read a per-cell CSV written by :func:`write_cells_csv`: its columns by key, and their length unit.

    Returns
    -------
    columns : dict of str to (R,) ndarray
        ``source`` and one entry per key of :data:`crackvision.schema.CELL` (``area``, not ``area_px2``).
    units : str

    Raises
    ------
    InputFileError
        Not such a table, another schema version, or a column missing.

    Examples
    --------
    >>> import os, tempfile
    >>> from crackvision.synth import square_lattice
    >>> p = write_cells_csv([measure(square_lattice(3, 3, units="mm"), n_boot=0)],
    ...                     os.path.join(tempfile.mkdtemp(), "cells.csv"))
    >>> cols, units = read_cells_csv(p)
    >>> units, cols["area"][cols["interior"]].tolist(), int(cols["v_N"][4])
    ('mm', [1.0], 4)
    """
    import csv as _csv

    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(_csv.reader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: cannot be read ({type(exc).__name__})") from None
    header = rows[0] if rows else []
    if "source" not in header or "cell" not in header:
        raise InputFileError(f"{path}: not a per-cell table of crackvision measure --csv")
    body = [r for r in rows[1:] if len(r) == len(header)]
    if len(body) != len(rows) - 1:
        raise InputFileError(f"{path}: rows of unequal length; the table was edited or is corrupt")
    at = {h: i for i, h in enumerate(header)}
    check_version(path, body[0][at["schema_version"]] if body and "schema_version" in at else None,
                  rewrite="write it again with crackvision measure --csv")
    units = body[0][at["units"]] if body else "1"
    missing = [column_name(k, units) for k in CELL if column_name(k, units) not in at]
    if missing:
        raise InputFileError(f"{path}: missing column(s) {', '.join(missing)}; write it again with crackvision "
                             "measure --csv")
    out = {"source": np.array([r[at["source"]] for r in body])}
    try:
        for k in CELL:
            out[k] = np.array([_cell_value(k, r[at[column_name(k, units)]]) for r in body])
    except ValueError:
        raise InputFileError(f"{path}: a value is not a number; the table was edited or is corrupt") from None
    return out, units


def read_measure_json(path) -> list[dict]:
    """Read the JSON of ``crackvision measure --json`` (one object, or a list of them), checking its schema version.

    Raises
    ------
    InputFileError
        Not JSON, not measure output, or another schema version.

    Examples
    --------
    >>> import json, os, tempfile
    >>> from crackvision.synth import hexagon_lattice
    >>> p = os.path.join(tempfile.mkdtemp(), "m.json")
    >>> from pathlib import Path
    >>> _ = Path(p).write_text(json.dumps(measure(hexagon_lattice(4, 4), n_boot=0).to_dict()))
    >>> [d["v"] for d in read_measure_json(p)]
    [6.0]
    """
    import json
    from pathlib import Path

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(f"{path}: cannot be read as JSON ({type(exc).__name__})") from None
    items = data if isinstance(data, list) else [data]
    if not items or not all(isinstance(d, dict) and "n" in d for d in items):
        raise InputFileError(f"{path}: not the JSON of crackvision measure --json")
    for d in items:
        check_version(path, d.get("schema_version"), rewrite="measure the photo again with crackvision measure "
                                                             "--json")
    return items


def write_cells_csv(results: list[MeasureResult], path, *, tau: float = 10.0):
    """Write :func:`cells_csv_text` atomically to `path`."""
    from .io import atomic_write

    text = cells_csv_text(results, tau=tau)
    with atomic_write(path) as fh:
        fh.write(text)
    return path


def output_path(template, source: str, several: bool) -> str:
    """The output file for one source: `template` itself, or with the source's stem appended when several.

    Examples
    --------
    >>> output_path("out.png", "a/photo.jpg", False), output_path("out.png", "a/photo.jpg", True)
    ('out.png', 'out-photo.png')
    """
    template = os.fspath(template)
    if not several:
        return template
    root, ext = os.path.splitext(template)
    stem = os.path.splitext(os.path.basename(source))[0] or "image"
    return f"{root}-{stem}{ext}"


def _localisation_row(d: dict, key: str, kind: str) -> str | None:
    """The summary row under D or λ: their error-free ends from the nodes' localisation error, or (a photo's D)
    why that error is not told; None for the other metrics and for exact nodes."""
    if key == "D" and d.get("D_upper") is not None and d.get("node_sigma"):
        return (f"  {'D_upper':<10} {d['D_upper']:>10.4g}   the error-free D lies between D and this: "
                f"the nodes' localisation error is {d['node_sigma']:.3g} {d['units']} per axis")
    if key == "D" and kind == "photo" and d.get("D_upper") is None:
        return (f"  {'D_upper':<10} {'n/a':>10}   the nodes' localisation error is not told "
                + ("(the fast preset does not refine them)" if d.get("preset") == "fast" else
                   "(too few nodes placed by three crack lines)") + ": node errors lower D by an unknown amount")
    if key == "lambda" and d.get("lambda_upper") is not None and d.get("node_sigma"):
        return (f"  {'lambda_up':<10} {d['lambda_upper']:>10.4g}   lambda less the expected shift from the "
                "nodes' error: where the error-free lambda is expected")
    return None


def format_summary(result: MeasureResult) -> str:
    """A readable table of one result's core metrics and confidence intervals.

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> print(format_summary(measure(hexagon_lattice(6, 6), n_boot=0)).splitlines()[0])
    <mosaic>  (mosaic file; units 1)
    """
    d = result.to_dict()
    if result.kind == "photo":
        w, h = d["image_size"]
        head = (f"{result.source}  ({w}x{h} px, preset {d['preset']}, {d['polarity']} cracks "
                f"{d['crack_width']:.1f} px wide, cells ~{d['cell_size_px']:.0f} px)")
    else:
        head = f"{result.source}  (mosaic file; units {d['units']})"
    rows = [head, f"  {'metric':<10} {'value':>10}   95% CI"]
    names = [("n", "n"), ("v", "v"), ("D", "D"), ("lambda", "lambda"), ("p", "p"), ("d_H", "d_H"),
             ("d_H_rel", "d_H_rel"), ("d_M", "d_M"), ("d_M_rel", "d_M_rel")]
    for key, label in names:
        val = d.get(key)
        ci = d.get("ci", {}).get(key)
        sval = "n/a" if val is None else f"{val:.4g}"
        sci = f"[{ci[0]:.4g}, {ci[1]:.4g}]" if ci and ci[0] is not None else ""
        rows.append(f"  {label:<10} {sval:>10}   {sci}".rstrip())
        row = _localisation_row(d, key, result.kind)
        if row:
            rows.append(row)
    j = d.get("junctions", {})
    rows.append(f"  {'cells':<10} {d['cells']:>10}   interior of {d['total_cells']}")
    res = d["resolution"]
    if res["r_min"] > 0:
        where = f" ({res['px']:.3g} px = {res['crack_widths']:.2f} crack widths)" if "px" in res else ""
        rows.append(f"  {'r_min':<10} {res['r_min']:>10.4g}   resolution{where}: edges shorter than this "
                    f"merged ({res['merged_nodes']} nodes)")
    rows.append(f"  {'nodes':<10} {d['interior_nodes']:>10}   interior: T {j.get('T', 0)}, Y {j.get('Y', 0)}, "
                f"X {j.get('X', 0)}")
    gen = d.get("generations") or {}
    if gen.get("levels", 1) and gen.get("levels", 1) > 1:
        prim = gen.get("primary") or {}
        rows.append(f"  {'network':<10} {gen['levels']:>10}   crack generations (cracks thinner than "
                    f"{gen['split_width']:.3g} {d['units']} that end on older ones are younger)"
                    + (f"; primary alone: {prim['cells']} cells, n {prim['n']:.3f}, v {prim['v']:.3f}, "
                       f"lambda {prim['lambda']:.3f}" if prim.get("n") is not None else ""))
    if d.get("traced"):
        t = d["traced"]
        rows.append(f"  {'traced':<10} {t['lambda']:>10.4g}   lambda of the polygons along the traced cracks "
                    f"(mean area {t['mean_area']:.4g}, perimeter {t['mean_perimeter']:.4g})")
    if d.get("off_lattice_cells"):
        rows.append(f"  {'lattice':<10} {d['off_lattice_cells']:>10}   cells off the packing's lattice, not measured: "
                    "no walls seen, texture, or objects on it (stages.lattice)")
    near = d.get("near_limit_fraction")
    if near:
        from .image.pipeline import NEAR_LIMIT_WIDTHS

        rows.append(f"  {'narrow':<10} {100 * near:>9.0f}%   of the interior cells are less than "
                    f"{NEAR_LIMIT_WIDTHS:g} crack widths across; cells under ~2.5 are not resolved (docs/image.md)")
    conf = d.get("confidence")
    if conf:
        rows.append(f"  {'confidence':<10} {conf['confidence']:>10.2f}   "
                    + ("the weakest of " + ", ".join(f"{k} {v:.2f}" for k, v in conf["scores"].items()
                                                     if v is not None)))
        if not conf["reliable"]:
            rows.append("  NOT RELIABLE: this photo is not understood well enough for these numbers to be "
                        "trusted: " + "; ".join(conf["reasons"]) + ".")
    return "\n".join(rows)
