"""at_resolution: hand-drawn mosaics whose merged form is known, conservation, invariance, inputs untouched.

Most fixtures are a 4 x 4 grid of unit squares on [0, 4]² whose central node (2, 2)
is redrawn as a small structure (two Y junctions, a chain, a triangle): merging
that structure gives the plain grid back, whose metrics are known (n = v = 4).
"""

import numpy as np
import pytest

from crackvision import Mosaic, ParameterError, synth
from crackvision.metrics import compute_metrics
from crackvision.resolution import Resolved, at_resolution

SQ2 = np.sqrt(2.0)


def grid_rings(n=4):
    """The unit squares of an n x n grid, by lower-left corner, counter-clockwise."""
    return {(i, j): [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)] for i in range(n) for j in range(n)}


def grid_with_centre(tl, tr, bl, br, moved=None):
    """The 4 x 4 grid with the four cells around (2, 2) replaced (and grid nodes moved by `moved`)."""
    rings = grid_rings()
    rings[(1, 2)], rings[(2, 2)], rings[(1, 1)], rings[(2, 1)] = tl, tr, bl, br
    moved = moved or {}
    polys = [[moved.get(p, p) for p in ring] for ring in rings.values()]
    return Mosaic.from_polygons(polys, domain=(0, 0, 4, 4))


def t1_grid(length=0.1, moved=None):
    """The central X split into two Y's, P (joined to left and up) and Q (right and down), |PQ| = length."""
    h = length / (2 * SQ2)
    P, Q = (2 - h, 2 + h), (2 + h, 2 - h)
    m = moved or {}
    g = lambda p: m.get(p, p)  # noqa: E731
    return grid_with_centre(
        tl=[(1, 2), P, (2, 3), (1, 3)],
        tr=[(3, 2), (3, 3), (2, 3), P, Q],
        bl=[(1, 1), g((2, 1)), Q, P, (1, 2)],
        br=[g((2, 1)), (3, 1), (3, 2), Q],
        moved=moved,
    ), P, Q


def same_points(a, b, atol=1e-12):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    assert a.shape == b.shape
    ia = np.lexsort((a[:, 1], a[:, 0]))
    ib = np.lexsort((b[:, 1], b[:, 0]))
    np.testing.assert_allclose(a[ia], b[ib], atol=atol, rtol=0)


def has_point(m, p):
    return bool((np.abs(m.nodes - np.asarray(p, dtype=float)).max(axis=1) == 0).any())


def check_tiles(m):
    m.validate()
    assert np.isclose(m.cell_areas.sum(), m.domain.area, rtol=1e-12)


# --------------------------------------------------------------- two Y's become one X


def test_two_y_junctions_become_one_x():
    m, P, Q = t1_grid(length=0.1)
    m.validate()
    assert m.n_nodes == 26 and m.n_cells == 16
    # Before: interior nodes P and Q are Y's (three corners each, angles about 90°, 135°, 135°),
    # so n = 3; the interior cells have 4, 5, 5 and 4 corners, so v = 4.5.
    before = compute_metrics(m, n_boot=0)
    assert before.n == 3.0 and before.v == 4.5
    r = at_resolution(m, 0.2)
    assert isinstance(r, Resolved)
    assert (r.r_min, r.merged_nodes, r.dropped_cells, r.unmerged_pinches, r.orphaned_nodes) == (0.2, 1, 0, 0, 0)
    out = r.mosaic
    check_tiles(out)
    # P and Q merge at their mean, the centre (2, 2): the plain grid, with an X of four cells there
    same_points(out.nodes, synth.square_lattice(4, 4).nodes, atol=1e-15)
    centre = np.flatnonzero(np.hypot(*(out.nodes - 2.0).T) < 1e-12)
    assert len(centre) == 1 and out.node_cell_counts[centre[0]] == 4
    assert out.n_edges == m.n_edges - 1 and out.n_cells == 16
    after = compute_metrics(out, n_boot=0)
    assert after.n == 4.0 and after.v == 4.0
    assert r.input_cells.tolist() == list(range(16))


def test_shorter_r_min_changes_nothing():
    m, _, _ = t1_grid(length=0.1)
    pq = float(m.edge_lengths.min())  # |PQ| = 0.1 up to rounding
    assert np.isclose(pq, 0.1, rtol=1e-12)
    for r_min in (0.05, pq):  # strictly shorter edges contract: an edge of length r_min stays
        r = at_resolution(m, r_min)
        assert r.mosaic is m and r.merged_nodes == 0 and r.dropped_cells == 0
    r = at_resolution(m, 0.1000001)
    assert r.mosaic is not m and r.merged_nodes == 1


