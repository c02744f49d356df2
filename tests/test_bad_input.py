"""Bad input on the command line (issue 14): nothing overwritten, one stderr line, exit codes that say what happened.

Exit codes: 0 success; 1 bad input or parameters, or some of several photos could not be
measured; 2 a usage error (the command line contradicts itself, e.g. an output onto an input).
"""

from __future__ import annotations

import csv
import json
import os
import subprocess

import cv2
import pytest
from pathlib import Path

from cli_helpers import run, one_error_line, console as _console, feature_collection, unit_squares
from crackvision.io import write_mosaic
from crackvision.render import render_mosaic
from crackvision.synth import hexagon_lattice, square_lattice


def snapshot(folder):
    """Every entry of `folder`: its bytes, or where a symlink points."""
    return {p.name: ("link", os.readlink(p)) if p.is_symlink() else p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def photo_png(tmp_path_factory):
    img, _ = render_mosaic(hexagon_lattice(domain=(0, 0, 200, 160), side=20.0), crack_width=3, rng=0)
    path = tmp_path_factory.mktemp("photo") / "hex.png"
    cv2.imwrite(str(path), img)
    return path


# ---------------------------------------------------------------- 1. an output onto an input


def _collision(case, tmp, photo_png):
    """(argv, the input, the output) of one command line that would write onto its own input."""
    p = tmp / "p.png"
    p.write_bytes(photo_png.read_bytes())
    cells = tmp / "cells.geojson"
    cells.write_text(json.dumps(feature_collection(unit_squares(4))))
    if case == "overlay-same":
        return ["measure", p, "--overlay", p], p, p
    if case == "overlay-dot-slash":
        return ["measure", "p.png", "--overlay", "./p.png"], "p.png", "./p.png"
    if case == "overlay-symlink":
        (tmp / "link.png").symlink_to(p)
        return ["measure", p, "--overlay", tmp / "link.png"], p, tmp / "link.png"
    if case == "overlay-onto-roi":
        mask = tmp / "mask.png"
        cv2.imwrite(str(mask), 255 * (cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) >= 0).astype("uint8"))
        return ["measure", p, "--roi", mask, "--overlay", mask], mask, mask
    if case == "geojson-same":
        return ["measure", cells, "--geojson", cells], cells, cells
    if case == "geojson-second-of-several":
        # with several inputs --geojson out.geojson writes out-<stem>.geojson: here onto the second input
        other = tmp / "out-cells.geojson"
        other.write_text(cells.read_text())
        return ["measure", other, cells, "--geojson", tmp / "out.geojson"], other, tmp / "out-cells.geojson"
    if case == "csv-symlink":
        (tmp / "cells.csv").symlink_to(cells)
        return ["measure", cells, "--csv", tmp / "cells.csv"], cells, tmp / "cells.csv"
    if case == "compare-plot":
        return ["compare", p, cells, "--plot", p, "--n-boot", "20"], p, p
    if case == "simulate-out":
        return ["simulate", "--from", cells, "--out", cells, "-q"], cells, cells
    raise AssertionError(case)


@pytest.mark.parametrize("case", ["overlay-same", "overlay-dot-slash", "overlay-symlink", "overlay-onto-roi",
                                  "geojson-same", "geojson-second-of-several", "csv-symlink", "compare-plot",
                                  "simulate-out"])
