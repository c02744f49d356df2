"""crackvision compare: placement on a trajectory, pairwise tests, bad input."""

import json

import numpy as np
import pytest

from crackvision import InputFileError, ParameterError
from crackvision.cli import main
from crackvision.compare import compare
from crackvision.io import write_mosaic
from crackvision.synth import hexagon_lattice
from sim import gilbert_tessellation, run_simulation
from sim.output import write_run

KW = {"n_boot": 300}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "run"
    r = run_simulation(n_seeds=300, size=100.0, rng=5, snapshot_every=3, max_cycles=60, hausdorff=False)
    write_run(r, out, figures=False)
    return out


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("mosaics")
    hexagons = write_mosaic(hexagon_lattice(domain=(0, 0, 100, 100), side=3.5), d / "hex.geojson")
    gilbert = write_mosaic(gilbert_tessellation(300, size=100.0, rng=123), d / "gilbert.geojson")
    return {"hex": hexagons, "gilbert": gilbert}


def test_run_against_its_own_snapshot_finds_that_cycle(run_dir):
    for k in (3, 9):
        snap = run_dir / "snapshots" / f"cycle_{k:05d}.geojson"
        p = compare(snap, run_dir, measure_kwargs=KW).placements[0]
        assert p["nearest_cycle"] == k
        assert p["chi2"] == pytest.approx(0.0, abs=1e-18)
        assert p["cycle_range"][0] <= k <= p["cycle_range"][1] and p["consistent"]


def test_honeycomb_is_mature_and_gilbert_is_young(run_dir, files):
    c = compare(files["hex"], files["gilbert"], run_dir, measure_kwargs=KW)
    hexp, gilp = c.placements
    # the honeycomb lies beyond the run's last cycle: no maturity placed, the closest point is the end
    assert hexp["position"] == "beyond" and hexp["nearest_T"] is None and hexp["nearest_cycle"] is None
    assert hexp["closest_T"] == hexp["band_T"][1] and hexp["T_range"] is None
    # a Gilbert mosaic of another seed is at the run's start: before it, or placed with a range holding T = 0
    assert gilp["closest_T"] == 0
    assert gilp["position"] == "before" or (gilp["position"] == "within" and gilp["T_range"][0] == 0)
    assert any("seed-to-seed spread unknown" in n for n in gilp["notes"])  # one run: said so
    pair = c.pairs[0]
    assert not pair["consistent"]
    assert all(t["p_value"] < 1e-10 for t in pair["tests"].values())
    assert pair["differences"]["lambda"]["ci"][0] > 0  # honeycomb λ above Gilbert's, significantly


def test_two_renderings_of_one_mosaic_are_consistent(tmp_path):
    from crackvision.render import render_mosaic
    import cv2

    truth = hexagon_lattice(domain=(0, 0, 300, 300), side=14.0, rotation=8.0)
    paths = []
    for seed in (1, 2):
        img, _ = render_mosaic(truth, crack_width=4, blur=1.0, noise=0.04, rng=seed)
        p = tmp_path / f"r{seed}.png"
        cv2.imwrite(str(p), np.clip(img * 255 if img.max() <= 1 else img, 0, 255).astype(np.uint8))
        paths.append(p)
    pair = compare(*paths, measure_kwargs=KW).pairs[0]
    assert pair["consistent"], pair
    for k in ("n", "v", "lambda"):
        lo, hi = pair["differences"][k]["ci"]
        assert lo <= 0 <= hi or abs(pair["differences"][k]["difference"]) < 1e-3


def test_runs_are_compared_by_their_final_mosaics(run_dir):
    c = compare(run_dir, run_dir, measure_kwargs=KW)
    pair = c.pairs[0]
    assert pair["consistent"] and all(d["difference"] == 0 for d in pair["differences"].values())


