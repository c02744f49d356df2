"""Runs: the fixed point, conservation, the stopping rule, reproducibility, and the extremes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from crackvision.errors import ParameterError
from crackvision.metrics import fit_energy_power_law
from crackvision.synth import hexagon_lattice
from sim.gilbert import gilbert_tessellation
from sim.run import TRAJECTORY_COLUMNS, rerun, run_simulation
from sim.springs import InstabilityError, SpringParameters, stable_kappa_bound

SCALE_FREE = ("n", "v", "D", "lambda", "p", "d_H_rel", "T_fraction", "Y_fraction", "X_fraction", "epsilon_hat")


def _mean_of_cell_centroids(m):
    """Each node's mean of its cells' centroids, with centroids from shapely (an independent computation)."""
    cent = np.array([[p.centroid.x, p.centroid.y] for p in m.to_polygons()])
    total = np.zeros((m.n_nodes, 2))
    count = np.zeros(m.n_nodes)
    for f in range(m.n_cells):
        for u in m.cell(f):
            total[u] += cent[f]
            count[u] += 1
    return total / count[:, None]


def _converged(kappa, **kw):
    return run_simulation(n_seeds=30, size=10.0, rng=5, kappa=kappa, tol=1e-12, max_cycles=20000, metrics=False,
                          **kw)


def test_fixed_point_is_the_mean_of_cell_centroids_and_does_not_depend_on_kappa():
    slow, fast = _converged(0.5), _converged(1.4)
    assert slow.converged and fast.converged
    for r in (slow, fast):
        m = r.final
        pull = _mean_of_cell_centroids(m) - m.nodes
        free = ~m.node_on_boundary
        assert np.abs(pull[free]).max() < 1e-9
        # nodes on a side have no pull along it (x on the bottom and top, y on the left and right)
        x0, y0, x1, y1 = m.domain.bounds
        on_h = np.isclose(m.nodes[:, 1], y0) | np.isclose(m.nodes[:, 1], y1)
        on_v = np.isclose(m.nodes[:, 0], x0) | np.isclose(m.nodes[:, 0], x1)
        assert np.abs(pull[on_h & ~on_v, 0]).max() < 1e-9
        assert np.abs(pull[on_v & ~on_h, 1]).max() < 1e-9
    np.testing.assert_allclose(slow.final.nodes, fast.final.nodes, rtol=0, atol=1e-8)


def test_area_is_conserved_and_the_box_kept_every_cycle():
    r = run_simulation(n_seeds=120, size=100.0, rng=1, max_cycles=40, tol=0.0, metrics=False, snapshot_every=1)
    assert len(r.snapshots) == 41
    box = shapely.box(0, 0, 100, 100)
    for cycle, m in r.snapshots:
        assert math.isclose(m.cell_areas.sum(), 1e4, rel_tol=1e-12), cycle
        assert (m.cell_signed_areas > 0).all()
        assert shapely.contains_properly(box.buffer(1e-9), shapely.points(m.nodes)).all()
        corners = np.isin(m.nodes, [0.0, 100.0]).all(axis=1)
        assert corners.sum() == 4
    r.final.validate()


def test_a_honeycomb_does_not_move():
    m = hexagon_lattice(10, 10)
    r = run_simulation(m, hausdorff=False)
    assert r.converged and r.n_cycles == 1
    np.testing.assert_allclose(r.final.nodes, m.nodes, rtol=0, atol=1e-12)
    assert r.trajectory["max_displacement"][-1] < 1e-12
    assert r.trajectory["n"][-1] == 3.0 and r.trajectory["v"][-1] == 6.0


def test_trajectory_matures_towards_a_centroidal_voronoi():
    r = run_simulation(rng=3)  # the paper's setup: a = 0.05, b = 1.2, N = 25, kappa = 1, L = 100, M = 120
    t = r.trajectory
    assert r.converged and r.stop_reason == "converged"
    assert set(TRAJECTORY_COLUMNS) <= set(t) and len(t["cycle"]) == r.n_cycles + 1
    assert np.array_equal(t["cycle"], np.arange(r.n_cycles + 1))
    assert t["lambda"][-1] > t["lambda"][0] + 0.25
    assert t["n"][0] < 2.05 and t["n"][-1] > 2.6
    assert t["p"][-1] < t["p"][0] and t["d_H_rel"][-1] < t["d_H_rel"][0] and t["d_M_rel"][-1] < t["d_M_rel"][0]
    assert (t["d_M"] <= t["d_H"]).all()  # a mean of the distances whose supremum is d_H
    assert abs(t["v"][-1] - 2 * t["n"][-1]) < 0.3  # fixed topology: every node keeps three edges
    assert r.angle_counts.shape == (r.n_cycles + 1, len(r.angle_bin_edges) - 1)
    assert (r.angle_counts.sum(axis=1) == 3 * t["interior_nodes"]).all()
    assert set(r.fits) == {"E", "epsilon", "epsilon_hat"}
    for k, fit in r.fits.items():
        assert fit.n_points == r.n_cycles + 1 and (fit.first_cycle, fit.last_cycle) == (0, r.n_cycles), k
        assert fit.cycles == tuple(range(r.n_cycles + 1))
    # E = gamma * (box area) + eta * L with the defaults gamma = 0, eta = 1: E is the crack length
    assert r.parameters["gamma"] == 0.0 and r.parameters["eta"] == 1.0
    np.testing.assert_array_equal(t["E"], t["crack_length"])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_setup_brings_the_cracks_nearer_the_centroidal_voronoi(seed):
    # the paper: d_H falls with cycles; d_M, the mean of the same distances, falls too (about 2 s a seed)
    r = run_simulation(rng=seed)
    t = r.trajectory
    assert r.converged
    assert np.isfinite(t["d_H_rel"]).all() and np.isfinite(t["d_M_rel"]).all()
    assert t["d_H_rel"][-1] < t["d_H_rel"][0] and t["d_M_rel"][-1] < t["d_M_rel"][0]
    assert t["d_H"][-1] < t["d_H"][0] and t["d_M"][-1] < t["d_M"][0]


def test_energy_fits_name_their_cycles_and_follow_gamma_and_eta():
    r = run_simulation(n_seeds=40, size=20.0, rng=2, tol=0.0, max_cycles=10, metrics_every=4, hausdorff=False,
                       gamma=0.5, eta=2.0)
    t = r.trajectory
    np.testing.assert_allclose(t["E"][[0, 4, 8, 10]], 0.5 * 400.0 + 2.0 * t["crack_length"][[0, 4, 8, 10]],
                               rtol=1e-12)
    for k in ("E", "epsilon", "epsilon_hat"):
        fit = r.fits[k]
        assert fit.cycles == (0, 4, 8, 10) and fit.n_points == 4 and (fit.first_cycle, fit.last_cycle) == (0, 10)
        # the same fit as the core's on the recorded rows alone
        rows = np.isfinite(t["lambda"])
        again = fit_energy_power_law(t["lambda"][rows], t[k][rows])
        assert (fit.alpha, fit.beta, fit.r2) == (again.alpha, again.beta, again.r2)
    summary = r.summary()["fits"]["E"]
    assert summary["cycles"] == [0, 4, 8, 10] and summary["beta"] == r.fits["E"].beta and "gamma" in summary[
        "definition"]


def test_the_papers_stopping_rule_and_max_cycles():
    r = run_simulation(n_seeds=40, size=20.0, rng=2, max_cycles=5, stop="paper", tol=0.0, hausdorff=False)
    assert not r.converged and r.stop_reason == "max_cycles" and r.n_cycles == 5
    change = r.trajectory["max_change"]
    r2 = run_simulation(n_seeds=40, size=20.0, rng=2, stop="paper", tol=0.05, hausdorff=False)
    c2 = r2.trajectory["max_change"]
    assert r2.converged and c2[-1] <= 0.05 and (c2[1:-1] > 0.05).all()
    np.testing.assert_array_equal(change[1:], c2[1:6])  # the same cycles, whatever the stopping rule
    # the change is |dx_t - dx_{t-1}|, with dx_0 = 0: the first change is the first displacement
    assert change[1] == r.trajectory["max_displacement"][1]


def test_reproducible_from_recorded_parameters():
    # rng=None draws a fresh seed; about 3 % of them hit the documented sliver collapse
    # (InstabilityError), which is not what this test is about, so draw again then
    for _ in range(8):
        try:
            r = run_simulation(n_seeds=50, size=10.0, rng=None, max_cycles=30, hausdorff=False)
            break
        except InstabilityError:
            continue
    seed = r.parameters["rng_seed"]
    assert isinstance(seed, int)
    again = rerun(r.parameters, hausdorff=False)
    assert np.array_equal(again.final.nodes, r.final.nodes)
    for k in TRAJECTORY_COLUMNS:
        np.testing.assert_array_equal(again.trajectory[k], r.trajectory[k])
    # a run from a mosaic needs the mosaic
    start = gilbert_tessellation(30, size=5.0, rng=1)
    r3 = run_simulation(start, max_cycles=3, metrics=False, source="test")
    with pytest.raises(ParameterError, match="pass initial="):
        rerun(r3.parameters)
    assert np.array_equal(rerun(r3.parameters, start).final.nodes, r3.final.nodes)


def test_initial_mosaic_is_not_modified():
    start = gilbert_tessellation(30, size=5.0, rng=1)
    before = np.array(start.nodes)
    run_simulation(start, max_cycles=3, metrics=False)
    assert np.array_equal(start.nodes, before)


@pytest.mark.parametrize("L", [1e-3, 1e6])
def test_domain_size_gives_the_same_dimensionless_trajectory(L):
    ref = run_simulation(n_seeds=80, size=1.0, rng=4, max_cycles=25, tol=0.0)
    r = run_simulation(n_seeds=80, size=L, rng=4, max_cycles=25, tol=0.0)
    for k in SCALE_FREE:
        np.testing.assert_allclose(r.trajectory[k], ref.trajectory[k], rtol=1e-9, atol=1e-12, err_msg=k)
    np.testing.assert_allclose(r.trajectory["max_displacement"] / L, ref.trajectory["max_displacement"], rtol=1e-8)
    np.testing.assert_allclose(r.final.nodes / L, ref.final.nodes, rtol=0, atol=1e-10)


@pytest.fixture(scope="module")
def reference_fixed_point():
    return run_simulation(n_seeds=25, size=10.0, rng=8, tol=1e-11, max_cycles=20000, metrics=False).final


@pytest.mark.parametrize(
    "a, b, N, kappa",
    [(0.05, 1.0001, 25, 0.5), (1.2 * (1 - 1e-9), 1.2, 25, 0.3), (0.05, 1.2, 1, 4.0), (0.05, 1.2, 10_000, 1.0)],
    ids=["b->1", "a->b", "N=1", "N=1e4"],
)
def test_extreme_parameters_reach_the_same_fixed_point(a, b, N, kappa, reference_fixed_point):
    assert kappa < stable_kappa_bound(a, b, N, k_max=3)
    r = run_simulation(n_seeds=25, size=10.0, rng=8, a=a, b=b, N=N, kappa=kappa, tol=1e-11, max_cycles=20000,
                       metrics=False)
    assert r.converged and np.isfinite(r.final.nodes).all()
    np.testing.assert_allclose(r.final.nodes, reference_fixed_point.nodes, rtol=0, atol=1e-7)


def test_tiny_a_moves_by_the_first_order_amount():
    # a = 1e-9: every move is kappa c_k times the pull, c_k = s - r (1 - k kappa s), s = a (1 - b^-N)/(b - 1)
    a, b, N = 1e-9, 1.2, 25
    start = gilbert_tessellation(60, size=10.0, rng=2)
    r = run_simulation(start, a=a, b=b, N=N, max_cycles=1, tol=0.0, metrics=False)
    s, rr = a * (1 - b**-N) / (b - 1), a / b
    moved = r.final.nodes - start.nodes
    free = ~start.node_on_boundary
    pull = _mean_of_cell_centroids(start) - start.nodes  # = sum_f (C_f - x) / 3 for the T nodes
    expected = (s - rr * (1 - 3 * s)) * 3 * pull[free]
    np.testing.assert_allclose(moved[free], expected, rtol=1e-6, atol=1e-14)  # positions ~10: rounding 1e-15
    assert 0 < np.abs(moved).max() < 1e-7


def test_kappa_beyond_the_bound_never_returns_nan_or_a_non_planar_mosaic():
    bound = SpringParameters().kappa_bound(3)
    start = gilbert_tessellation(120, size=100.0, rng=1)
    with pytest.raises(InstabilityError, match=rf"kappa = 2\.7 is beyond the stable bound kappa < {bound:.4g}"):
        run_simulation(start, kappa=2.7)
    # between the no-overshoot bound G(3 kappa) = 1 and the stable bound, a Gilbert start's thin cells turn
    # inside out in the first cycle, too many for T2 events: the error names the no-overshoot bound
    overshoot = SpringParameters().kappa_bound_monotone(3)
    with pytest.raises(InstabilityError, match=rf"kappa = 2\.2 .*no-overshoot bound {overshoot:.4g}.*break at cycle 1") \
            as info:
        run_simulation(start, kappa=2.2)
    partial = info.value.result
    assert partial.stop_reason == "inverted" and not partial.converged and partial.n_cycles == 0
    assert np.isfinite(partial.final.nodes).all() and not partial.events
    partial.final.validate()
    r = run_simulation(start, kappa=2.2, fixed_topology=True, raise_on_inversion=False, hausdorff=False)
    assert r.stop_reason == "inverted" and "turned inside out" in r.error
    r.final.validate()


def test_a_collapsing_cell_is_reported_as_such_with_fixed_topology():
    # seed 116 at the paper's setup: a thin border cell shrinks steadily and self-intersects at cycle 8
    r = run_simulation(rng=116, raise_on_inversion=False, metrics=False, fixed_topology=True)
    assert r.stop_reason == "inverted" and r.n_cycles == 7
    assert "collapsing in the fixed-topology model, not a kappa instability" in r.error
    r.final.validate()


def test_a_collapsing_cell_is_removed_by_a_t2_event_and_the_run_goes_on():
    r = run_simulation(rng=116, hausdorff=False, snapshot_every=1)
    assert r.converged and r.events and r.events[0].cycle == 8
    assert r.trajectory["t2_events"][-1] == len(r.events)
    assert r.final.n_cells == r.initial.n_cells - sum(e.removed for e in r.events)
    for cycle, m in r.snapshots:  # every cycle planar, and the box still tiled
        m.validate()
        assert m.cell_areas.sum() == pytest.approx(1e4, rel=1e-12), cycle
    e = r.events[0]
    before = r.mosaic_at(e.cycle - 1)
    assert before.n_cells == r.initial.n_cells
    # the merged node is the one added last, at the recorded point
    np.testing.assert_allclose(r.topology_at(e.cycle).nodes[-1], e.point, rtol=0, atol=0)
    np.testing.assert_array_equal(r.mosaic_at(r.n_cycles).cell_nodes, r.final.cell_nodes)


def test_the_residual_rule_stops_when_every_node_is_near_the_mean_of_its_cells_centroids():
    tol = 1e-4
    r = run_simulation(n_seeds=40, size=20.0, rng=2, tol=tol, metrics=False)
    assert r.converged and r.parameters["stop"] == "residual"
    m = r.final
    cells_of = [[] for _ in range(m.n_nodes)]
    for f in range(m.n_cells):
        for v in m.cell(f):
            cells_of[v].append(f)
    size = math.sqrt(400.0 / m.n_cells)
    free = ~m.node_on_boundary
    far = max(np.hypot(*(m.cell_centroids[cells_of[v]].mean(axis=0) - m.nodes[v])) for v in np.flatnonzero(free))
    assert far <= tol * size
    assert r.trajectory["residual"][-2] > tol  # it stopped at the first cycle that met the rule
    # the same rule in any units: a box 1e-3 as large stops at the same cycle, at the scaled fixed point
    small = run_simulation(n_seeds=40, size=20.0e-3, rng=2, tol=tol, metrics=False)
    assert small.n_cycles == r.n_cycles
    np.testing.assert_allclose(small.final.nodes * 1e3, r.final.nodes, rtol=0, atol=1e-9)


def test_a_tiny_gain_is_not_mistaken_for_convergence():
    # a = 1e-9 moves nodes by ~1e-9 per cycle: the paper's rule stops at once (with a warning), the residual rule not
    paper = run_simulation(n_seeds=40, size=20.0, rng=2, a=1e-9, stop="paper", metrics=False, max_cycles=50)
    assert paper.converged and paper.n_cycles == 1 and "first two cycles" in paper.warnings[0]
    r = run_simulation(n_seeds=40, size=20.0, rng=2, a=1e-9, metrics=False, max_cycles=50)
    assert not r.converged and r.stop_reason == "max_cycles" and not r.warnings
    assert r.trajectory["residual"][-1] > 0.1  # nodes far from their fixed points
    # at the same gain per cycle (kappa raised by the factor a fell), it reaches the defaults' fixed point
    ref = run_simulation(n_seeds=40, size=20.0, rng=2, tol=1e-9, metrics=False, max_cycles=5000)
    from scipy.optimize import brentq

    p = SpringParameters()
    kappa = brentq(lambda k: SpringParameters(a=1e-9, kappa=k).maturity_step - p.maturity_step, 1.0,
                   0.6 / SpringParameters(a=1e-9).shrink, xtol=1e-6,
                   rtol=1e-12)
    same = run_simulation(n_seeds=40, size=20.0, rng=2, a=1e-9, kappa=kappa, tol=1e-9, metrics=False,
                          max_cycles=5000)
    assert same.converged and same.parameters["maturity_step"] == pytest.approx(p.maturity_step, rel=1e-6)
    np.testing.assert_allclose(same.final.nodes, ref.final.nodes, rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, pattern",
    [({"tol": -1.0}, r"^tol = -1\.0 must be"), ({"max_cycles": -1}, r"^max_cycles must be an integer >= 0"),
     ({"n_seeds": 1}, r"^seeds \(M\) must be at least 2"), ({"size": 0.0}, r"^size \(L\) must be"),
     ({"a": 2.0}, r"^a = 2\.0 must be smaller than b = 1\.2"), ({"b": 1.0}, r"^b = 1\.0 must be greater than 1"),
     ({"N": 0}, r"^N = 0 must be at least 1"), ({"kappa": -1.0}, r"^kappa = -1\.0 must be positive"),
     ({"snapshot_every": 1.5}, r"^snapshot_every must be an integer")],
)
def test_invalid_run_parameters_are_named(kwargs, pattern):
    with pytest.raises(ParameterError, match=pattern):
        run_simulation(**{"n_seeds": 10, "size": 1.0, "max_cycles": 2, **kwargs})


def test_run_on_a_domain_of_many_short_sides_stays_inside():
    """Nodes slide along their own side only: on a 64-gon they must not slide past its ends."""
    import shapely

    from crackvision.mosaic import Mosaic
    from crackvision.synth import poisson_voronoi

    circ = shapely.Point(5, 5).buffer(4.5, 16)
    polys = [shapely.intersection(p, circ) for p in poisson_voronoi(80, size=10.0, rng=1).to_polygons()]
    m = Mosaic.from_polygons([p for p in polys if p.geom_type == "Polygon" and p.area > 1e-9], domain=circ)
    r = run_simulation(m, kappa=1.0, hausdorff=False, max_cycles=300)
    assert r.converged
    assert r.final.cell_areas.sum() == pytest.approx(circ.area, rel=1e-12)
    assert shapely.covers(circ.buffer(1e-9), shapely.points(r.final.nodes)).all()
    r.final.validate()
