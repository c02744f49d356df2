"""GIS and data conventions: GeoJSON layers that geopandas opens with no warning, the right way up; CSV and pandas.

The photo is drawn here with numpy, so where each cell lies in the image is known
without the pipeline: a grid of dark cracks whose top band (rows 30-70) holds the
one small cell (columns 40-60).
"""

from __future__ import annotations

import csv
import json
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
from shapely.geometry import Polygon

from cli_helpers import run
from crackvision import InputFileError, ParameterError, synth
from crackvision.io import mosaic_from_geojson, mosaic_to_geojson, read_mosaic, unit_column, write_mosaic
from crackvision.measure import cells_csv_text, measure

H, W = 240, 240
ROWS, COLS = (30, 70, 150, 210), (40, 100, 160, 220)
SMALL = (40, 60, 30, 70)  # columns, rows of the small cell: 20 x 40 px, the only one under 1000 px^2
DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def photo(tmp_path_factory):
    img = np.full((H, W), 210, np.uint8)
    for r in ROWS:
        img[r - 2:r + 2, :] = 40
    for c in COLS:
        img[:, c - 2:c + 2] = 40
    img[30:70, 58:62] = 40   # splits the top band's first cell into 20 + 40 px
    path = tmp_path_factory.mktemp("gis") / "grid.png"
    cv2.imwrite(str(path), img)
    return path


@pytest.fixture(scope="module")
def written(photo):
    """The photo measured by the CLI into the three GeoJSON layers and the CSV (pixels), and the CSV in mm."""
    out = photo.parent
    args = ["measure", photo, "--n-boot", "0", "--geojson", out / "cells.geojson", "--geojson-nodes",
            out / "nodes.geojson", "--geojson-edges", out / "edges.geojson", "--csv", out / "cells.csv"]
    assert run(args) == 0
    assert run(["measure", photo, "--n-boot", "0", "--scale", "0.5mm", "--csv", out / "cells_mm.csv",
                "--geojson", out / "cells_mm.geojson"]) == 0
    return out


def read_quietly(path, **kwargs):
    """geopandas.read_file, asserting that reading it and taking areas and lengths warns of nothing."""
    gpd = pytest.importorskip("geopandas")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # GDAL's warnings come through a C callback: recorded, not raised
        gdf = gpd.read_file(path, **kwargs)
        gdf.area, gdf.length, gdf.centroid
    assert [str(w.message) for w in caught] == []
    return gdf


@pytest.mark.parametrize("layer, geometry", [("cells", "Polygon"), ("nodes", "Point"), ("edges", "LineString")])
def test_each_layer_opens_in_geopandas_with_no_warning(written, photo, layer, geometry):
    gdf = read_quietly(written / f"{layer}.geojson", fid_as_index=True)
    m = measure(photo, n_boot=0).mosaic
    assert gdf.geom_type.unique().tolist() == [geometry]
    count = {"cells": m.n_cells, "nodes": m.n_nodes, "edges": m.n_edges}[layer]
    assert gdf.index.tolist() == list(range(count))  # the feature ids: unique, 0..n-1
    assert gdf.crs is not None and not gdf.crs.is_geographic  # not taken for WGS 84 degrees
    assert gdf.crs.axis_info[0].unit_name == "px" and [a.direction for a in gdf.crs.axis_info] == ["east", "north"]


def test_cell_areas_tile_the_photo_and_are_in_pixels(written):
    cells = read_quietly(written / "cells.geojson")
    assert cells.area.sum() == pytest.approx(H * W, rel=1e-9)  # the cells tile the frame
    np.testing.assert_allclose(cells.area, cells["area_px2"], rtol=1e-9)
    mm = read_quietly(written / "cells_mm.geojson")
    assert mm.crs.axis_info[0].unit_name == "mm" and mm.crs.axis_info[0].unit_conversion_factor == 0.001
    assert mm.area.sum() == pytest.approx(H * W * 0.25, rel=1e-9)


