"""Property-based fuzz of the mosaic constructors and loaders (issue 14).

Whatever the input, the package either refuses it with its own error (a CrackvisionError)
or accepts it; an accepted mosaic from ``from_polygons``, ``from_segments`` or a loader
passes ``validate()`` and gives finite metrics. ``Mosaic(...)`` checks the arrays; its
geometry is checked by ``validate()``, which then raises only MosaicError. Never a bare
shapely, numpy or TypeError, and no library warning (pytest turns warnings into errors).

Fixed seed (``derandomize=True``); the whole module runs in well under a minute.
"""

from __future__ import annotations

import json
import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from crackvision import synth
from crackvision.errors import CrackvisionError, MosaicError, NoInteriorCellsError
from crackvision.io import mosaic_to_dict, mosaic_to_geojson, read_mosaic
from crackvision.metrics import compute_metrics
from crackvision.mosaic import Mosaic

# CRACKVISION_FUZZ_EXAMPLES=2000 fuzzes longer (still with the fixed seed) when hunting bugs by hand
FUZZ = settings(derandomize=True, deadline=None, max_examples=int(os.environ.get("CRACKVISION_FUZZ_EXAMPLES", 150)),
                database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.function_scoped_fixture])

# coordinates: mostly small integers (coincident vertices, collinear sides, T's), some awkward floats
SPECIAL = st.sampled_from([0.0, -0.0, 0.5, 1e-12, 1e-300, 1e12, 1e13, 1e300, float("nan"), float("inf"), -float("inf")])
COORD = st.one_of(st.integers(-2, 6).map(float), st.floats(-5, 10, allow_nan=False, width=32), SPECIAL)
POINT = st.tuples(COORD, COORD)


def check_accepted(m: Mosaic) -> None:
    """An accepted mosaic is valid and its metrics are finite (or it has no interior cell, said so)."""
    assert isinstance(m, Mosaic)
    m.validate()
    assert np.isfinite(m.nodes).all() and (m.cell_areas > 0).all()
    assert math.isclose(float(m.cell_areas.sum()), m.domain.area, rel_tol=1e-6)
    try:
        r = compute_metrics(m, n_boot=20, hausdorff=m.n_cells <= 60)
    except NoInteriorCellsError:
        assert not m.interior.any()
        return
    assert r.cells == int(m.interior.sum()) and r.cells > 0
    for value in (r.v, r.D, r.lambda_, r.crack_length, r.E, r.epsilon):
        assert math.isfinite(value)
    assert math.isnan(r.n) or math.isfinite(r.n)


def attempt(build):
    """Run `build`; return the mosaic, or None if it was refused with the package's own error."""
    try:
        m = build()
    except CrackvisionError as exc:
        event(f"refused: {type(exc).__name__}")
        return None
    event("accepted")
    return m


# ---------------------------------------------------------------- inputs


@st.composite
def rectangle_tiling(draw):
    """A box cut into rectangles by guillotine cuts on a small integer grid: a valid tiling."""
    cells = [(0, 0, draw(st.integers(2, 8)), draw(st.integers(2, 8)))]
    for _ in range(draw(st.integers(0, 10))):
        k = draw(st.integers(0, len(cells) - 1))
        x0, y0, x1, y1 = cells[k]
        if draw(st.booleans()) and x1 - x0 >= 2:
            c = draw(st.integers(x0 + 1, x1 - 1))
            cells[k:k + 1] = [(x0, y0, c, y1), (c, y0, x1, y1)]
        elif y1 - y0 >= 2:
            c = draw(st.integers(y0 + 1, y1 - 1))
            cells[k:k + 1] = [(x0, y0, x1, c), (x0, c, x1, y1)]
    return [[[float(x0), float(y0)], [float(x1), float(y0)], [float(x1), float(y1)], [float(x0), float(y1)]]
            for x0, y0, x1, y1 in cells]


@st.composite
def mutated_polygons(draw):
    """A tiling, then a few of the mistakes people and tracers make."""
    polys = draw(rectangle_tiling())
    for _ in range(draw(st.integers(0, 3))):
        k = draw(st.integers(0, len(polys) - 1))
        ring = polys[k]
        what = draw(st.sampled_from(["move", "swap", "duplicate", "drop", "extra", "reverse", "special", "new"]))
        if what in ("move", "special") and not ring:
            continue
        if what == "move":
            ring[draw(st.integers(0, len(ring) - 1))] = list(draw(POINT))
        elif what == "swap" and len(ring) >= 2:
            i, j = draw(st.integers(0, len(ring) - 1)), draw(st.integers(0, len(ring) - 1))
            ring[i], ring[j] = ring[j], ring[i]
        elif what == "duplicate":
            polys.append([list(p) for p in ring])
        elif what == "drop" and len(polys) > 1:
            polys.pop(k)
        elif what == "extra":
            ring.insert(draw(st.integers(0, len(ring))), list(draw(POINT)))
        elif what == "reverse":
            ring.reverse()
        elif what == "special":
            ring[draw(st.integers(0, len(ring) - 1))][draw(st.integers(0, 1))] = draw(SPECIAL)
        elif what == "new":
            polys.append([list(p) for p in draw(st.lists(POINT, min_size=0, max_size=6))])
    return polys


