"""One schema (issue 15): every output crackvision writes read back through its one reader, every schema key
present with its unit; files of an older or newer schema refused in one line."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from cli_helpers import one_error_line, run
from crackvision.batch import SCHEMA_COLUMNS, ResultsTable, measure_batch
from crackvision.io import read_cell_properties, write_mosaic
from crackvision.measure import measure, read_cells_csv, read_measure_json
from crackvision.schema import CELL, MOSAIC, RUN, SCHEMA_VERSION, TRAJECTORY_KEYS, column_name, unit_of
from crackvision.synth import poisson_voronoi
from crackvision.trajectory import read_trajectory
from sim.ensemble import read_summary_csv, run_ensemble
from sim.output import write_run
from sim.run import run_simulation

# The unit of every metric of a mosaic in pixels, written out by hand from docs/metrics.md (not from the schema):
# lengths d_H, d_M, the crack length and E = L (gamma = 0, eta = 1); epsilon is an integral of a squared length
# over an area (px^4); the rest are ratios, fractions and counts.
PX_UNITS = {
    "n": "1", "v": "1", "D": "1", "lambda": "1", "p": "1", "d_H": "px", "d_H_rel": "1", "d_M": "px",
    "d_M_rel": "1", "cells": "count", "d_H_error_bound": "px", "interior_nodes": "count", "total_cells": "count",
    "triangles": "count", "T_junctions": "count", "Y_junctions": "count", "X_junctions": "count",
    "T_fraction": "1", "Y_fraction": "1", "X_fraction": "1", "crack_length": "px", "E": "px",
    "epsilon": "px4", "epsilon_hat": "1", "node_sigma": "px", "D_upper": "1", "lambda_upper": "1",
}
RUN_PX_UNITS = {"cycle": "count", "T": "1", "max_displacement": "px", "max_change": "px", "residual": "1",
                "total_cells": "count", "t2_events": "count"}
CELL_PX_COLUMNS = {"cell": "cell", "interior": "interior", "area": "area_px2", "perimeter": "perimeter_px",
                   "centroid_x": "centroid_x_px", "centroid_y": "centroid_y_px", "n_sides": "n_sides",
                   "neighbours": "neighbours", "v_N": "v_N", "D_N": "D_N", "lambda_N": "lambda_N",
                   "epsilon": "epsilon_px4"}
LENGTH_POWER = {"px": 1, "px4": 4}


def test_the_units_by_hand_are_the_schemas():
    assert set(PX_UNITS) == set(MOSAIC) and set(RUN_PX_UNITS) == set(RUN) and set(CELL_PX_COLUMNS) == set(CELL)
    assert {k: unit_of(k, "px", MOSAIC) for k in MOSAIC} == PX_UNITS
    assert {k: unit_of(k, "px", RUN) for k in RUN} == RUN_PX_UNITS
    assert {k: column_name(k, "px", CELL) for k in CELL} == CELL_PX_COLUMNS
    assert {k: unit_of(k, "mm", MOSAIC) for k in ("d_H", "epsilon", "n")} == {"d_H": "mm", "epsilon": "mm4", "n": "1"}


@pytest.fixture(scope="module")
def mosaic_px():
    return poisson_voronoi(60, size=200.0, rng=4).transformed(np.eye(2), units="px")


@pytest.fixture(scope="module")
def outputs(tmp_path_factory, mosaic_px):
    """Every file kind crackvision writes, of one Poisson-Voronoi mosaic in pixels."""
    d = tmp_path_factory.mktemp("schema")
    src = write_mosaic(mosaic_px, d / "cells.geojson")
    out = {"src": src}
    assert run(["measure", src, "--n-boot", "20", "--geojson", d / "out.geojson", "--csv", d / "out.csv"]) == 0
    out["geojson"], out["csv"] = d / "out.geojson", d / "out.csv"
    result = measure(src, n_boot=20)
    (d / "m.json").write_text(json.dumps(result.to_dict(), allow_nan=False))
    out["json"], out["result"] = d / "m.json", result
    measure_batch([src], results=d / "results.csv", n_boot=20)
    out["results"] = d / "results.csv"
    r = run_simulation(mosaic_px, max_cycles=3, hausdorff=True)
    write_run(r, d / "run", figures=False)
    out["run"] = d / "run"
    run_ensemble(d / "ens", initial=src, sweep={"kappa": [0.5, 1.0]}, max_cycles=2, hausdorff=False, figures=False)
    out["summary"] = d / "ens" / "summary.csv"
    return out


def test_measure_json_holds_every_metric_at_its_path_with_its_unit(outputs):
    (d,) = read_measure_json(outputs["json"])
    assert d["schema_version"] == SCHEMA_VERSION and d["units"] == "px"
    assert d["metric_units"] == PX_UNITS
    for k, f in MOSAIC.items():
        x = d
        for part in f.path:
            x = x[part]
        assert x is None or isinstance(x, (int, float)), k
    assert d["junctions"]["T"] + d["junctions"]["Y"] + d["junctions"]["X"] == d["interior_nodes"]


def test_the_units_scale_as_stated(tmp_path):
    # one mosaic in px and the same at 2 mm per pixel: a metric in length^k grows by 2^k, the others stay
    m = poisson_voronoi(60, size=200.0, rng=4).transformed(np.eye(2), units="px")
    src = write_mosaic(m, tmp_path / "m.geojson")
    a = measure(src, n_boot=0).to_dict()
    b = measure(src, n_boot=0, scale="2mm").to_dict()
    assert b["units"] == "mm"
    for k, unit in PX_UNITS.items():
        x, y = a, b
        for part in MOSAIC[k].path:
            x, y = x[part], y[part]
        factor = 2.0 ** LENGTH_POWER.get(unit, 0)
        assert b["metric_units"][k] == unit.replace("px", "mm")
        if x is not None:
            assert y == pytest.approx(factor * x, rel=1e-9, abs=1e-12), k


def test_trajectory_has_every_key_named_with_its_unit(outputs):
    t = read_trajectory(outputs["run"])
    assert t.units == "px" and set(t.table) == set(TRAJECTORY_KEYS)
    with open(outputs["run"] / "trajectory.csv", newline="") as f:
        header = next(csv.reader(f))
    by_hand = {**PX_UNITS, **RUN_PX_UNITS}
    for k in TRAJECTORY_KEYS:   # a length carries its unit in the column name: d_H_px, epsilon_px4
        unit = by_hand[k]
        assert (f"{k}_{unit}" if unit.startswith("px") else k) in header, k
    assert header[-2:] == ["units", "schema_version"]
    assert t.angle_counts.shape == (4, len(t.angle_bin_edges) - 1)
    assert np.isfinite(t.table["d_H"]).all() and t.table["cycle"].tolist() == [0, 1, 2, 3]
    # the run's first row is the initial mosaic, measured as measure measures it
    first = measure(outputs["src"], n_boot=0).to_dict()
    for k in ("n", "v", "lambda", "d_H", "epsilon", "cells", "interior_nodes", "total_cells"):
        assert t.table[k][0] == pytest.approx(first[k], rel=1e-12), k


def test_geojson_cells_and_the_cell_csv_have_every_cell_key_with_its_unit(outputs, mosaic_px):
    cols, units = read_cell_properties(outputs["geojson"])
    props = json.loads(outputs["geojson"].read_text())["features"][0]["properties"]
    assert units == "px" and set(CELL) <= set(cols) and set(CELL_PX_COLUMNS.values()) <= set(props)
    table, units = read_cells_csv(outputs["csv"])
    with open(outputs["csv"], newline="") as f:
        header = next(csv.reader(f))
    assert units == "px" and set(CELL) <= set(table) and set(CELL_PX_COLUMNS.values()) <= set(header)
    # conservation: the cell areas sum to the domain's area, in both files
    for c in (cols, table):
        assert c["area"].sum() == pytest.approx(mosaic_px.domain.area, rel=1e-12)
        assert c["interior"].sum() == int(mosaic_px.interior.sum())


def test_results_table_has_every_metric_and_the_row_units(outputs):
    (row,) = ResultsTable(outputs["results"]).rows
    assert row["status"] == "ok" and row["units"] == "px" and row["schema_version"] == str(SCHEMA_VERSION)
    assert set(SCHEMA_COLUMNS) <= set(row)
    d = read_measure_json(outputs["json"])[0]
    for k, f in MOSAIC.items():
        x = d
        for part in f.path:
            x = x[part]
        assert (float(row[k]) if row[k] else None) == (None if x is None else pytest.approx(x, rel=1e-15)), k


def test_ensemble_summary_has_every_trajectory_metric_with_its_units(outputs):
    summary = read_summary_csv(outputs["summary"])
    assert set(summary) == {"kappa-0.5", "kappa-1"}
    for entry in summary.values():
        assert entry["units"] == "px"
        assert set(entry["mean"]) == set(TRAJECTORY_KEYS) - {"cycle"}
        assert {k: unit_of(k, entry["units"]) for k in ("d_H", "epsilon", "n")} == \
            {"d_H": "px", "epsilon": "px4", "n": "1"}
        assert entry["count"]["lambda"].tolist() == [1] * len(entry["cycle"])


# ---------------------------------------------------------------------------
# another schema version: one line through the CLI


def _set_version(path, version):
    """Rewrite a CSV's schema_version column (None: drop it, as files of schema 1 are)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    at = rows[0].index("schema_version")
    rows = [r[:at] + r[at + 1:] if version is None else r[:at] + [str(version)] + r[at + 1:] for r in rows]
    if version is not None:
        rows[0][at] = "schema_version"
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)


