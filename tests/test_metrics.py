"""Metrics against mathematics: the reference table, hand-computed fixtures, invariances."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crackvision import Mosaic, MosaicError, NoInteriorCellsError, ParameterError
from crackvision import metrics as M
from crackvision import synth

PI = np.pi
SQ3 = np.sqrt(3.0)


def tuple_of(m, **kw):
    r = M.compute_metrics(m, n_boot=0, **kw)
    return r.n, r.v, r.D, r.lambda_, r.p


# ---------------------------------------------------------------------------
# the reference table of the spec


@pytest.mark.parametrize(
    "make, n, v, lam",
    [
        (lambda: synth.hexagon_lattice(12, 10), 3, 6, PI / (2 * SQ3)),
        (lambda: synth.hexagon_lattice(domain=(0, 0, 25, 20), rotation=13, offset=(0.4, 0.1)), 3, 6, PI / (2 * SQ3)),
        (lambda: synth.square_lattice(9, 8), 4, 4, PI / 4),
        (lambda: synth.square_lattice(domain=(0, 0, 12, 12), rotation=31, offset=(0.2, 0.7)), 4, 4, PI / 4),
        (lambda: synth.triangle_lattice(20, 10), 6, 3, PI / (3 * SQ3)),
        (lambda: synth.triangle_lattice(domain=(0, 0, 12, 12), rotation=7), 6, 3, PI / (3 * SQ3)),
        (lambda: synth.brick_wall(8, 8, width=2, height=1), 2, 4, PI * 2 / 9),
        (lambda: synth.brick_wall(8, 8, width=3, height=1), 2, 4, PI * 3 / 16),
        (lambda: synth.brick_wall(domain=(0, 0, 20, 20), width=1.5, height=0.5, rotation=60), 2, 4, PI * 0.75 / 4),
    ],
)
def test_reference_lattices(make, n, v, lam):
    rn, rv, rD, rlam, rp = tuple_of(make())
    assert rn == pytest.approx(n, abs=1e-12)
    assert rv == pytest.approx(v, abs=1e-12)
    assert rD == pytest.approx(1.0, abs=1e-12)
    assert rlam == pytest.approx(lam, rel=1e-12)


def test_p_is_zero_for_regular_lattices_and_positive_for_bricks():
    assert tuple_of(synth.hexagon_lattice(10, 10))[4] == 0.0
    assert tuple_of(synth.triangle_lattice(16, 8))[4] == 0.0
    # running bond w × h: the brick below a T sits inside the circle through the other three
    # centroids unless w = 2h, where it lies exactly on it (circumradius = h... = 1 for 2 × 1)
    assert tuple_of(synth.brick_wall(8, 8, width=3, height=1))[4] > 0
    assert tuple_of(synth.brick_wall(8, 8, width=2, height=1))[4] == 0.0


def test_brick_circumcircle_by_hand():
    # bricks 3 × 1: T at (x, 1); centroids (x ± 1.5, 0.5) and (x, 1.5); centre (x, -0.125), r = 1.625;
    # the brick below, centroid (x, -0.5), is 0.375 from the centre: inside.
    # So a triangle is non-empty exactly when the brick opposite its apex is an interior cell.
    m = synth.brick_wall(6, 7, width=3, height=1)
    e = M.delaunay_emptiness(m)
    np.testing.assert_allclose(np.sort(np.unique(np.round(e.radii, 9))), [1.625])
    c = m.cell_centroids
    inner = c[m.interior]
    for tri, nonempty in zip(e.triangles, e.nonempty):
        y = c[tri, 1]
        apex = tri[np.argmax(np.abs(y - np.median(y)))]
        pair_y = np.median(y)
        opposite = [c[apex, 0], 2 * pair_y - c[apex, 1]]
        assert nonempty == bool((np.hypot(*(inner - opposite).T) < 1e-9).any())
    assert e.nonempty.any() and e.p == e.nonempty.mean()


@settings(max_examples=40, deadline=None)
@given(rotation=st.floats(0, 90), ox=st.floats(-1, 1), oy=st.floats(-1, 1))
def test_p_is_zero_for_square_grids_at_any_rotation_and_offset(rotation, ox, oy):
    m = synth.square_lattice(domain=(0, 0, 9, 9), rotation=rotation, offset=(ox, oy))
    if m.interior_nodes.any():
        assert M.delaunay_emptiness(m).p == 0.0


def test_cvt_is_voronoi_like():
    m = synth.centroidal_voronoi(80, size=1.0, rng=4, tol=1e-10)
    n, v, D, lam, p = tuple_of(m)
    assert p == 0.0
    assert n == 3.0
    assert abs(v - 6.0) < 0.15  # boundary effects only (Euler)
    assert 0.87 < lam < 0.91  # spec: ≈ 0.893
    h = M.hausdorff_to_voronoi(m)
    assert h.d_H_rel < 1e-6  # cracks are the Voronoi edges of their own centroids


def test_poisson_voronoi_statistics():
    ns, vs, lams = [], [], []
    for seed in range(3):
        n, v, _, lam, p = tuple_of(synth.poisson_voronoi(3000, size=1.0, rng=seed))
        ns.append(n), vs.append(v), lams.append(lam)
        assert 0.15 < p < 0.3
    # spec: n ≈ 2.94 (τ = 10°), v ≈ 5.8, λ ≈ 0.725
    assert np.mean(ns) == pytest.approx(2.94, abs=0.02)
    assert np.mean(vs) == pytest.approx(5.85, abs=0.1)
    assert np.mean(lams) == pytest.approx(0.725, abs=0.01)


def test_v_equals_2n_on_degree_three_mosaics():
    for m in (synth.hexagon_lattice(10, 10), synth.brick_wall(10, 10, width=3)):
        n, v, *_ = tuple_of(m)
        assert v == pytest.approx(2 * n, abs=1e-12)
    n, v, *_ = tuple_of(synth.poisson_voronoi(4000, rng=1))
    assert v == pytest.approx(2 * n, rel=0.02)  # up to boundary effects


# ---------------------------------------------------------------------------
# corners, junctions, angles


def test_junction_types():
    for m, kind in ((synth.hexagon_lattice(6, 6), "Y"), (synth.brick_wall(6, 6), "T"), (synth.square_lattice(6, 6), "X")):
        types = M.junction_types(m)[m.interior_nodes]
        assert set(types) == {kind}
        r = M.compute_metrics(m, n_boot=0).to_dict()
        assert r["junctions"][kind] == int(m.interior_nodes.sum())
        assert r["junction_fractions"][kind] == 1.0


def test_junction_angle_histogram_of_bricks():
    m = synth.brick_wall(6, 6)
    counts, edges = M.junction_angle_histogram(m, bin_width=10)
    k = int(m.interior_nodes.sum())
    assert counts[9] == 2 * k and counts[18] == k and counts.sum() == 3 * k  # 90°, 90°, 180° at each T


def test_exact_straight_t_is_not_a_corner_at_any_rotation():
    for rot in (0.0, 1e-7, 17.0, 45.0, 90.0, 123.456):
        m = synth.brick_wall(domain=(0, 0, 30, 30), width=3, height=1, rotation=rot, offset=(0.1, 0.2))
        vN = M.cell_corner_degree(m)[m.interior]
        assert (vN == 4).all()


def test_near_straight_angles_and_slivers_give_no_nan():
    # a cell with a vertex at 180° − 1e-10 and a sliver triangle of height 1e-12
    eps = 1e-12
    nodes = [[0, 0], [1, -1e-10], [2, 0], [2, 1], [0, 1], [1, 1 + eps]]
    m = Mosaic(nodes, [0, 1, 2, 3, 5, 4], [0, 6], domain=[[0, 0], [1, -1e-10], [2, 0], [2, 1], [1, 1 + eps], [0, 1]])
    vN = M.cell_corner_degree(m)
    assert vN.tolist() == [4]
    assert np.isfinite(M.cell_regularity(m)).all() and np.isfinite(M.cell_roundness(m)).all()
    sliver = Mosaic([[0, 0], [1, 0], [0.5, 1e-12]], [0, 1, 2], [0, 3], domain=[[0, 0], [1, 0], [0.5, 1e-12]])
    assert np.isfinite(M.cell_regularity(sliver)).all()
    assert np.isfinite(M.geometric_energy(sliver)).all()


def test_tau_changes_what_counts_as_a_corner():
    # a regular 36-gon has 170° angles: corners at τ = 5°, not at τ = 10°
    ang = np.linspace(0, 2 * PI, 37)[:-1]
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    m = Mosaic(ring, np.arange(36), [0, 36], domain=ring)
    assert M.cell_corner_degree(m, tau=5).tolist() == [36]
    assert M.cell_corner_degree(m, tau=10.5).tolist() == [0]
    with pytest.raises(ParameterError, match="tau"):
        M.corner_mask(m, tau=-1)


# ---------------------------------------------------------------------------
# d_H


def test_segment_hausdorff_by_hand():
    # parallel unit segments 0.3 apart, shifted by 0.4: the far ends are sqrt(0.4² + 0.3²) = 0.5 apart
    d, err = M.segment_hausdorff([[[0, 0], [1, 0]]], [[[0.4, 0.3], [1.4, 0.3]]], tol=1e-9)
    assert d == pytest.approx(0.5, abs=1e-9) and err <= 1e-9
    # a point-like set against a long segment: the max is at the segment's far end
    d, _ = M.segment_hausdorff([[[0, 0], [10, 0]]], [[[0, 1], [0, 1.0 + 1e-9]]], tol=1e-6)
    assert d == pytest.approx(np.hypot(10, 1), abs=1e-6)
    # an interior maximum: a segment midway between two short ones
    d, _ = M.segment_hausdorff([[[0, 0], [4, 0]]], [[[0, 0], [0, 0.001]], [[4, 0], [4, 0.001]]], tol=1e-7)
    assert d == pytest.approx(2.0, abs=1e-6)


def test_d_h_of_honeycomb_is_zero():
    m = synth.hexagon_lattice(domain=(0, 0, 20, 20), rotation=11, offset=(0.3, 0.6))
    h = M.hausdorff_to_voronoi(m)
    assert h.d_H <= h.delta / 2
    assert len(h.crack_segments) > 100 and len(h.voronoi_segments) > 100


@pytest.mark.parametrize("a, b", [(1.0, 1.4), (2.0, 1.0), (1.0, 1.05)])
def test_d_h_of_a_known_displacement(a, b):
    # columns of alternating widths a, b (unit rows): each Voronoi edge between two column
    # centroids lies midway between them, |a - b| / 4 from the crack between the columns
    xs = np.concatenate([[0.0], np.cumsum([a, b] * 6)])
    cells = [[[x0, y], [x1, y], [x1, y + 1], [x0, y + 1]] for x0, x1 in zip(xs[:-1], xs[1:]) for y in range(10)]
    m = Mosaic.from_polygons(cells)
    h = M.hausdorff_to_voronoi(m)
    assert abs(h.d_H - abs(a - b) / 4) <= h.delta / 2
    assert h.error_bound <= h.delta / 2
    assert h.d_H_rel == pytest.approx(h.d_H / np.sqrt(m.cell_areas[m.interior].mean()))


# ---------------------------------------------------------------------------
# energies


def test_geometric_energy_by_hand():
    # a 2 × 2 square: polar moment 16/6 for ρ = 1; for ρ = 1 − t, t = max(|x|, |y|) about the
    # centre: 8 ∫∫_{0<y<x<1} (1 − x)(x² + y²) = 8 · (4/3)(1/4 − 1/5) = 8/15
    sq = synth.square_lattice(1, 1, side=2.0)
    assert M.geometric_energy(sq)[0] == pytest.approx(8 / 3, rel=1e-14)
    assert M.geometric_energy(sq, rho="linear")[0] == pytest.approx(8 / 15, rel=1e-14)
    assert M.geometric_energy(sq, rho=lambda t: 1 - t)[0] == pytest.approx(8 / 15, rel=1e-13)
    assert M.hexagon_energy_constant() == pytest.approx(5 / (18 * SQ3), rel=1e-14)


def test_epsilon_hat_is_one_for_a_honeycomb_and_above_for_others():
    for rho in ("constant", "linear", lambda t: (1 - t) ** 2):
        assert M.compute_metrics(synth.hexagon_lattice(8, 8), n_boot=0, rho=rho).epsilon_hat == pytest.approx(1, abs=1e-12)
    # squares: (1/6) / (5 / (18√3)) = 3√3/5
    assert M.compute_metrics(synth.square_lattice(6, 6), n_boot=0).epsilon_hat == pytest.approx(3 * SQ3 / 5, rel=1e-12)
    assert M.compute_metrics(synth.centroidal_voronoi(60, rng=1, tol=1e-4), n_boot=0).epsilon_hat > 1.0


def test_crack_energy_and_length_by_hand():
    m = synth.square_lattice(3, 3, side=2.0)  # 36 area, 2 × 2 inner lines of length 6
    assert M.crack_length(m) == pytest.approx(24.0)
    assert M.crack_energy(m, gamma=0.5, eta=2.0) == pytest.approx(0.5 * 36 + 2 * 24)


def test_power_law_fit_recovers_exponent():
    rng = np.random.default_rng(0)
    lam = np.linspace(0.45, 0.83, 30)
    E = 2.5 * lam**-1.13 * np.exp(rng.normal(0, 1e-3, lam.size))
    fit = M.fit_energy_power_law(lam, E)
    assert fit.beta == pytest.approx(1.13, abs=0.01) and fit.alpha == pytest.approx(2.5, rel=0.01)
    assert fit.r2 > 0.99
    with pytest.raises(ParameterError):
        M.fit_energy_power_law([0.5, 0.5], [1, 2])


# ---------------------------------------------------------------------------
# invariance and stability


def all_metrics(m):
    r = M.compute_metrics(m, n_boot=0)
    return r, np.sqrt(m.cell_areas[m.interior].mean())


@pytest.mark.parametrize(
    "name, A, b",
    [
        ("translate 1e6", np.eye(2), (1e6, -1e6)),
        ("scale 1e-6", 1e-6 * np.eye(2), (0, 0)),
        ("scale 1e6", 1e6 * np.eye(2), (0, 0)),
        ("rotate 37°", np.array([[np.cos(0.65), -np.sin(0.65)], [np.sin(0.65), np.cos(0.65)]]), (0, 0)),
        ("all at once", 1e3 * np.array([[0, -1], [1, 0]]), (-3e5, 7e5)),
    ],
)
def test_metrics_are_invariant(name, A, b):
    m = synth.poisson_voronoi(400, size=20.0, rng=11)  # unit cells: 1e6 + x keeps x to 1e-10
    ref, s0 = all_metrics(m)
    got, s1 = all_metrics(m.transformed(A, b))
    k = s1 / s0
    for key in ("n", "v", "D", "lambda_", "p", "d_H_rel", "epsilon_hat"):
        assert getattr(got, key) == pytest.approx(getattr(ref, key), rel=1e-9, abs=1e-12), key
    assert got.d_H == pytest.approx(ref.d_H * k, rel=1e-9)
    assert got.crack_length == pytest.approx(ref.crack_length * k, rel=1e-9)
    assert got.cells == ref.cells and got.nodes == ref.nodes
    np.testing.assert_allclose(m.transformed(A, b).cell_areas.sum(), m.cell_areas.sum() * k**2, rtol=1e-9)


def test_cell_areas_sum_to_domain_area():
    for m in (synth.poisson_voronoi(2000, size=(3, 1), rng=2), synth.hexagon_lattice(domain=(0, 0, 9, 7), rotation=5)):
        assert m.cell_areas.sum() == pytest.approx(m.domain.area, rel=1e-12)


# ---------------------------------------------------------------------------
# uncertainties


def test_bootstrap_interval_covers_the_true_mean():
    rng = np.random.default_rng(5)
    hits = 0
    trials = 200
    for _ in range(trials):
        x = rng.exponential(1.0, 200)
        lo, hi, _, _ = M.bootstrap_ci(x, n_boot=400, rng=rng)
        hits += lo[0] <= 1.0 <= hi[0]
    assert 0.88 <= hits / trials <= 0.99  # nominal 0.95; binomial sd ≈ 0.015


def test_bootstrap_of_discrete_values_matches_item_resampling():
    rng = np.random.default_rng(1)
    x = rng.integers(2, 5, 500).astype(float)
    lo_d, hi_d, se_d, how = M.bootstrap_ci(x, n_boot=4000, rng=1)
    assert how == ["bootstrap"]
    se_true = x.std(ddof=0) / np.sqrt(len(x))  # the bootstrap's own standard error
    assert se_d[0] == pytest.approx(se_true, rel=0.05)
    lo_n, hi_n, se_n, how = M.bootstrap_ci(x, method="normal")
    assert how == ["normal"] and (hi_n - lo_n)[0] == pytest.approx((hi_d - lo_d)[0], rel=0.1)


def test_metrics_report_intervals_and_parameters():
    m = synth.poisson_voronoi(500, rng=3)
    d = M.compute_metrics(m, n_boot=200, rng=0, tau=12.0).to_dict()
    assert list(d)[:10] == ["n", "v", "D", "lambda", "p", "d_H", "d_H_rel", "d_M", "d_M_rel", "cells"]
    for k in ("n", "v", "D", "lambda"):
        lo, hi = d["ci"][k]
        assert lo < d[k] < hi
    assert d["params"]["tau_deg"] == 12.0 and d["params"]["n_boot"] == 200
    assert d["params"]["delta"] == pytest.approx(0.005 * np.sqrt(m.cell_areas[m.interior].mean()))
    assert d == M.compute_metrics(m, n_boot=200, rng=0, tau=12.0).to_dict()  # reproducible


# ---------------------------------------------------------------------------
# bad input


def test_no_interior_cell_is_a_clear_error():
    with pytest.raises(NoInteriorCellsError, match="no interior cell"):
        M.compute_metrics(synth.square_lattice(2, 2))


def test_invalid_parameters_are_rejected():
    m = synth.hexagon_lattice(5, 5)
    with pytest.raises(ParameterError, match="delta"):
        M.hausdorff_to_voronoi(m, delta=-1)
    with pytest.raises(ParameterError, match="rho"):
        M.geometric_energy(m, rho="quadratic")
    with pytest.raises(ParameterError, match="n_boot"):
        M.bootstrap_ci([1.0, 2.0], n_boot=1)
    with pytest.raises(ParameterError, match="bin_width"):
        M.junction_angle_histogram(m, bin_width=0)


def test_without_core_cells_the_window_is_the_interior_cells():
    m = synth.hexagon_lattice(3, 3)  # one interior cell, whose neighbours all touch the frame: no core cell
    d = M.compute_metrics(m, n_boot=0).to_dict()
    assert d["cells"] == 1 and d["params"]["d_H_window"] == "interior"
    # the centre hexagon's Voronoi region is the hexagon itself (its six neighbours' centroids are symmetric)
    assert d["d_H"] <= d["params"]["delta"] / 2 and d["d_M"] <= 1e-12


# ---------------------------------------------------------------------------
# regressions found in review


def test_p_of_four_cell_nodes_does_not_depend_on_rotation():
    m = synth.square_lattice(10, 10)
    rng = np.random.default_rng(0)
    x = m.nodes.copy()
    x[m.interior_nodes] += rng.normal(0, 0.15, (int(m.interior_nodes.sum()), 2))
    m = m.with_nodes(x)
    ps = set()
    for deg in (0, 45, 90, 135, 180, 270):
        t = np.deg2rad(deg)
        ps.add(M.delaunay_emptiness(m.transformed([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])).p)
    assert len(ps) == 1


def test_nearest_segment_with_very_unequal_lengths_is_fast_and_exact():
    # two tiny segments, a unit one and a zero-length one: once cut into millions of pieces
    Q = np.array([[[0, 0], [1e-7, 0]], [[0, 1], [1e-7, 1]], [[0, 2], [1, 2]], [[0, 3], [0, 3]]])
    d, err = M.segment_hausdorff([[[0, 0], [1, 0]]], Q, tol=1e-9)
    assert d == pytest.approx(3.0, abs=1e-9)  # the point (0, 3) is 3 from the segment [(0, 0), (1, 0)]


def test_histogram_covers_every_angle_for_any_bin_width():
    m = synth.poisson_voronoi(200, rng=4)
    for width in (7.0, 50.0, 5.0):
        counts, edges = M.junction_angle_histogram(m, bin_width=width)
        assert edges[-1] == 360.0 and counts.sum() == len(M.junction_angles(m))


def _jittered(m, sigma, seed, moved=None):
    """`m` with each node of `moved` (default: the interior nodes) moved by a normal error of `sigma` per axis."""
    rng = np.random.default_rng(seed)
    nodes = np.array(m.nodes, float)
    moved = m.interior_nodes if moved is None else moved
    nodes[moved] += rng.normal(0.0, sigma, (int(moved.sum()), 2))
    return m.with_nodes(nodes)


@pytest.mark.parametrize("make", [lambda: synth.hexagon_lattice(16, 16), lambda: synth.square_lattice(16, 16),
                                  lambda: synth.poisson_voronoi(400, size=20.0, rng=3)],
                         ids=["hexagons", "squares", "poisson-voronoi"])
@pytest.mark.parametrize("sigma", [0.02, 0.1])
def test_node_errors_lower_d_and_d_upper_bounds_the_error_free_d(make, sigma):
    """Node errors of σ per axis (cells about 1 across): D falls, and the error-free D lies between D and D_upper.

    The bound holds cell by cell but where a cell's sum of angle errors is more than three standard
    deviations above its mean (correlated through the shared nodes: 1-3 % of the cells here); at most 5 %
    of the cells exceed it, and the mean is at most 0.01 over
    D_upper. On the lattices (error-free D = 1) the errors lower D by more than 0.05, and D_upper is within
    0.05 of 1.
    """
    m = make()
    true = M.compute_metrics(m, n_boot=0).D
    for seed in range(3):
        noisy = _jittered(m, sigma, seed)
        r = M.compute_metrics(noisy, n_boot=0, node_sigma=sigma)
        inner = noisy.interior
        over = M.cell_regularity(m)[inner] > M.cell_regularity_bound(noisy, sigma)[inner] + 1e-12
        assert over.mean() <= 0.05
        assert r.D <= true + 0.005 and true <= r.D_upper + 0.01
        assert r.node_sigma == sigma and r.to_dict()["D_upper"] == r.D_upper
        if true == pytest.approx(1.0):
            assert r.D < 0.95 and r.D_upper > 0.95


def test_d_upper_without_node_errors():
    """σ = 0 (exact nodes, the default) gives D_upper = D; NaN (not known) gives null; a negative σ is refused."""
    m = synth.poisson_voronoi(100, rng=1)
    r = M.compute_metrics(m, n_boot=0)
    assert r.node_sigma == 0.0 and r.D_upper == r.D
    assert M.compute_metrics(m, n_boot=0, node_sigma=float("nan")).to_dict()["D_upper"] is None
    with pytest.raises(ParameterError, match="node_sigma"):
        M.compute_metrics(m, n_boot=0, node_sigma=-0.1)
    with pytest.raises(ParameterError, match="node_sigma"):
        M.cell_regularity_bound(m, float("inf"))
    with pytest.raises(ParameterError, match="node_sigma"):
        M.cell_roundness_bias(m, "0.1")
    with pytest.raises(ParameterError, match="node_sigma"):
        M.compute_metrics(m, n_boot=0, node_sigma="0.1")


@pytest.mark.parametrize("make", [lambda: synth.hexagon_lattice(12, 12), lambda: synth.square_lattice(12, 12),
                                  lambda: synth.poisson_voronoi(300, size=17.0, rng=3)],
                         ids=["hexagons", "squares", "poisson-voronoi"])
@pytest.mark.parametrize("sigma", [0.02, 0.05])
def test_lambda_shift_from_node_errors_is_predicted(make, sigma):
    """Every node off the frame moved by a normal error of σ per axis (cells about 1 across), 20 draws: λ falls
    by the mean of cell_roundness_bias to within 15 % (second order in σ over the edges: Poisson-Voronoi's
    short edges take most of it), computed on the moved mosaic as a photo's must be, and on the lattices
    also on the error-free one; lambda_upper adds it back."""
    m = make()
    inner = m.interior
    free = ~np.asarray(m.node_on_boundary)
    lam0 = M.cell_roundness(m)[inner].mean()
    shifts, told = [], []
    for seed in range(20):
        moved = _jittered(m, sigma, seed, free)
        shifts.append(M.cell_roundness(moved)[inner].mean() - lam0)
        told.append(M.cell_roundness_bias(moved, sigma)[inner].mean())
    assert np.mean(shifts) < 0
    if np.allclose(M.cell_regularity(m)[inner], 1.0):   # the lattices
        assert M.cell_roundness_bias(m, sigma)[inner].mean() == pytest.approx(np.mean(shifts), rel=0.15)
    assert np.mean(told) == pytest.approx(np.mean(shifts), rel=0.15)
    r = M.compute_metrics(moved, n_boot=0, node_sigma=sigma)
    assert r.lambda_upper == pytest.approx(r.lambda_ - told[-1])