def test_the_top_of_the_photo_is_the_top_of_the_map(written):
    cells = read_quietly(written / "cells.geojson")
    inner = cells[cells["interior"]]
    small = inner.loc[inner.area.idxmin()]
    assert small.geometry.area == pytest.approx(20 * 40, rel=0.05)  # the small cell, found by its area
    others = inner.drop(index=small.name).centroid.y
    # the highest on the map: level with its band's cells (rows 30..70), 60 px above the next band (70..150)
    level = others[abs(others - small.geometry.centroid.y) < 1]
    assert len(level) == 3 and (others[~others.index.isin(level.index)] < small.geometry.centroid.y - 55).all()
    # y = -row: the cell spans rows 30..70, columns 40..60 of the photo (within a crack width)
    x0, y0, x1, y1 = small.geometry.bounds
    np.testing.assert_allclose([x0, x1, -y1, -y0], SMALL, atol=3)
    assert small["centroid_y_px"] == pytest.approx(small.geometry.centroid.y, rel=1e-9)  # in the file's frame
    bottom_row = inner[inner.area > 3000].centroid.y  # the 60 x 60 cells of rows 150..210 are the lowest
    assert sorted(inner.centroid.y)[:3] == pytest.approx(sorted(bottom_row)[:3])
    assert json.loads((written / "cells.geojson").read_text())["crackvision"]["frame"] == "image"


def test_reading_the_file_gives_back_the_photos_mosaic_exactly(written, photo, capsys):
    measured = measure(photo, n_boot=0)
    back, frame = read_mosaic(written / "cells.geojson", with_frame=True)
    assert frame == "image"
    assert np.array_equal(back.nodes, measured.mosaic.nodes)  # y = row again, bit for bit
    assert np.array_equal(back.cell_nodes, measured.mosaic.cell_nodes)
    assert np.array_equal(back.interior, measured.mosaic.interior)
    assert back.domain.equals_exact(measured.mosaic.domain, 0)
    again = measure(written / "cells.geojson", n_boot=0)
    assert again.frame == "image" and again.to_dict()["n"] == measured.to_dict()["n"]
    # written again from the file: the same file
    assert run(["measure", written / "cells.geojson", "--n-boot", "0", "--geojson", written / "again.geojson"]) == 0
    first = json.loads((written / "cells.geojson").read_text())
    second = json.loads((written / "again.geojson").read_text())
    assert [f["geometry"] for f in second["features"]] == [f["geometry"] for f in first["features"]]


@pytest.mark.parametrize("frame", ["image", "cartesian"])
@pytest.mark.parametrize("make", [
    lambda: synth.poisson_voronoi(200, size=(300.0, 200.0), rng=3, units="px"),
    lambda: synth.brick_wall(4, 4).with_interior(np.arange(synth.brick_wall(4, 4).n_cells) % 2 == 0),
])
def test_round_trip_in_either_frame_is_lossless(tmp_path, frame, make):
    m = make()
    path = write_mosaic(m, tmp_path / "m.geojson", frame=frame)
    back, read_frame = read_mosaic(path, with_frame=True)
    assert read_frame == frame
    assert np.array_equal(back.nodes, m.nodes) and np.array_equal(back.cell_nodes, m.cell_nodes)
    assert np.array_equal(back.cell_offsets, m.cell_offsets) and np.array_equal(back.interior, m.interior)
    assert back.domain.equals_exact(m.domain, 0) and back.units == m.units
    fc = json.loads(path.read_text())
    sign = -1.0 if frame == "image" else 1.0
    for feat in fc["features"][:20]:
        f = feat["id"]
        ring = np.asarray(feat["geometry"]["coordinates"][0])
        assert Polygon(ring).exterior.is_ccw  # RFC 7946: exterior rings counter-clockwise, in the file's frame
        expected = m.nodes[m.cell(f)] * [1.0, sign]
        assert np.array_equal(np.sort(ring[:-1], axis=0), np.sort(expected, axis=0))
    for ext in ("json", "npz"):  # the compact formats keep the coordinates and record the frame
        assert read_mosaic(write_mosaic(m, tmp_path / f"m.{ext}", frame=frame), with_frame=True)[1] == frame


def test_format_1_files_are_still_read(tmp_path):
    # written by crackvision's format 1: cells, nodes, edges and the domain in one collection, no frame
    fc = json.loads((DATA / "format1_brick_wall.geojson").read_text())
    assert fc["crackvision"]["version"] == 1 and "frame" not in fc["crackvision"]
    m = synth.brick_wall(3, 3, units="px")
    m = m.with_interior(np.arange(m.n_cells) % 3 != 0)
    back, frame = read_mosaic(DATA / "format1_brick_wall.geojson", with_frame=True)
    assert frame == "cartesian"
    assert np.array_equal(back.nodes, m.nodes) and np.array_equal(back.cell_nodes, m.cell_nodes)
    assert np.array_equal(back.interior, m.interior) and back.domain.equals_exact(m.domain, 0)


@pytest.mark.parametrize("layer", ["nodes", "edges"])
def test_a_nodes_or_edges_layer_is_not_a_mosaic(tmp_path, layer):
    fc = mosaic_to_geojson(synth.square_lattice(3, 3), layer=layer)
    with pytest.raises(InputFileError, match="cells layer"):
        mosaic_from_geojson(fc)