def test_cli_json_and_plot(run_dir, files, tmp_path, capsys):
    plot = tmp_path / "map.png"
    assert main(["compare", str(files["hex"]), str(run_dir), "--json", "--n-boot", "200", "--plot", str(plot)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["placements"][0]["position"] == "beyond" and d["placements"][0]["nearest_T"] is None
    assert plot.stat().st_size > 10_000


def test_units_must_match(files, tmp_path):
    mm = write_mosaic(hexagon_lattice(domain=(0, 0, 100, 100), side=3.5, units="mm"), tmp_path / "mm.geojson")
    px = write_mosaic(hexagon_lattice(domain=(0, 0, 100, 100), side=3.5, units="px"), tmp_path / "px.geojson")
    with pytest.raises(ParameterError, match="--scale"):
        compare(mm, px, measure_kwargs=KW)
    # a scale converts the pixels (and is applied to the mosaic files too)
    pair = compare(px, px, measure_kwargs={**KW, "scale": "0.5mm"}).pairs[0]
    assert pair["units"] == ["mm", "mm"]


@pytest.mark.parametrize("case", ["missing-trajectory", "corrupt-trajectory", "not-a-run", "no-kind", "missing"])
def test_bad_input_is_one_line(case, run_dir, files, tmp_path, capsys):
    bad = tmp_path / case
    if case == "missing-trajectory":
        bad.mkdir()
        (bad / "run.json").write_text("{}")
    elif case == "corrupt-trajectory":
        bad.mkdir()
        (bad / "trajectory.csv").write_text("cycle,n,v,D,lambda\n0,2,4,x,0.5\n")
        (bad / "final.geojson").write_text("{}")
    elif case == "not-a-run":
        bad.mkdir()
    elif case == "no-kind":
        bad = tmp_path / "notes.txt"
        bad.write_text("hello")
    code = main(["compare", str(files["hex"]), str(bad)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith("crackvision: error: ") and err.count("\n") == 1 and "Traceback" not in err


def test_needs_two_sources(files):
    with pytest.raises(ParameterError, match="at least two"):
        compare(files["hex"])
    with pytest.raises(InputFileError):
        compare(files["hex"], "/no/such/path.png")


# ---------------------------------------------------------------------------
# one resolution for both sides


def test_pair_is_measured_at_the_coarser_relative_resolution(files):
    from crackvision import metrics as M
    from crackvision.io import read_mosaic
    from crackvision.synth import poisson_voronoi

    pv = poisson_voronoi(300, size=100.0, rng=4)
    g = read_mosaic(files["gilbert"])
    s_pv, s_g = (float(np.sqrt(m.cell_areas[m.interior].mean())) for m in (pv, g))
    r_min = 0.15 * s_pv  # the same length in both: relative to the cell size it is coarser on the finer mosaic
    c = compare(pv, files["gilbert"], measure_kwargs={**KW, "r_min": r_min}).pairs[0]
    coarser = max(r_min / s_pv, r_min / s_g)
    assert c["resolution"]["r_min_rel"] == pytest.approx(coarser, rel=0.02)
    # the side with the larger cells was re-measured at the coarser relative resolution
    finer, s, side = (pv, s_pv, "a") if s_pv > s_g else (g, s_g, "b")
    expect = M.compute_metrics(finer, r_min=c["resolution"]["r_min_rel"] * s, n_boot=0)
    assert expect.resolution.merged_nodes > 0
    assert c["differences"]["v"][side] == pytest.approx(expect.v, abs=0.02)


def test_run_is_re_measured_at_the_photo_resolution(run_dir):
    from crackvision import metrics as M
    from crackvision.io import read_mosaic, read_node_history

    initial = read_mosaic(run_dir / "initial.geojson")
    s0 = float(np.sqrt(initial.cell_areas[initial.interior].mean()))
    snap = run_dir / "snapshots" / "cycle_00009.geojson"
    p = compare(snap, run_dir, measure_kwargs={**KW, "r_min": 0.2 * s0}).placements[0]
    r = p["resolution"]["r_min_rel"]
    assert r > 0 and "re-measured at every recorded cycle" in p["resolution"]["how"]
    # the run's cycle 9 re-measured at r gives the same n as the observation (the same mosaic)
    cycles, nodes = read_node_history(run_dir / "nodes.npz")
    m9 = initial.with_nodes(nodes[list(cycles).index(9)])
    s9 = float(np.sqrt(m9.cell_areas[m9.interior].mean()))
    ref = M.compute_metrics(m9, r_min=r * s9, n_boot=0)
    assert p["nearest_cycle"] == 9
    assert p["differences"]["n"]["run"] == pytest.approx(ref.n, abs=1e-12)


def test_a_node_history_with_a_folded_cell_is_a_corrupt_run(run_dir, tmp_path):
    import shutil

    from crackvision.io import read_mosaic, read_node_history, write_node_history

    bad = tmp_path / "run"
    shutil.copytree(run_dir, bad)
    cycles, nodes = read_node_history(bad / "nodes.npz")
    initial = read_mosaic(bad / "initial.geojson")
    # at the last cycle, move one interior cell's first node through the cell, four times as
    # far past its centroid: the cell folds over its neighbours
    last = initial.with_nodes(nodes[-1])
    f = int(np.flatnonzero(last.interior)[0])
    u = int(last.cell(f)[0])
    nodes = nodes.copy()
    nodes[-1, u] = last.cell_centroids[f] + 4 * (last.cell_centroids[f] - last.nodes[u])
    write_node_history(bad / "nodes.npz", cycles, nodes)
    snap = run_dir / "snapshots" / "cycle_00009.geojson"
    s0 = float(np.sqrt(initial.cell_areas[initial.interior].mean()))
    with pytest.raises(InputFileError, match=f"cycle {int(cycles[-1])} is not valid.*corrupt"):
        compare(snap, bad, measure_kwargs={**KW, "r_min": 0.2 * s0})


def test_compare_refuses_sources_that_are_not_paths_or_mosaics():
    with pytest.raises(ParameterError, match="source 1"):
        compare(1, 2)


def test_a_honeycomb_at_full_and_half_size_agrees_on_d_within_its_localisation(tmp_path):
    """One rendered honeycomb (true D = 1; sides 24 px, 12 px at half size) at full and half size: the half
    size's nodes are placed less well, so its D is lower by more than the bootstrap interval of the
    difference allows; the difference's interval widened by each side's range D..D_upper (node errors only
    lower D) holds 0, and so does λ's, widened by its ranges λ..lambda_upper."""
    import cv2

    from crackvision.render import render_mosaic

    img, _ = render_mosaic(hexagon_lattice(domain=(0, 0, 480, 420), side=24.0), crack_width=4, blur=0.7,
                           noise=0.02, rng=1)
    img = np.clip(img * 255 if img.max() <= 1 else img, 0, 255).astype(np.uint8)
    full, half = tmp_path / "full.png", tmp_path / "half.png"
    cv2.imwrite(str(full), img)
    cv2.imwrite(str(half), cv2.resize(img, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA))
    diffs = compare(half, full, measure_kwargs=KW).pairs[0]["differences"]
    lam = diffs["lambda"]
    assert abs(lam["z"]) > 1.96 and lam["ci"][0] <= 0 <= lam["ci"][1] and all(x > 0 for x in lam["localisation"])
    d = diffs["D"]
    la, lb = d["localisation"]
    assert la > 0 and lb > 0                                # both sizes tell their nodes' error
    s = (d["ci"][1] - la - d["ci"][0] - lb) / 2            # z · sqrt(se_a² + se_b²)
    assert abs(d["difference"]) > s                        # the bootstrap interval alone misses 0
    assert d["ci"][0] <= 0 <= d["ci"][1]


def test_d_lowered_by_node_errors_is_matched_by_its_range(run_dir):
    """A run's own snapshot with its D lowered by 0.05 (as node errors would) no longer matches its cycle
    on D; given the range up to D_upper = its true D + 0.01, D counts as no difference and the cycle is
    found again with χ² = 0."""
    import dataclasses

    from crackvision.compare import load_source, place_on_trajectory

    k = 9
    obs = load_source(run_dir / "snapshots" / f"cycle_{k:05d}.geojson", measure_kwargs=KW)
    traj = load_source(run_dir, measure_kwargs=KW)
    D = obs.values["D"]
    lowered = dataclasses.replace(obs, values={**obs.values, "D": D - 0.05, "D_upper": D - 0.05})
    p = place_on_trajectory(lowered, traj)
    assert p["differences"]["D"]["difference"] < -0.01 and p["chi2"] > 1.0
    ranged = dataclasses.replace(obs, values={**obs.values, "D": D - 0.05, "D_upper": D + 0.01, "node_sigma": 0.1})
    p = place_on_trajectory(ranged, traj)
    assert p["nearest_cycle"] == k and p["chi2"] == pytest.approx(0.0, abs=1e-18)
    assert p["differences"]["D"]["difference"] == 0.0
    assert p["uncertainty"]["per_metric"]["D"]["localisation"] == pytest.approx(0.06)
    assert any("D is matched by the range" in n for n in p["notes"])
    short = dataclasses.replace(obs, values={**obs.values, "D": D - 0.05, "D_upper": D - 0.01, "node_sigma": 0.1})
    d = place_on_trajectory(short, traj)["differences"]["D"]   # the range starts at D and ends at D_upper
    assert d["observation"] == D - 0.05
    assert d["difference"] == pytest.approx(D - 0.05 - d["run"] if d["run"] <= D - 0.05 else
                                            min(D - 0.01 - d["run"], 0.0))