DOMAIN = st.one_of(st.none(), st.tuples(st.integers(-1, 1), st.integers(-1, 1), st.integers(2, 9),
                                        st.integers(2, 9)).map(lambda t: tuple(map(float, t))))


# ---------------------------------------------------------------- constructors


@FUZZ
@given(polys=mutated_polygons(), domain=DOMAIN)
def test_from_polygons(polys, domain):
    m = attempt(lambda: Mosaic.from_polygons(polys, domain=domain))
    if m is not None:
        check_accepted(m)
        # every polygon is a cell; only slivers far below the mosaic's size may merge away
        slivers = sum(Polygon(r).area <= 1e-6 * m.domain.area for r in polys)
        assert len(polys) - slivers <= m.n_cells <= len(polys)


@FUZZ
@given(segments=st.lists(st.tuples(POINT, POINT), max_size=12),
       domain=st.tuples(st.integers(-2, 0), st.integers(-2, 0), st.integers(3, 8), st.integers(3, 8)))
def test_from_segments(segments, domain):
    m = attempt(lambda: Mosaic.from_segments([list(map(list, s)) for s in segments], domain=domain))
    if m is not None:
        check_accepted(m)


@st.composite
def raw_arrays(draw):
    """The arrays of a small lattice, mutated; or arrays of anything."""
    base = draw(st.sampled_from([synth.square_lattice(3, 3), synth.hexagon_lattice(3, 3), synth.brick_wall(3, 3)]))
    nodes = base.nodes.tolist()
    cn = base.cell_nodes.tolist()
    off = base.cell_offsets.tolist()
    domain = base.domain
    kw = {}
    for _ in range(draw(st.integers(0, 3))):
        what = draw(st.sampled_from(["move", "index", "offset", "swap", "domain", "units", "interior"]))
        if what == "move":
            nodes[draw(st.integers(0, len(nodes) - 1))] = list(draw(POINT))
        elif what == "index":
            cn[draw(st.integers(0, len(cn) - 1))] = draw(st.integers(-2, len(nodes) + 2))
        elif what == "offset":
            off[draw(st.integers(0, len(off) - 1))] = draw(st.integers(-1, len(cn) + 1))
        elif what == "swap":
            i, j = draw(st.integers(0, len(cn) - 1)), draw(st.integers(0, len(cn) - 1))
            cn[i], cn[j] = cn[j], cn[i]
        elif what == "domain":
            domain = draw(st.one_of(DOMAIN, st.just("abc"), st.just([[0, 0], [1, 1]])))
        elif what == "units":
            kw["units"] = draw(st.sampled_from([None, "", 3, "mm", b"px", "\n"]))
        elif what == "interior":
            kw["interior"] = draw(st.one_of(st.just("yes"), st.lists(st.sampled_from([0, 1, True, 0.5, "x"]),
                                                                    max_size=len(off))))
    if draw(st.integers(0, 4)) == 0:  # one array replaced by something that is not an array of numbers
        target = draw(st.sampled_from(["nodes", "cn", "off"]))
        junk = draw(st.sampled_from(["abc", None, 1.5, [[1, 2, 3]], [[None, 1]], [1j, 2], {"a": 1}, []]))
        nodes, cn, off = (junk, cn, off) if target == "nodes" else (nodes, junk, off) if target == "cn" else \
            (nodes, cn, junk)
    return nodes, cn, off, domain, kw


@FUZZ
@given(args=raw_arrays())
def test_mosaic_arrays(args):
    nodes, cn, off, domain, kw = args
    m = attempt(lambda: Mosaic(nodes, cn, off, domain=domain, **kw))
    if m is None:
        return
    try:
        m.validate()
    except MosaicError:
        return
    check_accepted(m)


# ---------------------------------------------------------------- loaders


def feature(ring, **props):
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "Polygon", "coordinates": [list(ring) + ([ring[0]] if ring else [])]}}