def test_output_onto_an_input_is_refused(case, tmp_path, photo_png, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv, source, target = _collision(case, tmp_path, photo_png)
    before = snapshot(tmp_path)
    assert run(argv) == 2
    out, err = capsys.readouterr()
    line = one_error_line(err, f"crackvision {argv[0]}: error: ")
    assert str(Path(source)) in line and str(Path(target)) in line and "another" in line
    assert out == ""
    assert snapshot(tmp_path) == before


# ---------------------------------------------------------------- 3. units applied twice


@pytest.fixture()
def mosaic_files(tmp_path):
    return {u: write_mosaic(hexagon_lattice(domain=(0, 0, 100, 100), side=8.0, units=u), tmp_path / f"{u}.geojson")
            for u in ("mm", "px")}


def test_measure_does_not_rescale_a_file_in_physical_units(mosaic_files, capsys):
    assert run(["measure", mosaic_files["mm"], "--scale", "2um", "--n-boot", "0"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert str(mosaic_files["mm"]) in line and "mm" in line.replace(str(mosaic_files["mm"]), "") and "um" in line
    assert out == ""


def test_measure_scales_a_file_in_pixels(mosaic_files, capsys):
    assert run(["measure", mosaic_files["px"], "--json", "--n-boot", "0"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert run(["measure", mosaic_files["px"], "--scale", "0.05mm", "--json", "--n-boot", "0"]) == 0
    scaled = json.loads(capsys.readouterr().out)
    assert (plain["units"], scaled["units"]) == ("px", "mm")
    assert scaled["crack_length"] == pytest.approx(0.05 * plain["crack_length"], rel=1e-12)
    assert scaled["lambda"] == pytest.approx(plain["lambda"], rel=1e-12)


def test_compare_does_not_rescale_a_file_in_physical_units(mosaic_files, capsys):
    code = run(["compare", mosaic_files["px"], mosaic_files["mm"], "--scale", "0.05mm", "--n-boot", "20"])
    out, err = capsys.readouterr()
    assert code == 1
    line = one_error_line(err)
    assert str(mosaic_files["mm"]) in line and "0.05mm" in line
    assert out == ""


# ---------------------------------------------------------------- 4. no traceback outside measure


def _crafted(case, tmp):
    grid = feature_collection(unit_squares(4))
    if case == "deeply-nested":
        text = "[" * 100_000 + "]" * 100_000
    elif case == "coordinate-1e400":  # an integer of 401 digits: JSON reads it, float() overflows
        text = json.dumps(grid).replace("[0, 0]", "[1" + "0" * 400 + ", 0]", 1)
    elif case == "bow-tie":  # a self-touching ring next to a triangle: GEOS's TopologyException
        text = json.dumps(feature_collection([[[0, 0], [0, 1], [1, 0]], [[0, 2], [0, 3], [0, 0], [1, 0]]]))
    else:
        raise AssertionError(case)
    path = tmp / f"{case}.geojson"
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", ["deeply-nested", "coordinate-1e400", "bow-tie"])
@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_crafted_mosaic_file_is_one_line(command, case, tmp_path, capsys):
    bad = _crafted(case, tmp_path)
    if command == "simulate":
        argv = ["simulate", "--from", bad, "--out", tmp_path / "run", "-q", "--max-cycles", "2"]
    else:
        good = tmp_path / "grid.geojson"
        good.write_text(json.dumps(feature_collection(unit_squares(4))))
        argv = ["compare", good, bad, "--n-boot", "20"]
    assert run(argv) == 1
    out, err = capsys.readouterr()
    assert str(bad) in one_error_line(err)
    assert out == "" and not (tmp_path / "run").exists()


def test_simulate_huge_size_is_one_line(tmp_path):
    # in its own process: under pytest's filters scipy's overflow warning would be the error instead
    proc = _console(["simulate", "--size", "1e300", "--seeds", "10", "--out", tmp_path / "run", "-q",
                     "--max-cycles", "2"], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "size" in one_error_line(proc.stderr) and "1e+300" in one_error_line(proc.stderr)
    assert proc.stdout == "" and not (tmp_path / "run").exists()


# ---------------------------------------------------------------- 9. no extra stderr lines


@pytest.mark.parametrize("command", ["measure", "compare"])
def test_nan_coordinate_is_one_line_without_a_warning(command, tmp_path):
    nan = tmp_path / "nan.geojson"
    nan.write_text(json.dumps(feature_collection(unit_squares(3))).replace("[1, 1]", "[NaN, 1]", 1))
    args = [command, nan] + ([nan, "--n-boot", "20"] if command == "compare" else ["--n-boot", "0"])
    proc = _console(args, capture_output=True, text=True)
    assert proc.returncode == 1
    assert str(nan) in one_error_line(proc.stderr)
    assert "Warning" not in proc.stderr


def test_closed_stdout_is_quiet(tmp_path):
    """`crackvision measure ... --json | head -c 100`: the reader went away, which is not an error."""
    cells = tmp_path / "cells.geojson"
    write_mosaic(square_lattice(30, 30), cells)
    read_end, write_end = os.pipe()
    os.close(read_end)  # no reader at all: the first write fails with EPIPE, every time
    try:
        proc = _console(["measure", cells, "--json", "--n-boot", "0"], stdout=write_end, stderr=subprocess.PIPE,
                        text=True)
    finally:
        os.close(write_end)
    assert proc.stderr == ""
    assert proc.returncode == 0


# ---------------------------------------------------------------- 11. several photos, one bad


@pytest.fixture()
def good_and_bad(tmp_path):
    good = tmp_path / "good.geojson"
    good.write_text(json.dumps(feature_collection(unit_squares(4))))
    bad = tmp_path / "bad.png"
    bad.write_text("not an image\n")
    out = tmp_path / "out"
    out.mkdir()
    return good, bad, out


def test_several_photos_one_bad_json(good_and_bad, capsys):
    good, bad, out = good_and_bad
    code = run(["measure", good, bad, "--json", "--n-boot", "0", "--geojson", out / "m.geojson",
                "--csv", out / "cells.csv"])
    stdout, err = capsys.readouterr()
    assert code == 1
    assert str(bad) in one_error_line(err)
    data = json.loads(stdout)
    assert [d["source"] for d in data] == [str(good)]
    assert (data[0]["n"], data[0]["v"], data[0]["cells"]) == (4.0, 4.0, 4)
    assert sorted(p.name for p in out.iterdir()) == ["cells.csv", "m-good.geojson"]  # no temporary file left
    with open(out / "cells.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 16 and {r["source"] for r in rows} == {str(good)}
    assert run(["measure", out / "m-good.geojson", "--json", "--n-boot", "0"]) == 0
    assert json.loads(capsys.readouterr().out)["cells"] == 4


def test_several_photos_one_bad_table(good_and_bad, capsys):
    good, bad, _ = good_and_bad
    code = run(["measure", bad, good, "--n-boot", "0"])
    stdout, err = capsys.readouterr()
    assert code == 1
    assert str(bad) in one_error_line(err)
    assert stdout.startswith(f"{good}  (mosaic file") and "interior of 16" in stdout


def test_several_photos_all_bad(good_and_bad, capsys):
    _, bad, out = good_and_bad
    code = run(["measure", bad, out / "missing.png", "--json", "--csv", out / "cells.csv"])
    stdout, err = capsys.readouterr()
    assert code == 1
    lines = err.splitlines()
    assert len(lines) == 2 and all(ln.startswith("crackvision: error: ") for ln in lines)
    assert stdout == "" and list(out.iterdir()) == []
