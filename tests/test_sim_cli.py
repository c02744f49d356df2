"""`crackvision simulate`: the run directory, --from a file, errors on one line."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from crackvision.cli import main
from crackvision.io import read_mosaic, write_mosaic
from sim.gilbert import gilbert_tessellation
from sim.run import TRAJECTORY_COLUMNS


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_simulate_writes_a_complete_run_directory(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "--seeds", "40", "--size", "20", "--rng-seed", "3", "--tol", "1e-2", "--max-cycles",
                 "200", "--snapshot-every", "10", "--animate", "--out", str(out), "--quiet"])
    assert code == 0
    assert "converged after" in capsys.readouterr().out
    for name in ("trajectory.csv", "run.json", "initial.geojson", "final.geojson", "nodes.npz", "mosaics.png",
                 "angles.png", "metrics.png", "trajectory.png", "energy.png", "evolution.gif"):
        assert (out / name).is_file(), name
    run = json.loads((out / "run.json").read_text())
    p = run["parameters"]
    assert (p["a"], p["b"], p["N"], p["kappa"], p["n_seeds"], p["size"], p["rng_seed"]) == (0.05, 1.2, 25, 1.0, 40,
                                                                                           20.0, 3)
    assert run["converged"] is True and set(run["fits"]) == {"E", "epsilon", "epsilon_hat"}
    for fit in run["fits"].values():
        assert set(fit) >= {"alpha", "beta", "r2", "n_points", "first_cycle", "last_cycle", "cycles"}
        assert (fit["first_cycle"], fit["last_cycle"]) == (0, run["n_cycles"]) and fit["n_points"] == len(fit["cycles"])
    assert (p["gamma"], p["eta"]) == (0.0, 1.0)
    assert p["version"]
    rows = _read_csv(out / "trajectory.csv")
    assert len(rows) == run["n_cycles"] + 1
    assert list(rows[0])[: len(TRAJECTORY_COLUMNS)] == list(TRAJECTORY_COLUMNS)
    assert [int(r["cycle"]) for r in rows] == list(range(run["n_cycles"] + 1))
    final = read_mosaic(out / "final.geojson")
    assert np.isclose(final.cell_areas.sum(), 400.0, rtol=1e-12)
    assert float(rows[-1]["lambda"]) > float(rows[0]["lambda"])
    snaps = sorted(p.name for p in (out / "snapshots").iterdir())
    assert snaps[0] == "cycle_00010.geojson"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary directory left


def test_simulate_from_a_mosaic_file(tmp_path, capsys):
    start = gilbert_tessellation(30, size=10.0, rng=1)
    src = write_mosaic(start, tmp_path / "start.npz")
    out = tmp_path / "run"
    assert main(["simulate", "--from", str(src), "--max-cycles", "5", "--tol", "0", "--no-hausdorff",
                 "--out", str(out), "-q"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["parameters"]["source"] == str(src) and run["parameters"]["rng_seed"] is None
    assert run["n_cycles"] == 5 and run["converged"] is False and run["stop_reason"] == "max_cycles"
    np.testing.assert_array_equal(read_mosaic(out / "initial.geojson").nodes, start.nodes)


def test_simulate_from_a_photo(tmp_path):
    from PIL import Image

    from crackvision.render import render_mosaic
    from crackvision.synth import poisson_voronoi

    img, _ = render_mosaic(poisson_voronoi(30, size=(160, 120), rng=2), crack_width=3)
    Image.fromarray(img).save(tmp_path / "mud.png")
    out = tmp_path / "run"
    assert main(["simulate", "--from", str(tmp_path / "mud.png"), "--max-cycles", "3", "--no-hausdorff",
                 "--out", str(out), "-q"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert "photo" in run["parameters"]["source"] and run["n_cycles"] >= 1
    # the photo's frame is the domain: area is conserved through the cycles
    final = read_mosaic(out / "final.geojson")
    assert np.isclose(final.cell_areas.sum(), final.domain.area, rtol=1e-9)


@pytest.mark.parametrize(
    "args, words",
    [(["--a", "1.5"], "a = 1.5 must be smaller than b = 1.2"), (["--b", "1"], "b = 1.0 must be greater than 1"),
     (["--N", "0"], "N = 0 must be at least 1"), (["--kappa", "5"], "kappa = 5 is beyond the stable bound"),
     (["--seeds", "1"], "seeds (M) must be at least 2"), (["--size", "-2"], "size (L) must be"),
     (["--from", "missing.geojson"], "no such file")],
)
def test_bad_parameters_fail_with_one_line(tmp_path, capsys, args, words):
    assert main(["simulate", "--out", str(tmp_path / "run"), "-q", *args]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("crackvision: error: ") and words in err
    assert not (tmp_path / "run").exists()


def test_refuses_to_overwrite_a_run(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["simulate", "--seeds", "20", "--size", "5", "--max-cycles", "2", "--out", str(out), "-q"]) == 1
    assert "already exists and is not empty" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"


def test_an_inverted_cell_writes_the_planar_part_and_fails(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--kappa", "2.2", "--rng-seed", "1", "--no-hausdorff", "--out", str(out), "-q"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "turned inside out" in err and f"was written to {out}" in err
    run = json.loads((out / "run.json").read_text())
    assert run["stop_reason"] == "inverted" and run["converged"] is False and "kappa = 2.2" in run["error"]
    read_mosaic(out / "final.geojson").validate()
