"""compare against an ensemble (issue 17): placement over maturity time T with the seed-to-seed spread,
systematics, off-trajectory positions, the plot."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from cli_helpers import run
from crackvision.compare import Observation, Trajectory, compare, place_on_trajectory
from crackvision.io import write_mosaic
from crackvision.synth import hexagon_lattice
from sim import gilbert_tessellation
from sim.ensemble import run_ensemble

KW = {"n_boot": 200}
SEEDS = list(range(40, 45))


@pytest.fixture(scope="module")
def ens(tmp_path_factory):
    """5 Gilbert runs of 40 seeds in a box of 100, 12 cycles, a snapshot every 2 cycles."""
    out = tmp_path_factory.mktemp("cmpens") / "ens"
    run_ensemble(out, ensemble=len(SEEDS), rng_seed=SEEDS[0], n_seeds=40, size=100.0, max_cycles=12,
                 snapshot_every=2, hausdorff=False, figures=False)
    return out


def _member_rows(ens, seed) -> list:
    with open(ens / "members" / f"seed-{seed}" / "trajectory.csv", newline="") as f:
        return list(csv.DictReader(f))


def _time(row) -> float:
    return float(row["T"]) if "T" in row else float(row["cycle"])


def test_a_members_own_snapshot_is_placed_at_its_T(ens):
    seed, cycle = SEEDS[1], 2
    snap = ens / "members" / f"seed-{seed}" / "snapshots" / f"cycle_{cycle:05d}.geojson"
    p = compare(snap, ens, measure_kwargs=KW).placements[0]
    t_snap = _time(_member_rows(ens, seed)[cycle])
    assert p["position"] == "within" and p["runs"] == len(SEEDS) and p["kind"] == "ensemble"
    assert p["T_range"][0] <= t_snap <= p["T_range"][1]
    assert p["T_range"][1] < p["band_T"][1]  # the range says something: it does not reach the band's end
    # chi2 at the nearest T, by hand from the members' trajectory.csv files (all members share the cycles' T)
    rows = {s: _member_rows(ens, s) for s in SEEDS}
    c = next(i for i, r in enumerate(rows[seed]) if _time(r) == pytest.approx(p["nearest_T"], rel=1e-12, abs=1e-12))
    chi2 = 0.0
    for k in ("n", "v", "D", "lambda"):
        x = np.array([float(rows[s][c][k]) for s in SEEDS])
        u = p["uncertainty"]["per_metric"][k]
        assert u["sd_seed"] == pytest.approx(np.std(x, ddof=1), rel=1e-9)
        assert p["differences"][k]["run"] == pytest.approx(x.mean(), rel=1e-12)
        chi2 += (p["differences"][k]["observation"] - x.mean()) ** 2 / (u["se_obs"] ** 2 + np.var(x, ddof=1))
    assert p["chi2"] == pytest.approx(chi2, rel=1e-9)


def test_honeycomb_is_beyond_a_gilbert_ensemble_with_null_maturity_in_json(ens, tmp_path, capsys):
    hexagons = write_mosaic(hexagon_lattice(domain=(0, 0, 100, 100), side=6.0), tmp_path / "hex.geojson")
    assert run(["compare", str(hexagons), str(ens), "--json", "--n-boot", "200"]) == 0
    p = json.loads(capsys.readouterr().out)["placements"][0]
    assert p["position"] == "beyond"
    assert p["nearest_T"] is None and p["T_range"] is None and p["nearest_cycle"] is None
    assert p["closest_T"] == p["band_T"][1]
    assert run(["compare", str(hexagons), str(ens)]) == 0
    text = capsys.readouterr().out
    assert "beyond: NO maturity placed" in text and "within" not in text
    assert run(["compare", str(hexagons), str(ens), "--json", "--n-boot", "200", "--systematics"]) == 0
    p = json.loads(capsys.readouterr().out)["placements"][0]
    assert p["systematics"] and p["position"] == p["without_systematics"]["position"] == "beyond"
    assert p["nearest_T"] is None and p["without_systematics"]["nearest_T"] is None


def test_gilbert_mosaic_of_another_seed_is_before_or_at_the_start(ens, tmp_path):
    gilbert = write_mosaic(gilbert_tessellation(40, size=100.0, rng=999), tmp_path / "gilbert.geojson")
    p = compare(gilbert, ens, measure_kwargs=KW).placements[0]
    assert p["closest_T"] == p["band_T"][0] == 0
    assert p["position"] == "before" or (p["position"] == "within" and p["T_range"][0] == 0)
    # the first cycle moves n from about 2.0 to 2.7, many sigma: the placement says the band is coarse there
    assert any("jumps by" in n and "between" in n for n in p["notes"])


def test_systematics_widen_the_range_by_the_spread_over_tau(ens):
    from crackvision.metrics import compute_metrics
    from crackvision.io import read_mosaic

    snap = ens / "members" / f"seed-{SEEDS[2]}" / "snapshots" / "cycle_00004.geojson"
    plain = compare(snap, ens, measure_kwargs=KW).placements[0]
    wide = compare(snap, ens, measure_kwargs=KW, systematics=True).placements[0]
    assert plain["position"] == wide["position"] == "within"
    assert wide["T_range"][0] <= plain["T_range"][0] and wide["T_range"][1] >= plain["T_range"][1]
    assert wide["without_systematics"]["T_range"] == plain["T_range"]
    assert any("only tau varies" in n for n in wide["notes"])  # a mosaic file: no preset
    # the systematic of v is half its range over tau = 5, 10, 15 degrees, measured independently
    m = read_mosaic(snap)
    v = [compute_metrics(m, tau=t, n_boot=0).v for t in (5.0, 10.0, 15.0)]
    assert max(v) > min(v)
    assert wide["uncertainty"]["per_metric"]["v"]["sys"] == pytest.approx((max(v) - min(v)) / 2, rel=1e-9)
    assert plain["uncertainty"]["per_metric"]["v"]["sys"] == 0


def test_plot_labels_every_photo_in_full_and_names_the_snapshot(ens, tmp_path):
    from crackvision.plots import figure_comparison

    long_name = "a_mosaic_file_with_a_rather_long_name_that_must_not_be_cut_short.geojson"
    snap = ens / "members" / f"seed-{SEEDS[0]}" / "snapshots" / "cycle_00004.geojson"
    other = write_mosaic(gilbert_tessellation(40, size=100.0, rng=7), tmp_path / long_name)
    c = compare(snap, other, ens, measure_kwargs=KW)
    fig = figure_comparison(c)
    texts = [t.get_text() for t in fig.findobj(match=lambda a: hasattr(a, "get_text"))]
    assert any(long_name in t for t in texts) and not any("…" in t for t in texts)
    placed = next(p for p in c.placements if p["position"] == "within")
    hist = placed["histogram_snapshot"]
    # the members share the T of every cycle: the first member's recorded cycle nearest in T (ties: the first
    # member); every recorded cycle can be rebuilt from nodes.npz, so it is the placed cycle itself
    rows = _member_rows(ens, SEEDS[0])
    expect = min(range(len(rows)), key=lambda cyc: (abs(_time(rows[cyc]) - placed["nearest_T"]), cyc))
    assert _time(rows[expect]) == pytest.approx(placed["nearest_T"], rel=1e-12)
    assert (hist["member"].endswith(f"seed-{SEEDS[0]}"), hist["cycle"]) == (True, expect)
    assert any(f"cycle {hist['cycle']}" in t for t in texts)
    out = tmp_path / "cmp.png"
    assert run(["compare", str(snap), str(ens), "--plot", str(out), "--n-boot", "100"]) == 0
    assert out.stat().st_size > 10_000


# ---------------------------------------------------------------------------
# a band built by hand: members on straight lines in (n, v, D, lambda) over T


def _line(T):
    return {"n": 2.0 + 0.1 * T, "v": 4.0 + 0.2 * T, "D": 0.3 + 0.01 * T, "lambda": 0.5 + 0.03 * T}


def _obs(values, se=0.01):
    return Observation(name="x", kind="mosaic", units="1", values=dict(values), se=dict.fromkeys(values, se), ci={},
                       samples={})


def _traj(name, cycles, table, members=()):
    final = _obs({k: table[k][-1] for k in ("n", "v", "D", "lambda")}, se=0.02)
    return Trajectory(name=name, cycles=np.asarray(cycles), table=table, angle_counts=np.zeros((len(cycles), 0)),
                      angle_bin_edges=np.zeros(0), run={"converged": False}, snapshots={}, final=final,
                      members=list(members))


@pytest.fixture()
def hand_band():
    """4 members with different T steps (0.5, 0.25, 1, 0.5 per cycle), offsets -2, -1, +1, +2 times 0.01."""
    members = []
    for j, (step, off) in enumerate(zip((0.5, 0.25, 1.0, 0.5), (-0.02, -0.01, 0.01, 0.02))):
        cycles = np.arange(int(round(10 / step)) + 1)
        T = cycles * step
        table = {k: v + off for k, v in _line(T).items()}
        table.update(cycle=cycles.astype(float), T=T)
        members.append(_traj(f"m{j}", cycles, table))
    return _traj("hand", members[1].cycles, members[1].table, members)


def test_hand_band_places_a_point_on_it_at_its_T(hand_band):
    p = place_on_trajectory(_obs({k: float(v) for k, v in _line(np.float64(6.0)).items()}, se=0.05), hand_band)
    assert p["position"] == "within" and p["nearest_T"] == 6.0 and p["time"] == "T"
    assert p["chi2"] == pytest.approx(0.0, abs=1e-20)
    sd = np.std([-0.02, -0.01, 0.01, 0.02], ddof=1)
    assert all(u["sd_seed"] == pytest.approx(sd, rel=1e-9) for u in p["uncertainty"]["per_metric"].values())
    # the range: chi2(T) = sum_k (b_k (T - 6))^2 / (se^2 + sd^2) <= 3.84, on the grid of step 0.25
    b = np.array([0.1, 0.2, 0.01, 0.03])
    half = np.sqrt(3.841458820694124 / (b ** 2 / (0.05 ** 2 + sd ** 2)).sum())
    assert half > 0.25  # the range is wider than one grid step
    assert p["T_range"] == [pytest.approx(6 - np.floor(half / 0.25) * 0.25), pytest.approx(6 + np.floor(half / 0.25)
                                                                                            * 0.25)]


@pytest.mark.parametrize("where, position", [(-3.0, "before"), (14.0, "beyond"), (None, "off")])
def test_hand_band_points_off_it_are_not_placed(hand_band, where, position):
    if where is None:  # at T = 5, 1 away from the band across it (n up, v down): off, chi2 large
        values = _line(np.float64(5.0))
        values = {**values, "n": values["n"] + 1.0, "v": values["v"] - 0.5}
    else:
        values = _line(np.float64(where))
    p = place_on_trajectory(_obs({k: float(v) for k, v in values.items()}), hand_band)
    assert p["position"] == position and p["nearest_T"] is None and p["T_range"] is None
    assert p["closest_T"] == {"before": 0.0, "beyond": 10.0, "off": p["closest_T"]}[position]
    if position == "off":
        assert p["chi2"] > p["chi2_95"] and 0 < p["closest_T"] < 10


def test_runs_without_T_are_placed_by_cycle_and_say_so(hand_band):
    members = []
    for m in hand_band.members:
        table = {k: v for k, v in m.table.items() if k != "T"}
        members.append(_traj(m.name, m.cycles, table))
    traj = _traj("old", members[1].cycles, members[1].table, members)
    p = place_on_trajectory(_obs({k: float(v) for k, v in _line(np.float64(2.0)).items()}), traj)
    assert p["time"] == "cycle" and any("no maturity time T" in n for n in p["notes"])
    # by cycle, the mean of the members is the line at T = 0.5625 cycle (their mean step): T = 2 is nearest cycle 4,
    # and the members' different speeds widen the spread far beyond their offsets
    assert p["nearest_T"] == 4.0
    assert p["uncertainty"]["per_metric"]["n"]["sd_seed"] > 5 * np.std([-0.02, -0.01, 0.01, 0.02], ddof=1)


def test_a_single_run_says_that_the_seed_spread_is_unknown(hand_band):
    single = hand_band.members[0]
    p = place_on_trajectory(_obs({k: float(v) for k, v in _line(np.float64(4.0)).items()}), single)
    assert p["kind"] == "run" and p["runs"] == 1
    assert any("seed-to-seed spread unknown" in n for n in p["notes"])
    assert p["nearest_cycle"] is not None and p["uncertainty"]["per_metric"]["n"]["sd_seed"] == 0.02


def test_a_cycle_rebuilt_from_the_node_history_is_the_saved_snapshot(ens):
    from crackvision.compare import _mosaic_from_history
    from crackvision.io import read_mosaic

    member = ens / "members" / f"seed-{SEEDS[2]}"
    for cycle in (2, 4, 6):
        saved = read_mosaic(member / "snapshots" / f"cycle_{cycle:05d}.geojson")
        rebuilt = _mosaic_from_history(member, cycle)
        np.testing.assert_array_equal(rebuilt.cell_nodes, saved.cell_nodes)
        np.testing.assert_allclose(rebuilt.nodes, saved.nodes, rtol=0, atol=1e-12)


def test_a_run_with_t2_events_is_rebuilt_through_them_and_places_its_own_cycle(tmp_path):
    from sim.output import write_run
    from sim.run import run_simulation

    # seed 116 at the paper's setup has T2 events at cycles 8 and 12
    r = run_simulation(rng=116, hausdorff=False, stop="paper", tol=0.0, max_cycles=20)
    assert [e.cycle for e in r.events][:2] == [8, 12]
    run_dir = write_run(r, tmp_path / "run", figures=False)
    own = write_mosaic(r.mosaic_at(15), tmp_path / "cycle15.geojson")
    # a resolution above zero makes compare re-measure every recorded cycle, rebuilt through the events
    p = compare(own, run_dir, measure_kwargs={"n_boot": 200, "r_min": 0.3}).placements[0]
    assert "re-measured at every recorded cycle" in p["resolution"]["how"]
    t15 = float(r.trajectory["T"][15])
    assert p["position"] == "within" and p["T_range"][0] <= t15 <= p["T_range"][1]
