"""Bad input through the Python API and the mosaic loaders (issue 14, items 2, 5 and 10).

One validation layer for mosaics from any source: simple, non-duplicate, non-overlapping
cells, a domain that holds them, finite coordinates of sane magnitude, known units. Anything
else is refused with the package's own error, saying what is wrong and where; nothing is
dropped silently, and a mosaic the constructors or loaders accept passes ``validate()``.
"""

from __future__ import annotations

import io as _io
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import box

from crackvision import synth
from crackvision.errors import CrackvisionError, InputFileError, MosaicError, ParameterError
from crackvision.io import mosaic_to_dict, read_mosaic, write_mosaic
from crackvision.metrics import bootstrap_ci, compute_metrics
from crackvision.mosaic import Mosaic


# ---------------------------------------------------------------- fixtures known by hand


def brick_rings(nx=6, ny=6, w=2.0, h=1.0):
    """Running-bond bricks drawn by hand: even rows nx bricks, odd rows nx - 1 bricks between two halves."""
    rings = []
    for j in range(ny):
        y0, y1 = h * j, h * (j + 1)
        xs = [w * i for i in range(nx + 1)] if j % 2 == 0 else [0.0] + [w * (i + 0.5) for i in range(nx)] + [w * nx]
        for a, b in zip(xs[:-1], xs[1:]):
            rings.append([[a, y0], [b, y0], [b, y1], [a, y1]])
    return rings


# 6 x 6 bricks: rows 1-4 are clear of the top and bottom; in the odd rows (1, 3) the 5 whole
# bricks are clear of the sides (the halves touch them), in the even rows (2, 4) the 4 middle
# bricks of 6. Interior cells: 5 + 4 + 5 + 4 = 18; cells: 3 * 6 + 3 * 7 = 39.
BRICK_CELLS, BRICK_INTERIOR = 39, 18


def feature(ring, **props):
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "Polygon", "coordinates": [list(ring) + [ring[0]]]}}


def write_fc(path, features):
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


def first_interior_brick(rings):
    """Index of a brick of row 2 clear of the sides: x from 2 to 4, y from 2 to 3."""
    return rings.index([[2.0, 2.0], [4.0, 2.0], [4.0, 3.0], [2.0, 3.0]])


def test_brick_file_keeps_every_cell(tmp_path):
    m = read_mosaic(write_fc(tmp_path / "bricks.geojson", [feature(r) for r in brick_rings()]))
    assert (m.n_cells, int(m.interior.sum())) == (BRICK_CELLS, BRICK_INTERIOR)
    assert math.isclose(float(m.cell_areas.sum()), 12.0 * 6.0)


# ---------------------------------------------------------------- 2. malformed GeoJSON


def test_bowtie_cell_is_refused_naming_feature_and_point(tmp_path):
    rings = brick_rings()
    k = first_interior_brick(rings)
    a, b, c, d = rings[k]
    rings[k] = [a, c, b, d]  # (2,2) (4,3) (4,2) (2,3): the sides cross at (3, 2.5)
    with pytest.raises(MosaicError) as err:
        read_mosaic(write_fc(tmp_path / "bowtie.geojson", [feature(r) for r in rings]))
    msg = str(err.value)
    assert f"feature {k} " in msg and "(3, 2.5)" in msg and "simple" in msg


def test_duplicate_cell_is_refused_naming_both_features(tmp_path):
    rings = brick_rings()
    k = first_interior_brick(rings)
    with pytest.raises(MosaicError) as err:
        read_mosaic(write_fc(tmp_path / "dup.geojson", [feature(r) for r in rings] + [feature(rings[k])]))
    msg = str(err.value)
    assert f"feature {k} " in msg and f"feature {len(rings)} " in msg and "same cell" in msg


def test_duplicate_cell_is_refused_with_an_explicit_domain(tmp_path):
    rings = brick_rings()
    k = first_interior_brick(rings)
    dom = feature([[0, 0], [12, 0], [12, 6], [0, 6]], role="domain")
    with pytest.raises(MosaicError, match="same cell"):
        read_mosaic(write_fc(tmp_path / "dup.geojson", [feature(r) for r in rings] + [feature(rings[k]), dom]))


def test_domain_that_does_not_hold_the_cells_is_refused(tmp_path):
    # the domain covers the lower half only: bricks of the upper rows lie outside it
    dom = feature([[0, 0], [12, 0], [12, 3], [0, 3]], role="domain")
    with pytest.raises(MosaicError) as err:
        read_mosaic(write_fc(tmp_path / "dom.geojson", [feature(r) for r in brick_rings()] + [dom]))
    msg = str(err.value)
    assert "not inside the domain" in msg and "feature" in msg