def test_unknown_frame_and_layer_are_refused():
    with pytest.raises(ParameterError, match="frame"):
        mosaic_to_geojson(synth.square_lattice(2, 2), frame="screen")
    with pytest.raises(ParameterError, match="layer"):
        mosaic_to_geojson(synth.square_lattice(2, 2), layer="all")
    fc = mosaic_to_geojson(synth.square_lattice(2, 2))
    fc["crackvision"]["frame"] = "screen"
    with pytest.raises(InputFileError, match="frame"):
        mosaic_from_geojson(fc)


def test_unit_columns():
    assert [unit_column(k, "mm") for k in ("area", "perimeter", "centroid_x", "epsilon", "lambda_N", "interior")] \
        == ["area_mm2", "perimeter_mm", "centroid_x_mm", "epsilon_mm4", "lambda_N", "interior"]
    assert unit_column("area", "1") == "area"


def test_csv_booleans_and_units_read_by_pandas(written):
    pd = pytest.importorskip("pandas")
    px = pd.read_csv(written / "cells.csv")
    mm = pd.read_csv(written / "cells_mm.csv")
    assert px["interior"].dtype == bool and mm["interior"].dtype == bool
    assert {"area_px2", "perimeter_px", "centroid_x_px", "centroid_y_px", "epsilon_px4"} <= set(px.columns)
    assert {"area_mm2", "perimeter_mm", "centroid_x_mm", "centroid_y_mm", "epsilon_mm4"} <= set(mm.columns)
    assert not any(c.endswith("_px2") for c in mm.columns)
    assert px["area_px2"].sum() == pytest.approx(H * W, rel=1e-9)  # the cells tile the photo
    # 0.5 mm per pixel: lengths x 0.5, areas x 0.25, the polar moments x 0.0625
    np.testing.assert_allclose(mm["area_mm2"], 0.25 * px["area_px2"], rtol=1e-12)
    np.testing.assert_allclose(mm["perimeter_mm"], 0.5 * px["perimeter_px"], rtol=1e-12)
    np.testing.assert_allclose(mm["epsilon_mm4"], 0.0625 * px["epsilon_px4"], rtol=1e-12)
    np.testing.assert_array_equal(mm["interior"], px["interior"])
    # centroid_y is the row: the small cell of rows 30..70 is centred on row 50
    small = px[px["interior"]].sort_values("area_px2").iloc[0]
    assert small["centroid_y_px"] == pytest.approx(50, abs=2) and small["centroid_x_px"] == pytest.approx(50, abs=2)


def test_csv_booleans_with_the_csv_module(written):
    with open(written / "cells.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["interior"] for r in rows} == {"true", "false"}
    assert sum(r["interior"] == "true" for r in rows) == 10  # 3 x 3 cells of the grid, one split in two


def test_cells_dataframe_is_the_csv(written, photo):
    pd = pytest.importorskip("pandas")
    r = measure(photo, n_boot=0)
    df = r.cells_dataframe()
    table = pd.read_csv(written / "cells.csv").set_index("cell")
    # the CSV's file columns: which photo, the length unit and the schema version
    assert (table["units"] == "px").all() and (table["schema_version"] == 2).all()
    table = table.drop(columns=["source", "units", "schema_version"])
    pd.testing.assert_frame_equal(df, table, check_exact=False, rtol=1e-15, check_dtype=False)
    assert df["interior"].dtype == bool and df.index.name == "cell"


def test_cells_dataframe_without_pandas_names_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas then raises ImportError
    r = measure(synth.square_lattice(3, 3), n_boot=0)
    with pytest.raises(ParameterError, match="pip install pandas"):
        r.cells_dataframe()
    assert cells_csv_text([r]).splitlines()[0].startswith("source,cell,interior,area,")


def test_a_layer_written_onto_the_input_is_refused(tmp_path, capsys):
    from cli_helpers import one_error_line

    cells = write_mosaic(synth.hexagon_lattice(4, 4), tmp_path / "cells.geojson")
    before = cells.read_bytes()
    assert run(["measure", cells, "--geojson-nodes", cells]) == 2
    assert "--geojson-nodes" in one_error_line(capsys.readouterr().err, "crackvision measure: error: ")
    assert cells.read_bytes() == before
    assert run(["measure", cells, "--geojson-edges", tmp_path / "edges.txt"]) == 1
    assert "--geojson-edges" in one_error_line(capsys.readouterr().err) and not (tmp_path / "edges.txt").exists()
