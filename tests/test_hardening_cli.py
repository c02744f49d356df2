"""Bad input on the command line, issue 14 (CLI side): what tests/test_bad_input.py does not cover.

Every case checks what a user sees against an expectation set by hand: the exit code,
stderr exactly one line that names the problem (never a traceback or a library's
warning), stdout empty on failure, and the files on disk unchanged byte for byte.
docs/bad-input.md lists these cases.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cli_helpers import run, one_error_line, console as _console, feature_collection, unit_squares
from crackvision.io import write_mosaic
from crackvision.mosaic import Mosaic
from crackvision.synth import square_lattice


def snapshot(folder):
    """Every file under `folder` (relative path -> bytes)."""
    return {os.path.relpath(os.path.join(d, f), folder): Path(d, f).read_bytes()
            for d, _, files in os.walk(folder) for f in files}


def write_squares(path, k):
    path.write_text(json.dumps(feature_collection(unit_squares(k))))
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A small simulation run directory, figures included, as `crackvision simulate` writes it."""
    from sim.output import write_run
    from sim.run import run_simulation

    result = run_simulation(n_seeds=20, size=10.0, rng=4, max_cycles=3, hausdorff=False, raise_on_inversion=False)
    return write_run(result, tmp_path_factory.mktemp("runs") / "run")


# ---------------------------------------------------------------- 1. nothing written into an input


def test_plot_inside_an_input_run_directory_is_refused(run_dir, tmp_path, capsys):
    cells = write_squares(tmp_path / "cells.geojson", 4)
    target = run_dir / "trajectory.png"  # one of the run's own figures
    before = snapshot(run_dir)
    assert run(["compare", cells, run_dir, "--plot", target, "--n-boot", "20"]) == 2
    out, err = capsys.readouterr()
    line = one_error_line(err, "crackvision compare: error: ")
    assert str(target) in line and str(run_dir) in line
    assert out == ""
    assert snapshot(run_dir) == before


# ---------------------------------------------------------------- 3. units