def test_domain_larger_than_the_cells_is_refused(tmp_path):
    # every cell would touch no boundary and count as interior: refused instead
    dom = feature([[-5, -5], [50, -5], [50, 50], [-5, 50]], role="domain")
    with pytest.raises(MosaicError, match="do not fill the domain"):
        read_mosaic(write_fc(tmp_path / "dom.geojson", [feature(r) for r in brick_rings()] + [dom]))


def test_domain_equal_to_the_cells_is_accepted(tmp_path):
    dom = feature([[0, 0], [12, 0], [12, 6], [0, 6]], role="domain")
    m = read_mosaic(write_fc(tmp_path / "dom.geojson", [feature(r) for r in brick_rings()] + [dom]))
    assert (m.n_cells, int(m.interior.sum())) == (BRICK_CELLS, BRICK_INTERIOR)


def test_cell_feature_that_is_not_a_polygon_is_refused(tmp_path):
    feats = [feature(r) for r in brick_rings()]
    feats.append({"type": "Feature", "properties": {}, "geometry": {"type": "LineString",
                                                                     "coordinates": [[0, 0], [1, 1]]}})
    with pytest.raises(InputFileError, match=f"feature {len(feats) - 1} .*LineString"):
        read_mosaic(write_fc(tmp_path / "line.geojson", feats))


def test_edited_crackvision_geojson_is_validated(tmp_path):
    # a file written by crackvision, one node then dragged across a neighbour (as in QGIS)
    path = write_mosaic(synth.square_lattice(3, 3), tmp_path / "sq.geojson")
    fc = json.loads(path.read_text())
    cell = next(f for f in fc["features"] if f["properties"]["cell"] == 4)
    ring = cell["geometry"]["coordinates"][0]
    ring[0] = ring[-1] = [ring[0][0] + 1.5, ring[0][1] + 1.5]
    path.write_text(json.dumps(fc))
    with pytest.raises(MosaicError):
        read_mosaic(path)


# ---------------------------------------------------------------- 5. constructors and validate()


def test_ring_through_a_node_twice_is_refused():
    with pytest.raises(MosaicError, match="polygon 0 .*simple"):
        Mosaic.from_polygons([[(0, 0), (0, 1), (1, 0), (0, 2)]])


def test_geos_failure_becomes_a_mosaic_error():
    # shapely raised GEOSException (TopologyException) here
    with pytest.raises(MosaicError, match="polygon 1 .*simple"):
        Mosaic.from_polygons([[(0, 0), (0, 1), (1, 0)], [(0, 2), (0, 3), (0, 0), (1, 0)]])


def test_segments_that_pinch_a_cell_are_refused():
    # a triangle hung on the domain's corner: the cell around it would touch itself at (0, 0)
    with pytest.raises(MosaicError, match=r"\(0, 0\)"):
        Mosaic.from_segments([[(0, 0), (1, 1)], [(0, 0), (2, 1)], [(1, 1), (2, 1)]], domain=(0, 0, 20, 20))


@pytest.mark.parametrize("segments", [
    [[(5, 5), (5, 5)]],
    [[(0, 10), (20, 10)], [(5, 5), (5, 5)]],
])
def test_zero_length_segments_are_refused(segments):
    k = next(i for i, (a, b) in enumerate(segments) if a == b)
    with pytest.raises(MosaicError, match=f"segment {k}, from \\(5, 5\\) to \\(5, 5\\)"):
        Mosaic.from_segments(segments, domain=(0, 0, 20, 20))


def test_zero_area_polygon_is_refused_not_dropped():
    rings = [[(0, 0), (1, 0), (1, 1), (0, 1)], [(1, 0), (2, 0), (3, 0)]]
    with pytest.raises(MosaicError, match="polygon 1"):
        Mosaic.from_polygons(rings)


def test_messages_number_polygons_as_given_when_empty_ones_are_skipped():
    # an empty polygon (clipping leaves them) holds no cell; the bow-tie after it is still polygon 2
    from shapely.geometry import Polygon
    bowtie = [(1, 0), (2, 1), (2, 0), (1, 1)]
    with pytest.raises(MosaicError, match="polygon 2 is not a simple polygon"):
        Mosaic.from_polygons([box(0, 0, 1, 1), Polygon(), bowtie])


def test_constructors_accept_only_what_validate_accepts():
    # a brick wall (T-junctions inserted), a segment network with an X and a T
    m = Mosaic.from_polygons(brick_rings())
    assert m.validate().n_cells == BRICK_CELLS
    s = Mosaic.from_segments([[(0, 5), (10, 5)], [(5, 0), (5, 10)], [(5, 2), (10, 2)]], domain=(0, 0, 10, 10))
    assert sorted(s.validate().cell_areas.tolist()) == [10.0, 15.0, 25.0, 25.0, 25.0]