def test_zero_r_min_returns_the_same_object():
    m, _, _ = t1_grid()
    r = at_resolution(m, 0)
    assert r.mosaic is m
    assert r.to_dict() == {"r_min": 0.0, "merged_nodes": 0, "dropped_cells": 0, "unmerged_pinches": 0,
                           "orphaned_nodes": 0}
    assert r.input_cells.tolist() == list(range(m.n_cells))


# --------------------------------------------------------------- chains


def test_chain_of_three_short_edges_merges_at_the_mean_of_its_four_ends():
    s = 0.05
    A, B, C, D = (2 - 1.5 * s, 2.0), (2 - 0.5 * s, 2 + 0.5 * s), (2 + 0.5 * s, 2 - 0.5 * s), (2 + 1.5 * s, 2.0)
    m = grid_with_centre(
        tl=[(1, 2), A, B, (2, 3), (1, 3)],
        tr=[(3, 2), (3, 3), (2, 3), B, C, D],
        bl=[(1, 1), (2, 1), C, B, A, (1, 2)],
        br=[(2, 1), (3, 1), (3, 2), D, C],
    )
    m.validate()
    # |AB| = |CD| = s·√5/2 ≈ 0.0559, |BC| = s·√2 ≈ 0.0707
    r = at_resolution(m, 0.1)
    assert r.merged_nodes == 3 and r.dropped_cells == 0
    check_tiles(r.mosaic)
    mean = np.mean([A, B, C, D], axis=0)
    assert np.allclose(mean, [2, 2])
    grid = synth.square_lattice(4, 4).nodes
    expected = np.vstack([grid[(grid != 2.0).any(axis=1)], mean])  # the grid, its centre at the mean
    same_points(r.mosaic.nodes, expected, atol=1e-15)
    # between the two lengths: AB and CD contract, BC stays, so two nodes remain at the pairs' means
    r = at_resolution(m, 0.06)
    assert r.merged_nodes == 2
    check_tiles(r.mosaic)
    for pair in ((A, B), (C, D)):
        p = np.mean(pair, axis=0)
        assert np.hypot(*(r.mosaic.nodes - p).T).min() < 1e-15


# --------------------------------------------------------------- the domain boundary


def test_boundary_node_and_its_short_inner_neighbour_do_not_move():
    s = 0.05
    # the inner node (2, 1) moved to (2, s), next to the boundary node (2, 0); and the boundary
    # node (1, 0) moved to (s, 0), next to the corner (0, 0): two short edges touching the frame
    moved = {(2, 1): (2, s), (1, 0): (s, 0)}
    m, _, _ = t1_grid(length=0.1, moved=moved)
    m.validate()
    assert m.node_on_boundary[[np.flatnonzero((m.nodes == p).all(axis=1))[0] for p in [(2, 0), (s, 0), (0, 0)]]].all()
    r = at_resolution(m, 0.09)  # only the two edges touching the frame are shorter: nothing contracts
    assert r.mosaic is m and r.merged_nodes == 0
    r = at_resolution(m, 0.2)  # now PQ contracts too, and only PQ
    assert r.merged_nodes == 1
    out = r.mosaic
    check_tiles(out)
    for p in [(2, 0), (2, s), (0, 0), (s, 0)]:
        assert has_point(out, p), p  # exactly where they were
    ends = {tuple(out.nodes[i]) for i in out.edges.ravel()}
    assert {(2.0, 0.0), (2.0, s)} <= ends and out.n_edges == m.n_edges - 1


# --------------------------------------------------------------- dropped cells, spikes, pinches


def triangle_grid(s=0.05):
    """The centre as a small triangle a, b, c; |bc| = 2s, |ab| = |ac| = s√5."""
    a, b, c = (2.0, 2 + s), (2 - s, 2 - s), (2 + s, 2 - s)
    rings = grid_rings()
    rings[(1, 2)] = [(1, 2), b, a, (2, 3), (1, 3)]
    rings[(2, 2)] = [(3, 2), (3, 3), (2, 3), a, c]
    rings[(1, 1)] = [(1, 1), (2, 1), c, b, (1, 2)]
    rings[(2, 1)] = [(2, 1), (3, 1), (3, 2), c]
    return Mosaic.from_polygons([*rings.values(), [b, c, a]], domain=(0, 0, 4, 4)), (a, b, c)


