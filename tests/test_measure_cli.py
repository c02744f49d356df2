"""`crackvision measure`: outputs, GeoJSON input, and one clean error line for every bad input."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
from pathlib import Path

from cli_helpers import run
from crackvision.measure import measure
from crackvision.render import render_mosaic
from crackvision.synth import centroidal_voronoi, hexagon_lattice

CORE_KEYS = ("n", "v", "D", "lambda", "p", "d_H", "d_H_rel", "cells")


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    d = tmp_path_factory.mktemp("photos")
    hexes, _ = render_mosaic(hexagon_lattice(domain=(0, 0, 260, 220), side=22.0, rotation=4), crack_width=3, rng=0)
    cvt, truth = render_mosaic(centroidal_voronoi(40, size=(260, 220), rng=1, tol=1e-6), crack_width=4,
                               polarity="light", rng=0)
    cv2.imwrite(str(d / "hex.png"), hexes)
    cv2.imwrite(str(d / "cvt.jpg"), cvt, [cv2.IMWRITE_JPEG_QUALITY, 92])
    return d


def test_json_one_photo(photos, capsys):
    assert run(["measure", str(photos / "hex.png"), "--json", "--n-boot", "50"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    for k in CORE_KEYS:
        assert k in d
    assert (d["n"], d["v"], d["p"]) == (3.0, 6.0, 0.0)
    assert d["preset"] == "balanced" and d["polarity"] == "dark"
    assert d["image_size"] == [260, 220]
    assert set(d["ci"]) >= {"n", "v", "D", "lambda"}
    assert d["params"]["tau_deg"] == 10.0 and d["params"]["preset"] == "balanced"
    assert d["crack_width"] > 2
    assert d["near_limit_fraction"] == 0.0   # hexagons many crack widths across
    assert err == ""


def test_json_several_photos_is_a_list(photos, capsys):
    code = run(["measure", str(photos / "hex.png"), str(photos / "cvt.jpg"), "--json", "--n-boot", "0",
                "--preset", "fast"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert isinstance(data, list) and len(data) == 2
    assert data[1]["polarity"] == "light" and data[1]["preset"] == "fast"


def test_options_may_come_between_the_photos(photos, capsys):
    assert run(["measure", str(photos / "hex.png"), "--n-boot", "0", str(photos / "cvt.jpg"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["source"].rsplit("/", 1)[-1] for d in data] == ["hex.png", "cvt.jpg"]
    assert all(d["params"]["n_boot"] == 0 for d in data)


def test_unknown_option_is_named_by_its_command(photos, capsys):
    assert run(["measure", "--bogus", str(photos / "hex.png")]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "crackvision measure: error: unrecognized arguments: --bogus (see crackvision measure --help)"]


def test_summary_table(photos, capsys):
    assert run(["measure", str(photos / "hex.png"), "--n-boot", "0"]) == 0
    out = capsys.readouterr().out
    assert "lambda" in out and "interior of" in out


def test_d_upper_is_stated_or_said_to_be_unknown(photos, capsys):
    """Balanced refines the nodes and states their error, D_upper (≥ D; the hexagons' true D is 1) and
    lambda_upper (> λ: node errors lengthen the perimeter); fast does not refine them, and its JSON and
    summary say that D's bias is not told."""
    assert run(["measure", str(photos / "hex.png"), "--json", "--n-boot", "0"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["node_sigma"] > 0 and d["D"] <= d["D_upper"] <= 1.0 and d["lambda_upper"] > d["lambda"]
    assert run(["measure", str(photos / "hex.png"), "--n-boot", "0"]) == 0
    out = capsys.readouterr().out
    assert "the error-free D lies between D and this" in out and "lambda_up" in out
    assert run(["measure", str(photos / "hex.png"), "--json", "--n-boot", "0", "--preset", "fast"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["node_sigma"] is None and d["D_upper"] is None and d["lambda_upper"] is None
    assert run(["measure", str(photos / "hex.png"), "--n-boot", "0", "--preset", "fast"]) == 0
    assert "not told (the fast preset does not refine them)" in capsys.readouterr().out


def test_outputs_and_geojson_round_trip(photos, tmp_path, capsys):
    gj, table, ov = tmp_path / "m.geojson", tmp_path / "cells.csv", tmp_path / "ov.png"
    code = run(["measure", str(photos / "hex.png"), "--json", "--n-boot", "0", "--geojson", str(gj),
                "--csv", str(table), "--overlay", str(ov)])
    assert code == 0
    first = json.loads(capsys.readouterr().out)
    with open(table, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == first["total_cells"]
    assert sum(r["interior"] == "true" for r in rows) == first["cells"]
    assert cv2.imread(str(ov)) is not None
    # the GeoJSON written is measured directly, with no image step, to the same numbers
    assert run(["measure", str(gj), "--json", "--n-boot", "0"]) == 0
    again = json.loads(capsys.readouterr().out)
    for k in CORE_KEYS:
        assert again[k] == pytest.approx(first[k], rel=1e-9, abs=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cells.csv", "m.geojson", "ov.png"]


def test_hand_traced_geojson_with_domain(tmp_path):
    # a 4 x 4 grid of unit squares traced by hand, with the domain given by a 'role: domain' feature
    feats = [{"type": "Feature", "properties": {},
              "geometry": {"type": "Polygon", "coordinates": [[[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1], [i, j]]]}}
             for i in range(4) for j in range(4)]
    feats.append({"type": "Feature", "properties": {"role": "domain"},
                  "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]]]}})
    p = tmp_path / "traced.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    d = measure(p, n_boot=0).to_dict()
    assert (d["n"], d["v"], d["D"], d["cells"]) == (4.0, 4.0, 1.0, 4)
    assert d["lambda"] == pytest.approx(np.pi / 4)


def _bad_inputs(tmp):
    from test_image_load import huge_png

    img, _ = render_mosaic(hexagon_lattice(domain=(0, 0, 200, 160), side=20.0), crack_width=3, rng=0)
    ok, png = cv2.imencode(".png", img)
    cases = {"missing": tmp / "missing.png"}
    (tmp / "text.png").write_text("not an image at all\n")
    cases["not_an_image"] = tmp / "text.png"
    (tmp / "trunc.png").write_bytes(png.tobytes()[: len(png) // 3])
    cases["truncated"] = tmp / "trunc.png"
    (tmp / "empty.jpg").write_bytes(b"")
    cases["empty"] = tmp / "empty.jpg"
    cv2.imwrite(str(tmp / "uniform.png"), np.full((120, 160), 128, np.uint8))
    cases["uniform"] = tmp / "uniform.png"
    one_line = np.full((120, 160), 220, np.uint8)
    one_line[58:62, :] = 30  # a crack across the frame: two cells, both touch the border
    cv2.imwrite(str(tmp / "noclosed.png"), one_line)
    cases["no_closed_cell"] = tmp / "noclosed.png"
    cases["too_large"] = huge_png(tmp / "bomb.png")
    return cases


@pytest.mark.parametrize("case", ["missing", "not_an_image", "truncated", "empty", "uniform", "no_closed_cell",
                                  "too_large"])
def test_bad_input_one_line_no_partial_output(case, tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    sys.path.insert(0, os.path.dirname(__file__))
    try:
        path = _bad_inputs(src)[case]
    finally:
        sys.path.pop(0)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    code = run(["measure", str(path), "--json", "--geojson", str(out_dir / "m.geojson"), "--csv",
                str(out_dir / "c.csv"), "--overlay", str(out_dir / "o.png")])
    out, err = capsys.readouterr()
    assert code not in (0, None)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("crackvision: error:"), err
    assert "Traceback" not in err
    assert out == ""
    assert list(out_dir.iterdir()) == []


def test_bad_photo_among_good_ones_still_writes_the_good(photos, tmp_path, capsys):
    code = run(["measure", str(photos / "hex.png"), str(tmp_path / "missing.jpg"), "--csv", str(tmp_path / "c.csv")])
    assert code == 1
    with open(tmp_path / "c.csv", newline="") as fh:
        assert {r["source"] for r in csv.DictReader(fh)} == {str(photos / "hex.png")}
    out, err = capsys.readouterr()
    assert "interior of" in out
    assert len(err.strip().splitlines()) == 1 and "missing.jpg" in err


def test_console_script_exit_code_and_stderr(tmp_path):
    """The installed entry point, in its own process: exit code 1, one stderr line."""
    proc = subprocess.run([sys.executable, "-c", "import sys; from crackvision.cli import main; sys.exit(main())",
                           "measure", str(tmp_path / "nope.png"), "--json"], capture_output=True, text=True)
    assert proc.returncode == 1
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "no such file" in proc.stderr


def test_roi_polygon_limits_the_interior(photos, tmp_path, capsys):
    roi = tmp_path / "roi.geojson"
    roi.write_text(json.dumps({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {},
                   "geometry": {"type": "Polygon", "coordinates": [[[40, 30], [220, 30], [220, 190], [40, 190],
                                                                    [40, 30]]]}}]}))
    assert run(["measure", str(photos / "hex.png"), "--json", "--n-boot", "0", "--roi", str(roi)]) == 0
    d = json.loads(capsys.readouterr().out)
    r = measure(photos / "hex.png", roi=roi, n_boot=0)
    c = r.mosaic.cell_centroids[r.mosaic.interior]
    assert d["cells"] == len(c) > 0
    assert (c[:, 0] > 40).all() and (c[:, 0] < 220).all() and (c[:, 1] > 30).all() and (c[:, 1] < 190).all()
    assert r.mosaic.domain.area <= 180 * 160 + 1e-6


@pytest.mark.parametrize("args, message", [
    (["--geojson", "{tmp}"], "is a folder"),
    (["--geojson", "{tmp}/cells.txt"], "ending in"),
    (["--overlay", "{tmp}/no/such/o.png"], "does not exist"),
    (["--csv", "{tmp}/x.csv", "--overlay", "{tmp}/x.jpg"], "ending in"),
])
def test_output_targets_are_checked_before_work(tmp_path, capsys, args, message):
    from crackvision.cli import main

    photo = Path(__file__).resolve().parents[1] / "sample_images" / "craquelure_nga_crop.png"
    argv = ["measure", str(photo)] + [a.format(tmp=tmp_path) for a in args]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not list(tmp_path.glob("*.csv"))


def test_same_photo_name_twice_is_refused(tmp_path, capsys):
    from crackvision.cli import main

    photo = Path(__file__).resolve().parents[1] / "sample_images" / "craquelure_nga_crop.png"
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        (tmp_path / d / photo.name).write_bytes(photo.read_bytes())
    code = main(["measure", str(tmp_path / "a" / photo.name), str(tmp_path / "b" / photo.name),
                 "--geojson", str(tmp_path / "out.geojson")])
    assert code == 1 and "written twice" in capsys.readouterr().err