@pytest.mark.parametrize("coords", [[(0, 0), (1e300, 0), (0, 1e300)], [(0, 0), (1e13, 0), (0, 1)]])
def test_coordinates_beyond_sane_magnitude_are_refused(coords):
    with pytest.raises(MosaicError, match="magnitude"):
        Mosaic.from_polygons([coords])


def test_crackvision_json_with_overlapping_cells_is_refused(tmp_path):
    d = mosaic_to_dict(synth.square_lattice(3, 3))
    d["nodes"][5] = [d["nodes"][5][0] + 1.7, d["nodes"][5][1] + 1.7]  # folds its cells over their neighbours
    path = tmp_path / "m.json"
    path.write_text(json.dumps(d))
    with pytest.raises(MosaicError, match="invalid|valid mosaic"):
        read_mosaic(path)


def test_crackvision_json_with_units_not_a_string_is_refused(tmp_path):
    d = mosaic_to_dict(synth.square_lattice(3, 3))
    d["units"] = 5
    path = tmp_path / "m.json"
    path.write_text(json.dumps(d))
    with pytest.raises(InputFileError, match="units"):
        read_mosaic(path)


def test_deeply_nested_json_is_an_input_file_error(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(InputFileError, match="deep"):
        read_mosaic(path)


def test_huge_node_id_is_refused_without_allocating(tmp_path):
    # the node features of a format-1 file (tests/data), and the node ids of a cell ring (format 2)
    fc = json.loads((Path(__file__).parent / "data" / "format1_brick_wall.geojson").read_text())
    node = next(f for f in fc["features"] if f["properties"]["role"] == "node")
    node["properties"]["id"] = 10**12
    path = tmp_path / "old.geojson"
    path.write_text(json.dumps(fc))
    with pytest.raises(InputFileError, match="node ids"):
        read_mosaic(path)
    path = write_mosaic(synth.square_lattice(2, 2), tmp_path / "sq.geojson")
    fc = json.loads(path.read_text())
    fc["features"][0]["properties"]["nodes"][0] = 10**12
    path.write_text(json.dumps(fc))
    assert read_mosaic(path).n_cells == 4  # not the ids written: rebuilt from the polygons, as an edited file


def test_npz_declaring_a_huge_array_is_refused(tmp_path):
    path = write_mosaic(synth.square_lattice(2, 2), tmp_path / "sq.npz")
    header = _io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 2)})
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    members["nodes.npy"] = header.getvalue() + b"\0" * 64
    with zipfile.ZipFile(path, "w") as zf:
        for n, data in members.items():
            zf.writestr(n, data)
    with pytest.raises(InputFileError, match="declares"):
        read_mosaic(path)


# ---------------------------------------------------------------- 10. the Python API at the door


SQUARE = dict(nodes=[[0, 0], [1, 0], [1, 1], [0, 1]], cell_nodes=[0, 1, 2, 3], cell_offsets=[0, 4],
              domain=(0, 0, 1, 1))


def square(**changes):
    kw = {**SQUARE, **changes}
    return Mosaic(kw.pop("nodes"), kw.pop("cell_nodes"), kw.pop("cell_offsets"), **kw)


@pytest.mark.parametrize("changes, error, words", [
    (dict(nodes="abc"), MosaicError, "nodes"),
    (dict(nodes=[["a", "b"], [1, 0], [1, 1], [0, 1]]), MosaicError, "nodes"),
    (dict(nodes=[[0, 0], [1, 0], [1, 1], [0, 1j]]), MosaicError, "nodes"),
    (dict(domain="abc"), MosaicError, "domain"),
    (dict(units=None), ParameterError, "units"),
    (dict(units=3), ParameterError, "units"),
    (dict(units=""), ParameterError, "units"),
    (dict(interior="yes"), ParameterError, "interior"),
    (dict(interior=[0.5]), ParameterError, "interior"),
    (dict(interior=["no"]), ParameterError, "interior"),
])
def test_mosaic_refuses_wrong_types(changes, error, words):
    with pytest.raises(error, match=words):
        square(**changes)


def test_mosaic_accepts_the_documented_types():
    m = square(interior=[True], units="mm")
    assert m.interior.tolist() == [True] and m.units == "mm"
    assert square(interior=np.array([1])).interior.tolist() == [True]


@pytest.mark.parametrize("arg", [None, "cells.geojson", 3, [[0, 0], [1, 0], [0, 1]]])
def test_compute_metrics_needs_a_mosaic(arg):
    with pytest.raises(ParameterError, match="needs a Mosaic"):
        compute_metrics(arg)


@pytest.mark.parametrize("options", [
    dict(n_boot="10"), dict(n_boot=10.0), dict(n_boot=10**12), dict(tau="10"), dict(eps_p="0.01"),
    dict(ci_level=1.5), dict(ci_level="0.95"), dict(rng="seed"), dict(rng=1.5), dict(gamma="1"),
    dict(angle_bin=0), dict(hausdorff="yes"), dict(ci_method="exact"),
])
def test_compute_metrics_refuses_bad_options(options):
    with pytest.raises(ParameterError, match=next(iter(options))):
        compute_metrics(synth.hexagon_lattice(4, 4), **options)