def test_one_cell_table_never_mixes_units(tmp_path, capsys):
    mm = write_mosaic(square_lattice(4, 4, units="mm"), tmp_path / "mm.geojson")
    px = write_mosaic(square_lattice(4, 4, units="px"), tmp_path / "px.geojson")
    table = tmp_path / "cells.csv"
    assert run(["measure", mm, px, "--csv", table, "--n-boot", "0"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert str(mm) in line and str(px) in line and " mm " in line and " px" in line
    assert out == "" and not table.exists()


# ---------------------------------------------------------------- 4. one error boundary for compare and simulate


def test_compare_names_the_mosaic_file_that_fails(tmp_path, capsys):
    good = write_squares(tmp_path / "good.geojson", 4)
    border_only = write_squares(tmp_path / "border.geojson", 2)  # 2 x 2: every cell touches the boundary
    assert run(["compare", good, border_only, "--n-boot", "20"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert str(border_only) in line and "interior cell" in line
    assert out == ""


def test_simulate_from_a_mosaic_without_interior_cells_is_refused(tmp_path, capsys):
    border_only = write_squares(tmp_path / "border.geojson", 2)
    assert run(["simulate", "--from", border_only, "--out", tmp_path / "run", "-q", "--max-cycles", "2"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert str(border_only) in line and "interior cell" in line
    assert out == "" and not (tmp_path / "run").exists()


@pytest.mark.parametrize("option", ["--gamma", "--eta"])
def test_simulate_non_finite_energy_coefficient_is_refused(option, tmp_path, capsys):
    assert run(["simulate", option, "nan", "--seeds", "10", "--out", tmp_path / "run", "-q",
                "--max-cycles", "2"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert option.lstrip("-") in line and "finite" in line and "report" not in line
    assert out == "" and not (tmp_path / "run").exists()


def test_simulate_huge_size_is_refused_at_the_door(tmp_path, capsys):
    assert run(["simulate", "--size", "1e300", "--seeds", "10", "--out", tmp_path / "run", "-q",
                "--max-cycles", "2"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert "size (L) = 1e+300" in line and "report" not in line
    assert out == "" and not (tmp_path / "run").exists()


def test_simulate_out_of_memory_does_not_blame_the_image_preset(tmp_path, capsys, monkeypatch):
    import sim.run

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(sim.run, "run_simulation", exhausted)
    assert run(["simulate", "--seeds", "10", "--out", tmp_path / "run", "-q", "--max-cycles", "2"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert "memory" in line and "simulate" in line and "preset" not in line and "image" not in line
    assert out == "" and not (tmp_path / "run").exists()


# ---------------------------------------------------------------- 6. a work estimate before long work


def test_a_huge_simulation_is_refused_at_once_with_the_limits_to_raise(tmp_path):
    proc = _console(["simulate", "--seeds", "1000000", "--out", tmp_path / "run", "-q"], timeout=60)
    assert proc.returncode == 1
    line = one_error_line(proc.stderr)
    assert "1000001 cells" in line and "--max-minutes" in line and "--max-memory" in line
    assert proc.stdout == "" and not (tmp_path / "run").exists()


def test_the_work_limit_is_stated_and_can_be_raised(tmp_path, capsys):
    args = ["simulate", "--seeds", "20", "--size", "10", "--rng-seed", "4", "--max-cycles", "3", "-q",
            "--no-hausdorff"]
    assert run(args + ["--out", tmp_path / "refused", "--max-minutes", "1e-4"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert "21 cells" in line and "3 cycles" in line and "--max-minutes 0.0001" in line
    assert "--max-memory" not in line  # within that limit
    assert out == "" and not (tmp_path / "refused").exists()
    assert run(args + ["--out", tmp_path / "raised", "--max-minutes", "1"]) == 0
    assert capsys.readouterr().err == "" and (tmp_path / "raised" / "run.json").is_file()


@pytest.mark.parametrize("option", ["--max-minutes", "--max-memory"])
@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_work_limits_must_be_positive(option, value, tmp_path, capsys):
    assert run(["simulate", "--seeds", "10", "--out", tmp_path / "run", "-q", option, value]) == 1
    assert option in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "run").exists()


def test_work_estimate_counts_every_cycle_and_the_default_run_is_allowed():
    from crackvision.cli import DEFAULT_MAX_MEMORY_GB, DEFAULT_MAX_MINUTES
    from sim.run import estimate_work

    paper = estimate_work(n_seeds=120)
    assert (paper.cells, paper.nodes, paper.cycles) == (121, 244, 1000)
    assert paper.seconds < 60 * DEFAULT_MAX_MINUTES and paper.bytes < 1e9 * DEFAULT_MAX_MEMORY_GB
    # twice the cycles, at least twice the cycles' cost; d_H off, cheaper
    assert estimate_work(n_seeds=120, max_cycles=2000).seconds > 1.9 * paper.seconds
    assert estimate_work(n_seeds=120, hausdorff=False).seconds < paper.seconds
    # the node positions of every recorded cycle are kept: 16 bytes a node a cycle at least
    huge = estimate_work(n_seeds=10**6)
    assert huge.bytes > 16 * huge.nodes * 1000 and huge.seconds > 3600
    m = Mosaic.from_polygons(unit_squares(5))
    assert estimate_work(m, max_cycles=10).cells == 25


# ---------------------------------------------------------------- 8. messages that name the real problem


def test_one_straight_crack_on_a_plain_image_is_not_called_uniform(tmp_path, capsys):
    # a single dark line covers under 1 % of the pixels: it is contrast, but it closes no cell
    import cv2

    g = np.full((300, 300), 200, np.uint8)
    g[150:152, :] = 30
    path = tmp_path / "line.png"
    cv2.imwrite(str(path), g)
    assert run(["measure", path]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "no contrast" not in line and "cannot close cells" in line


def test_negative_max_pixels_names_the_option(tmp_path, capsys):
    cells = write_squares(tmp_path / "cells.geojson", 4)
    assert run(["measure", cells, "--max-pixels", "-5"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "max_pixels" in line and "-5" in line and "-0" not in line


@pytest.mark.parametrize("command", ["measure", "compare"])
def test_huge_n_boot_is_refused_at_the_door_not_out_of_memory(command, tmp_path, capsys):
    a, b = write_squares(tmp_path / "a.geojson", 4), write_squares(tmp_path / "b.geojson", 5)
    args = [command, a] + ([b] if command == "compare" else []) + ["--n-boot", str(10**12)]
    assert run(args) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert "n_boot" in line and "1000000" in line and "memory" not in line and "preset" not in line
    assert out == ""


def test_crafted_npz_header_is_not_blamed_on_the_image_preset(tmp_path, capsys):
    good = write_mosaic(square_lattice(3, 3), tmp_path / "good.npz")
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(bomb, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            if name == "nodes.npy":  # declares 10^12 elements, holds a few bytes
                header = io.BytesIO()
                np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                              "shape": (500_000_000_000, 2)})
                data = header.getvalue() + bytes(64)
            dst.writestr(name, data)
    assert run(["measure", bomb, "--n-boot", "0"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert str(bomb) in line and "preset" not in line and "image" not in line
    assert out == ""


def test_a_misspelt_option_is_refused_for_mosaic_files_too_with_one_line(tmp_path, capsys):
    a, b = write_squares(tmp_path / "a.geojson", 4), write_squares(tmp_path / "b.geojson", 4)
    assert run(["measure", a, b, "--preset", "balancd", "--n-boot", "0"]) == 1
    out, err = capsys.readouterr()
    assert "preset" in one_error_line(err) and "balancd" in err  # one line, not one per file
    assert out == ""


def test_a_region_of_interest_is_not_silently_ignored_for_a_mosaic_file(tmp_path, capsys):
    cells = write_squares(tmp_path / "cells.geojson", 4)
    region = write_squares(tmp_path / "region.geojson", 1)
    assert run(["measure", cells, "--roi", region, "--n-boot", "0"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert str(cells) in line and "roi" in line and "photos" in line
    assert out == ""


def test_a_single_mosaic_file_error_names_the_file(tmp_path, capsys):
    border_only = write_squares(tmp_path / "border.geojson", 2)
    assert run(["measure", border_only, "--n-boot", "0"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert str(border_only) in line and "image" not in line


# ---------------------------------------------------------------- 9. library warnings never reach stderr


def test_nan_coordinate_is_the_package_message_even_when_warnings_are_errors(tmp_path, capsys):
    """In-process under pytest's filterwarnings=error: shapely's RuntimeWarning is not the message."""
    nan = tmp_path / "nan.geojson"
    nan.write_text(json.dumps(feature_collection(unit_squares(3))).replace("[1, 1]", "[NaN, 1]", 1))
    assert run(["measure", nan, "--n-boot", "0"]) == 1
    out, err = capsys.readouterr()
    line = one_error_line(err)
    assert str(nan) in line and "RuntimeWarning" not in line
    assert out == ""


# ---------------------------------------------------------------- 11. several photos, one bad, with overlays


def test_several_photos_one_bad_overlays_of_the_good_ones_are_written(tmp_path, capsys):
    """Passes on the code before issue 14's CLI work too: it pins the overlay mode, which test_bad_input lacks."""
    import cv2

    from crackvision.render import render_mosaic

    img, _ = render_mosaic(square_lattice(6, 5, side=30.0), crack_width=3, rng=0)
    good = tmp_path / "good.png"
    cv2.imwrite(str(good), img)
    plain = tmp_path / "plain.png"
    cv2.imwrite(str(plain), np.full((120, 120), 200, np.uint8))  # decodes, but shows no crack
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    code = run(["measure", plain, good, "--n-boot", "0", "--overlay", out_dir / "ov.png", "--json"])
    stdout, err = capsys.readouterr()
    assert code == 1
    assert str(plain) in one_error_line(err)
    assert [d["source"] for d in json.loads(stdout)] == [str(good)]
    assert sorted(p.name for p in out_dir.iterdir()) == ["ov-good.png"]
    drawn = cv2.imread(str(out_dir / "ov-good.png"))
    # the good photo's overlay (the figure is the photo's aspect plus the legend's rows under it)
    from crackvision.measure import measure
    from crackvision.overlay import overlay_png

    expected = cv2.imdecode(np.frombuffer(overlay_png(measure(str(good), n_boot=0, keep_image=True)), np.uint8),
                            cv2.IMREAD_COLOR)
    assert drawn is not None and np.array_equal(drawn, expected)