@FUZZ
@given(polys=mutated_polygons(), domain=DOMAIN, extra=st.sampled_from(["none", "point", "null", "line", "junk"]))
def test_read_hand_traced_geojson(tmp_path_factory, polys, domain, extra):
    feats = [feature(r) for r in polys]
    if domain is not None:
        x0, y0, x1, y1 = domain
        feats.append(feature([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], role="domain"))
    if extra == "point":
        feats.append({"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [1, 1]}})
    elif extra == "null":
        feats.append({"type": "Feature", "properties": {}, "geometry": None})
    elif extra == "line":
        feats.append({"type": "Feature", "properties": {"role": "cell"},
                      "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}})
    elif extra == "junk":
        feats.append(7)
    path = tmp_path_factory.mktemp("fuzz") / "cells.geojson"
    # json writes NaN/Infinity for special floats, as a careless writer would
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    m = attempt(lambda: read_mosaic(path))
    if m is not None:
        check_accepted(m)


@st.composite
def mutated_dict(draw):
    base = draw(st.sampled_from([synth.square_lattice(3, 3), synth.brick_wall(3, 2)]))
    d = json.loads(json.dumps(mosaic_to_dict(base)))
    for _ in range(draw(st.integers(0, 3))):
        key = draw(st.sampled_from(["nodes", "cell_nodes", "cell_offsets", "domain", "units", "version", "interior"]))
        what = draw(st.sampled_from(["delete", "junk", "tweak"]))
        if what == "delete":
            d.pop(key, None)
        elif what == "junk":
            d[key] = draw(st.sampled_from([None, "abc", 1e400, [], [[1]], {"exterior": "x"}, True, -1, 10**30]))
        elif key == "nodes" and isinstance(d.get("nodes"), list) and d["nodes"]:
            d["nodes"][draw(st.integers(0, len(d["nodes"]) - 1))] = list(draw(POINT))
        elif key in ("cell_nodes", "cell_offsets") and isinstance(d.get(key), list) and d[key]:
            d[key][draw(st.integers(0, len(d[key]) - 1))] = draw(st.integers(-3, 40))
        elif key == "interior":
            d["interior_explicit"] = True
            d["interior"] = draw(st.lists(st.sampled_from([True, False, 0, 1, "x"]), max_size=8))
    return d


@FUZZ
@given(d=mutated_dict(), as_geojson=st.booleans())
def test_read_crackvision_json(tmp_path_factory, d, as_geojson):
    folder = tmp_path_factory.mktemp("fuzz")
    if as_geojson:  # the same mistakes in crackvision's own GeoJSON: rebuilt exactly, or from its polygons
        m0 = attempt(lambda: read_mosaic(_write(folder / "m.json", d)))
        if m0 is None:
            return
        path = _write(folder / "m.geojson", mosaic_to_geojson(m0))
    else:
        path = _write(folder / "m.json", d)
    m = attempt(lambda: read_mosaic(path))
    if m is not None:
        check_accepted(m)


def _write(path, obj):
    path.write_text(json.dumps(obj))
    return path


@FUZZ
@given(d=mutated_dict(), dtype=st.sampled_from([None, "f4", "i8", "U3", "O", "c16"]),
       key=st.sampled_from(["nodes", "cell_nodes", "cell_offsets", "domain_exterior", "units", "format"]))
def test_read_npz(tmp_path_factory, d, dtype, key):
    arrays = {"format": "crackvision.mosaic", "version": 1, "units": d.get("units", "1"),
              "nodes": d.get("nodes"), "cell_nodes": d.get("cell_nodes"), "cell_offsets": d.get("cell_offsets"),
              "interior": d.get("interior", []), "interior_explicit": bool(d.get("interior_explicit")),
              "domain_exterior": (d.get("domain") or {}).get("exterior") if isinstance(d.get("domain"), dict)
              else d.get("domain"),
              "domain_holes": np.zeros((0, 2)), "domain_hole_sizes": np.zeros(0, np.int64)}
    out = {}
    for k, v in arrays.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the file is meant to be odd: 1e300 as float32 and the like
            try:
                a = np.asarray(v)
                if k == key and dtype is not None:
                    a = a.astype(dtype)
            except (TypeError, ValueError, OverflowError):
                a = np.asarray(v, dtype=object)
        out[k] = a
    path = tmp_path_factory.mktemp("fuzz") / "m.npz"
    with open(path, "wb") as f:
        np.savez(f, **out)
    m = attempt(lambda: read_mosaic(path))
    if m is not None:
        check_accepted(m)


@FUZZ
@given(data=st.binary(max_size=300), ext=st.sampled_from([".npz", ".json", ".geojson"]))
def test_read_random_bytes(tmp_path_factory, data, ext):
    path = tmp_path_factory.mktemp("fuzz") / f"m{ext}"
    path.write_bytes(data)
    m = attempt(lambda: read_mosaic(path))
    if m is not None:
        check_accepted(m)


def test_fuzz_finds_accepted_inputs_too():
    """The strategies are not all garbage: clean tilings are accepted and measured."""
    polys = [[[0, 0], [2, 0], [2, 1], [0, 1]], [[0, 1], [1, 1], [1, 2], [0, 2]], [[1, 1], [2, 1], [2, 2], [1, 2]]]
    check_accepted(Mosaic.from_polygons(polys))
    check_accepted(synth.brick_wall(4, 4))