def test_bootstrap_ci_refuses_a_string_n_boot():
    with pytest.raises(ParameterError, match="n_boot"):
        bootstrap_ci(np.arange(10.0), n_boot="10")


@pytest.mark.parametrize("path", [123, None, 1.5, ["a.json"]])
def test_read_mosaic_needs_a_path(path):
    with pytest.raises(InputFileError, match="path"):
        read_mosaic(path)


@pytest.mark.parametrize("call, words", [
    (lambda: synth.hexagon_lattice(float("nan")), "nx.*nan"),
    (lambda: synth.hexagon_lattice(float("nan"), float("nan")), "nx.*nan"),
    (lambda: synth.hexagon_lattice(3, 3, side="1"), "side"),
    (lambda: synth.square_lattice(2.5, 3), "nx"),
    (lambda: synth.square_lattice(10**5, 10**5), "cells"),
    (lambda: synth.hexagon_lattice(domain=(0, 0, 1e9, 1e9)), "cells"),
    (lambda: synth.brick_wall(3, 3, rotation=float("nan")), "rotation"),
    (lambda: synth.triangle_lattice(3, 3, offset="ab"), "offset"),
    (lambda: synth.square_lattice(3, 3, units=None), "units"),
    (lambda: synth.poisson_voronoi("10"), "n_cells"),
    (lambda: synth.poisson_voronoi(10, rng="seed"), "rng"),
    (lambda: synth.poisson_voronoi(10, size=(0, 0, float("nan"), 1)), "size"),
    (lambda: synth.centroidal_voronoi(10, max_iter="5"), "max_iter"),
    (lambda: synth.voronoi_mosaic("abc", domain=(0, 0, 1, 1)), "points"),
])
def test_synth_refuses_bad_arguments(call, words):
    with pytest.raises(ParameterError, match=words):
        call()


def test_errors_are_the_packages_and_the_standard_bases():
    # callers catching ValueError / OSError keep working
    for exc, base in ((MosaicError, ValueError), (ParameterError, ValueError), (InputFileError, OSError)):
        assert issubclass(exc, CrackvisionError) and issubclass(exc, base)


# ---------------------------------------------------------------- guards: refused before, still refused


def test_overlapping_cells_are_refused(tmp_path):
    rings = [[[0, 0], [2, 0], [2, 2], [0, 2]], [[1, 1], [3, 1], [3, 3], [1, 3]]]
    with pytest.raises(MosaicError, match="overlap"):
        read_mosaic(write_fc(tmp_path / "over.geojson", [feature(r) for r in rings]))


def test_huge_coordinate_in_geojson_is_refused(tmp_path):
    path = tmp_path / "big.geojson"
    path.write_text('{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {}, '
                    '"geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1e400, 0], [0, 1], [0, 0]]]}}]}')
    with pytest.raises(MosaicError, match="non-finite|magnitude"):
        read_mosaic(path)


@pytest.mark.parametrize("changes", [dict(cell_nodes="0123"), dict(cell_nodes=[0.0, 1.0, 2.0, 3.0]),
                                     dict(domain=None), dict(domain=(0, 0, float("nan"), 1))])
def test_mosaic_still_refuses(changes):
    with pytest.raises(MosaicError):
        square(**changes)


@pytest.mark.parametrize("options", [dict(n_boot=True), dict(n_boot=1), dict(n_boot=-5), dict(tau=float("nan")),
                                     dict(r_min="0"), dict(r_min=-1.0), dict(delta=0.0),
                                     dict(mean_spacing=float("inf"))])
def test_compute_metrics_still_refuses(options):
    with pytest.raises(ParameterError):
        compute_metrics(synth.hexagon_lattice(4, 4), **options)


@pytest.mark.parametrize("call, error", [
    (lambda tmp: write_mosaic(None, tmp / "m.json"), ParameterError),
    (lambda tmp: write_mosaic(synth.square_lattice(2, 2), 5), InputFileError),
    (lambda tmp: synth.square_lattice(2, 2).transformed("ab"), MosaicError),
    (lambda tmp: synth.square_lattice(2, 2).transformed(np.eye(3)), MosaicError),
])
def test_writers_and_transforms_refuse_wrong_types(tmp_path, call, error):
    with pytest.raises(error):
        call(tmp_path)


def test_empty_complex_index_arrays_are_an_empty_mosaic_without_warnings():
    # found by the fuzz: numpy's ComplexWarning must not escape (pytest turns it into an error)
    with pytest.raises(MosaicError, match="empty"):
        square(cell_nodes=np.zeros(0, complex))