@pytest.mark.parametrize("version, words", [(None, "schema version 1 (no schema_version), older"),
                                            (1, "schema version 1, older"), (3, "schema version 3, newer")])
def test_compare_refuses_a_trajectory_of_another_schema(outputs, tmp_path, capsys, version, words):
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(outputs["run"], run_dir)
    _set_version(run_dir / "trajectory.csv", version)
    capsys.readouterr()
    assert run(["compare", outputs["src"], run_dir, "--n-boot", "20"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert str(run_dir / "trajectory.csv") in line and words in line and "(version 2)" in line
    assert ("crackvision simulate" in line) if version != 3 else ("upgrade crackvision" in line)


@pytest.mark.parametrize("version", [None, 3])
def test_measure_refuses_a_results_table_of_another_schema_and_keeps_it(outputs, tmp_path, capsys, version):
    table = tmp_path / "results.csv"
    table.write_bytes(outputs["results"].read_bytes())
    _set_version(table, version)
    before = table.read_bytes()
    capsys.readouterr()
    assert run(["measure", outputs["src"], "--results", table, "--n-boot", "20"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert str(table) in line and ("older" if version is None else "newer") in line
    assert table.read_bytes() == before


def test_readers_refuse_other_versions_of_every_file(outputs, tmp_path):
    from crackvision.errors import InputFileError

    csv_copy = tmp_path / "cells.csv"
    csv_copy.write_bytes(outputs["csv"].read_bytes())
    _set_version(csv_copy, 3)
    summary = tmp_path / "summary.csv"
    summary.write_bytes(outputs["summary"].read_bytes())
    _set_version(summary, None)
    fc = json.loads(outputs["geojson"].read_text())
    fc["crackvision"]["schema_version"] = 3
    js = json.loads(outputs["json"].read_text())
    del js["schema_version"]
    (tmp_path / "m.json").write_text(json.dumps(js))
    for read, arg, words in ((read_cells_csv, csv_copy, "newer"), (read_summary_csv, summary, "older"),
                             (read_cell_properties, fc, "newer"), (read_measure_json, tmp_path / "m.json", "older")):
        with pytest.raises(InputFileError, match=words):
            read(arg)