def test_triangle_with_all_edges_short_is_dropped():
    s = 0.05
    m, (a, b, c) = triangle_grid(s)
    m.validate()
    assert m.n_cells == 17 and m.n_nodes == 27
    r = at_resolution(m, 0.15)
    assert (r.merged_nodes, r.dropped_cells, r.orphaned_nodes) == (2, 1, 0)
    out = r.mosaic
    check_tiles(out)
    assert out.n_cells == 16 and out.n_nodes == 25
    assert r.input_cells.tolist() == list(range(16))  # the triangle was the last cell
    mean = np.mean([a, b, c], axis=0)
    assert np.allclose(mean, [2, 2 - s / 3])
    assert np.hypot(*(out.nodes - mean).T).min() < 1e-15


def test_triangle_with_one_short_edge_collapses_too():
    s = 0.05
    m, (a, b, c) = triangle_grid(s)
    r = at_resolution(m, 0.105)  # only bc (0.1) is shorter; ab = ac = 0.1118
    assert (r.merged_nodes, r.dropped_cells) == (1, 1)
    out = r.mosaic
    check_tiles(out)
    assert has_point(out, a) and np.hypot(*(out.nodes - [2, 2 - s]).T).min() < 1e-15


def test_explicit_interior_flags_are_kept_for_surviving_cells():
    m, _ = triangle_grid()
    flags = np.zeros(m.n_cells, bool)
    flags[[0, 5, 16]] = True
    r = at_resolution(m.with_interior(flags), 0.15)
    assert r.mosaic.interior_explicit
    np.testing.assert_array_equal(r.mosaic.interior, flags[r.input_cells])
    # without explicit flags the new mosaic computes them from its domain
    r = at_resolution(m, 0.15)
    assert not r.mosaic.interior_explicit and int(r.mosaic.interior.sum()) == 4


def test_needle_cell_leaves_a_spike_that_is_removed():
    # a needle D = (a1, a2, b) with a short base a1a2 on the crack between C (above) and E (below);
    # b lies on C and D only, so when a1, a2 merge D collapses and C's ring goes a, b, a
    a1, a2, b = (1.45, 1.0), (1.55, 1.0), (1.5, 1.8)
    E = [(0, 0), (3, 0), (3, 1), a2, a1, (0, 1)]
    C = [(0, 1), a1, b, a2, (3, 1), (3, 2), (0, 2)]
    D = [a1, a2, b]
    m = Mosaic.from_polygons([E, C, D], domain=(0, 0, 3, 2))
    m.validate()
    r = at_resolution(m, 0.2)
    assert (r.merged_nodes, r.dropped_cells, r.orphaned_nodes) == (1, 1, 1)
    assert m.n_nodes == r.mosaic.n_nodes + r.merged_nodes + r.orphaned_nodes
    out = r.mosaic
    check_tiles(out)
    assert not has_point(out, b)
    np.testing.assert_allclose(sorted(out.cell_areas), [3.0, 3.0], rtol=1e-12)


def test_pinch_is_refused_and_counted():
    # C is a U round the pocket cell B, whose mouth a1a2 (0.1 long) is shared with D above.
    # Merging a1, a2 would make C touch itself there; the merge is refused. The short edge cc'
    # on the crack between C and D merges as usual.
    a1, a2 = (2.45, 2.0), (2.55, 2.0)
    b1, b2, b3, b4 = (2.0, 1.5), (2.0, 1.0), (3.0, 1.0), (3.0, 1.5)
    c, c2 = (3.2, 2.0), (3.25, 2.0)
    B = [a1, b1, b2, b3, b4, a2]
    C = [(1, 0), (4, 0), (4, 2), c2, c, a2, b4, b3, b2, b1, a1, (1, 2)]
    D = [(1, 2), a1, a2, c, c2, (4, 2), (4, 3), (1, 3)]
    m = Mosaic.from_polygons([B, C, D], domain=(1, 0, 4, 3))
    m.validate()
    r = at_resolution(m, 0.2)
    assert (r.merged_nodes, r.dropped_cells, r.unmerged_pinches) == (1, 0, 1)
    out = r.mosaic
    check_tiles(out)
    assert has_point(out, a1) and has_point(out, a2)
    assert not has_point(out, c) and np.hypot(*(out.nodes - [3.225, 2.0]).T).min() < 1e-15
    assert r.to_dict()["unmerged_pinches"] == 1
    # the pinch alone: nothing changes, the same object comes back
    D1 = [(1, 2), a1, a2, (4, 2), (4, 3), (1, 3)]
    C1 = [(1, 0), (4, 0), (4, 2), a2, b4, b3, b2, b1, a1, (1, 2)]
    m1 = Mosaic.from_polygons([B, C1, D1], domain=(1, 0, 4, 3))
    r1 = at_resolution(m1, 0.2)
    assert r1.mosaic is m1 and r1.unmerged_pinches == 1 and r1.merged_nodes == 0


