"""Reading and writing mosaics: lossless round trips, hand-traced GeoJSON, corrupt files."""

import json

import numpy as np
import pytest

from crackvision import InputFileError, Mosaic
from crackvision import synth
from shapely.geometry import Polygon

from crackvision.io import atomic_write, mosaic_to_geojson, read_mosaic, write_mosaic


def same(a: Mosaic, b: Mosaic):
    assert np.array_equal(a.nodes, b.nodes)
    assert np.array_equal(a.cell_nodes, b.cell_nodes) and np.array_equal(a.cell_offsets, b.cell_offsets)
    assert np.array_equal(a.interior, b.interior)
    assert a.domain.equals_exact(b.domain, 0) and a.units == b.units


@pytest.mark.parametrize("ext", ["geojson", "json", "npz"])
@pytest.mark.parametrize(
    "make",
    [
        lambda: synth.poisson_voronoi(300, size=7.3, rng=2, units="mm"),
        lambda: synth.hexagon_lattice(domain=(0, 0, 9, 9), rotation=0.1 + 1e-13),
        lambda: synth.brick_wall(4, 4).with_interior(np.arange(synth.brick_wall(4, 4).n_cells) % 2 == 0),
    ],
)
def test_round_trip_is_lossless(tmp_path, ext, make):
    m = make()
    r = read_mosaic(write_mosaic(m, tmp_path / f"m.{ext}"))
    same(m, r)


def test_geojson_layers_of_cells_nodes_edges_with_properties(tmp_path):
    m = synth.brick_wall(5, 5)
    fc = json.loads(write_mosaic(m, tmp_path / "m.geojson").read_text())
    assert [f["id"] for f in fc["features"]] == list(range(m.n_cells)) and fc["crackvision"]["layer"] == "cells"
    assert Polygon(fc["crackvision"]["domain"]["exterior"]).equals(m.domain)
    cell = next(f for f in fc["features"] if f["properties"]["interior"])
    assert cell["properties"]["v_N"] == 4 and cell["properties"]["area"] == pytest.approx(2.0)
    ring = cell["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1]  # closed, as GeoJSON requires
    nodes = mosaic_to_geojson(m, layer="nodes")["features"]
    assert len(nodes) == m.n_nodes and {f["geometry"]["type"] for f in nodes} == {"Point"}
    assert {f["properties"]["type"] for f in nodes if f["properties"]["interior"]} == {"T"}
    edges = mosaic_to_geojson(m, layer="edges")["features"]
    assert len(edges) == m.n_edges and {f["geometry"]["type"] for f in edges} == {"LineString"}
    assert sum(f["properties"]["length"] for f in edges) == pytest.approx(m.edge_lengths.sum())


def test_hand_traced_polygons_are_noded(tmp_path):
    # three boxes traced by hand, the lower one without the T-junction vertex, plus a domain
    feats = [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [c]}}
        for c in ([[0, 0], [2, 0], [2, 1], [0, 1], [0, 0]], [[0, 1], [1, 1], [1, 2], [0, 2], [0, 1]],
                  [[1, 1], [2, 1], [2, 2], [1, 2], [1, 1]])
    ]
    feats.append({"type": "Feature", "properties": {"role": "domain"},
                  "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]]]}})
    p = tmp_path / "traced.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    m = read_mosaic(p).validate()
    assert m.cell_sizes.tolist() == [5, 4, 4] and m.domain.area == 4.0


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("missing.geojson", None, "no such file"),
        ("bad.json", "{not json", "not valid JSON"),
        ("empty.geojson", '{"type": "FeatureCollection", "features": []}', "no cell polygon"),
        ("other.json", '{"hello": 1}', "neither"),
        ("bad.npz", "garbage", "corrupt"),
        ("m.txt", "x", "unknown mosaic file type"),
    ],
)
def test_bad_files_raise_input_file_error(tmp_path, name, content, message):
    p = tmp_path / name
    if content is not None:
        p.write_text(content)
    with pytest.raises(InputFileError, match=message):
        read_mosaic(p)


def test_atomic_write_leaves_nothing_on_error(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError):
        with atomic_write(target) as f:
            f.write("half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputFileError, match="does not exist"):
        with atomic_write(tmp_path / "nope" / "x.txt"):
            pass