# --------------------------------------------------------------- random mosaics, invariance, inputs


def _gap_r_min(m, lo=0.05, hi=0.25):
    """An r_min far from every edge length: the middle of the widest gap between lo and hi · cell size."""
    scale = np.sqrt(m.domain.area / m.n_cells)
    L = np.sort(m.edge_lengths[(m.edge_lengths > lo * scale) & (m.edge_lengths < hi * scale)])
    k = int(np.argmax(np.diff(L)))
    return 0.5 * (L[k] + L[k + 1]), 0.5 * (L[k + 1] - L[k])


def test_poisson_voronoi_stays_a_valid_tiling():
    m = synth.poisson_voronoi(500, size=20.0, rng=4)
    r_min, _ = _gap_r_min(m)
    r = at_resolution(m, r_min)
    n_short_inner = int(((m.edge_lengths < r_min) & ~m.node_on_boundary[m.edges].any(axis=1)).sum())
    assert 0 < r.merged_nodes <= n_short_inner
    check_tiles(r.mosaic)
    # no inner edge shorter than r_min is left (none was refused); a merge makes no new short edge
    # here, so a second pass changes nothing
    out = r.mosaic
    inner = ~out.node_on_boundary[out.edges].any(axis=1)
    assert r.unmerged_pinches == 0 and not ((out.edge_lengths < r_min) & inner).any()
    assert m.n_nodes == out.n_nodes + r.merged_nodes + r.orphaned_nodes
    assert m.n_cells == out.n_cells + r.dropped_cells


@pytest.mark.parametrize("which", ["voronoi", "triangle"])
def test_translation_rotation_and_scale_give_the_same_counts(which):
    if which == "voronoi":
        m = synth.poisson_voronoi(300, size=10.0, rng=7)
        r_min, gap = _gap_r_min(m)
        assert gap > 1e-6 * r_min
    else:
        m, _ = triangle_grid()
        r_min = 0.15
    base = at_resolution(m, r_min)
    t = np.deg2rad(33.0)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    for A, b, k in [(np.eye(2), (1e6, -1e6), 1.0), (R, (0, 0), 1.0), (R, (1e6, 1e6), 1.0), (3.0 * R, (5, 0), 3.0)]:
        mt = m.transformed(A, b)
        rt = at_resolution(mt, k * r_min)
        counts = lambda x: (x.merged_nodes, x.dropped_cells, x.unmerged_pinches, x.orphaned_nodes,  # noqa: E731
                            x.mosaic.n_nodes, x.mosaic.n_cells, x.mosaic.n_edges)
        assert counts(rt) == counts(base)
        np.testing.assert_array_equal(rt.input_cells, base.input_cells)
        np.testing.assert_allclose(rt.mosaic.nodes, base.mosaic.nodes @ A.T + b, atol=1e-8 * 1e6 * k, rtol=0)
        check_tiles(rt.mosaic)


def test_input_is_not_modified():
    m, _ = triangle_grid()
    m.node_on_boundary  # noqa: B018 - cache a derived value too
    before = {k: np.array(getattr(m, k)) for k in ("nodes", "cell_nodes", "cell_offsets", "interior",
                                                   "node_on_boundary", "edges", "edge_lengths")}
    domain = m.domain
    r = at_resolution(m, 0.15)
    assert r.mosaic is not m
    for k, v in before.items():
        np.testing.assert_array_equal(getattr(m, k), v)
    assert m.domain.equals(domain) and not m.interior_explicit
    assert not m.nodes.flags.writeable and not r.mosaic.nodes.flags.writeable
    assert not r.input_cells.flags.writeable
    assert r.mosaic.units == m.units and r.mosaic.domain.equals(m.domain)


@pytest.mark.parametrize("bad", [-0.1, -1, float("nan"), float("inf"), -float("inf"), np.nan, None, "0.1", True])
def test_invalid_r_min_raises(bad):
    m, _, _ = t1_grid()
    with pytest.raises(ParameterError, match="r_min must be a finite number >= 0"):
        at_resolution(m, bad)


def test_numpy_types_are_accepted():
    m, _, _ = t1_grid()
    assert at_resolution(m, np.float32(0.2)).merged_nodes == 1
    assert at_resolution(m, np.int64(0)).mosaic is m
