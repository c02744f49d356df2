"""p, d_H and d_M against mathematics and an independent construction (shapely's Voronoi and distances)."""

import numpy as np
import pytest
import shapely
from shapely.geometry import MultiPoint

from crackvision import Mosaic
from crackvision import metrics as M
from crackvision import synth
from crackvision.hausdorff import window_cells

SQ3 = np.sqrt(3.0)


def _rotation(deg):
    t = np.deg2rad(deg)
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def _jittered(m, amplitude, rng):
    """The mosaic with every node off the domain boundary moved by up to `amplitude` (uniform in a disk)."""
    g = np.random.default_rng(rng)
    x = m.nodes.copy()
    free = ~m.node_on_boundary
    r = amplitude * np.sqrt(g.uniform(0, 1, free.sum()))
    a = g.uniform(0, 2 * np.pi, free.sum())
    x[free] += np.column_stack([r * np.cos(a), r * np.sin(a)])
    return m.with_nodes(x)


def _l_shaped(m):
    """`m` clipped to an L-shaped (non-convex) region of its domain."""
    from shapely.geometry import Polygon

    x0, y0, x1, y1 = m.domain.bounds
    w, h = x1 - x0, y1 - y0
    region = Polygon([(x0, y0), (x1, y0), (x1, y0 + 0.45 * h), (x0 + 0.45 * w, y0 + 0.45 * h), (x0 + 0.45 * w, y1),
                      (x0, y1)])
    parts = shapely.get_parts(shapely.intersection(m.to_polygons(), region))
    return Mosaic.from_polygons([p for p in parts if p.geom_type == "Polygon" and p.area > 0], domain=region)


def _cell_size(m):
    return float(np.sqrt(m.cell_areas[m.interior].mean()))


# ---------------------------------------------------------------------------
# an independent d_H and d_M: shapely's Voronoi polygons, overlay and distances, sampled at a fine step


def _reference(m, step):
    polys = m.to_polygons()
    domain = m.domain
    interior = np.asarray(m.interior)
    # core cells by geometry: interior cells that every cell touching them (even at a point) is interior
    tree = shapely.STRtree(polys)
    pairs = tree.query(polys, predicate="intersects")
    core = interior.copy()
    np.logical_and.at(core, pairs[0], interior[pairs[1]])
    window = shapely.union_all(polys[core if core.any() else interior])
    cracks = shapely.difference(shapely.union_all(shapely.boundary(polys)), domain.boundary)
    edges = shapely.voronoi_polygons(MultiPoint(m.cell_centroids), extend_to=domain, only_edges=True)
    voronoi = shapely.intersection(edges, domain)

    def sample(lines):
        lines = shapely.intersection(lines, window)
        pts = []
        for part in shapely.get_parts(lines):
            if part.geom_type != "LineString" or part.length == 0:
                continue
            n = int(np.ceil(part.length / step))
            t = (np.arange(n) + 0.5) / n  # midpoints of n equal pieces: length-weighted samples
            pts.append(shapely.get_coordinates(shapely.line_interpolate_point(part, t, normalized=True)))
        return np.concatenate(pts)

    da = shapely.distance(shapely.points(sample(cracks)), voronoi)
    db = shapely.distance(shapely.points(sample(voronoi)), cracks)
    return max(da.max(), db.max()), np.concatenate([da, db]).mean()


@pytest.mark.parametrize(
    "make",
    [
        lambda: synth.poisson_voronoi(60, size=1.0, rng=7),
        lambda: synth.poisson_voronoi(150, size=(3.0, 2.0), rng=3).transformed(_rotation(25), (1e6, -2e6)),
        lambda: synth.brick_wall(9, 9, width=2, height=1).transformed(_rotation(30), (0.3, 0.1)),  # cocircular
        lambda: synth.brick_wall(domain=(0, 0, 12, 10), width=3, height=1, rotation=17),
        lambda: _jittered(synth.square_lattice(domain=(0, 0, 10, 10), rotation=12, offset=(0.3, 0.2)), 0.1, 4),
        lambda: _l_shaped(synth.poisson_voronoi(400, size=2.0, rng=8)),  # a non-convex region of interest
    ],
)
def test_d_h_and_d_m_agree_with_an_independent_construction(make):
    m = make()
    h = M.hausdorff_to_voronoi(m, mean_spacing=0.01 * _cell_size(m))
    step = h.delta / 4
    d_ref, mean_ref = _reference(m, step)
    # the reference samples a lower bound of the sup (within step / 2); d_H is within δ/2 below the sup
    assert abs(h.d_H - d_ref) <= step / 2 + h.delta / 2 + 1e-9 * _cell_size(m)
    assert h.d_M == pytest.approx(mean_ref, rel=2e-3, abs=1e-4 * _cell_size(m))


def test_d_m_default_quadrature_is_close_to_a_fine_one():
    for m in (synth.poisson_voronoi(300, size=1.0, rng=1), synth.brick_wall(10, 10, width=3, height=1)):
        s = _cell_size(m)
        fine = M.hausdorff_to_voronoi(m, mean_spacing=0.002 * s).d_M
        assert M.hausdorff_to_voronoi(m).d_M == pytest.approx(fine, abs=0.002 * s)


def test_d_m_sampled_for_many_segments_reports_an_honest_error():
    m = synth.poisson_voronoi(3000, size=1.0, rng=5)
    every = M.hausdorff_to_voronoi(m)
    assert every.d_M_se == 0.0
    sampled = M.hausdorff_to_voronoi(m, mean_segments=2000)
    assert sampled.d_M_se > 0
    assert abs(sampled.d_M - every.d_M) <= 4 * sampled.d_M_se
    assert sampled.d_H == every.d_H


# ---------------------------------------------------------------------------
# lattices: exact answers


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("kind", ["square", "hexagon"])
def test_jittered_lattices_are_voronoi_within_the_jitter(kind, seed):
    g = np.random.default_rng(seed)
    rotation = float(g.uniform(0, 90))
    offset = (1e6 + g.uniform(0, 1), -1e6 + g.uniform(0, 1))
    make = synth.square_lattice if kind == "square" else synth.hexagon_lattice
    box = (offset[0] - 6, offset[1] - 6, offset[0] + 6, offset[1] + 6)
    exact = make(domain=box, rotation=rotation, offset=offset)
    s = _cell_size(exact)
    m = _jittered(exact, 0.002 * s, seed)
    r = M.compute_metrics(m, n_boot=0)
    assert r.p == 0.0
    assert r.d_H < 0.01 * s and r.d_M < 0.01 * s
    assert r.d_H_rel < 0.01 and r.d_M_rel < 0.01


def test_exact_square_grid_at_x_junctions_is_voronoi():
    m = synth.square_lattice(domain=(0, 0, 12, 12), rotation=12, offset=(0.25, 0.4))
    r = M.compute_metrics(m, n_boot=0)
    assert r.p == 0.0 and r.d_H <= r.params["delta"] / 2 and r.d_M <= 1e-9


@pytest.mark.parametrize("seed", range(5))
def test_jittered_brick_walls_stay_near_the_exact_wall(seed):
    exact = synth.brick_wall(10, 10, width=3, height=1)
    s = _cell_size(exact)
    ref = M.compute_metrics(exact, n_boot=0)
    m = _jittered(exact, 0.002 * s, seed)
    r = M.compute_metrics(m, n_boot=0)
    assert abs(r.p - ref.p) <= 0.01
    assert abs(r.d_H - ref.d_H) <= 0.01 * s and abs(r.d_M - ref.d_M) <= 0.01 * s


def test_d_h_is_attained_between_a_crack_and_the_voronoi_diagram():
    m = _jittered(synth.brick_wall(10, 10, width=3, height=1), 0.05, 3)
    h = M.hausdorff_to_voronoi(m)
    a, b = h.location
    assert np.hypot(*(a - b)) == pytest.approx(h.d_H, abs=1e-12)
    cracks = shapely.difference(shapely.union_all(shapely.boundary(m.to_polygons())), m.domain.boundary)
    edges = shapely.voronoi_polygons(MultiPoint(m.cell_centroids), extend_to=m.domain, only_edges=True)
    assert shapely.distance(shapely.Point(a), cracks) <= 1e-9
    assert shapely.distance(shapely.Point(b), edges) <= 1e-9


@pytest.mark.parametrize("rotation, ox, oy", [(0, 0, 0), (11, 0.3, 0.6), (29, 0.77, 0.1), (45, 0.5, 0.5),
                                              (60, 0.01, 0.99), (83, 0.4, 0.2)])
def test_clipped_honeycomb_has_d_h_zero(rotation, ox, oy):
    # truncated border cells have biased centroids; the window keeps them out, whatever the clipping
    m = synth.hexagon_lattice(domain=(0, 0, 14, 12), rotation=rotation, offset=(ox, oy))
    h = M.hausdorff_to_voronoi(m)
    assert h.window == "core"
    assert h.d_H <= h.delta / 2 and h.d_M <= h.delta / 2


@pytest.mark.parametrize("seed", range(4))
def test_moving_one_node_moves_d_h_continuously(seed):
    m = _jittered(synth.hexagon_lattice(domain=(0, 0, 14, 12), rotation=7), 0.05, seed)
    s = _cell_size(m)
    h = M.hausdorff_to_voronoi(m)
    g = np.random.default_rng(seed)
    # the node nearest the point where d_H is attained, and three others in the window
    win, _ = window_cells(m)
    in_win = np.unique(m.cell_nodes[np.isin(m.corner_cell, np.flatnonzero(win))])
    at = int(np.argmin(np.hypot(*(m.nodes - h.location[0]).T)))
    for node in [at, *g.choice(in_win, 3, replace=False)]:
        for eps in (1e-4 * s, 1e-3 * s, 1e-2 * s):
            x = m.nodes.copy()
            angle = g.uniform(0, 2 * np.pi)
            x[node] += eps * np.array([np.cos(angle), np.sin(angle)])
            moved = M.hausdorff_to_voronoi(m.with_nodes(x), delta=h.delta)
            assert abs(moved.d_H - h.d_H) <= 3 * eps + h.delta, (node, eps)


# ---------------------------------------------------------------------------
# p and its tolerance


def test_p_with_a_tiny_tolerance_keeps_the_exact_values():
    # bricks 3 x 1: exactly the triangles whose opposite brick is interior are non-empty (test_metrics, by hand)
    m = synth.brick_wall(6, 7, width=3, height=1)
    exact = M.delaunay_emptiness(m, eps_p=1e-9)
    assert exact.p == M.delaunay_emptiness(m).p  # 0.375 / 1.625 is far outside 1 %
    # 2 x 1 bricks and squares: the fourth centroid lies exactly on the circle, so not inside
    assert M.delaunay_emptiness(synth.brick_wall(8, 8, width=2, height=1), eps_p=1e-9).p == 0.0
    assert M.delaunay_emptiness(synth.square_lattice(8, 8), eps_p=1e-9).p == 0.0


def test_p_tolerance_keeps_a_jittered_square_grid_at_zero():
    m = _jittered(synth.square_lattice(domain=(0, 0, 12, 12), rotation=12, offset=(0.2, 0.3)), 0.002, 1)
    assert M.delaunay_emptiness(m).p == 0.0
    # without the tolerance the nearly cocircular fourth centroids flip about half the triangles
    assert M.delaunay_emptiness(m, eps_p=1e-9).p > 0.2


def test_p_is_unchanged_by_a_far_origin():
    m = _jittered(synth.brick_wall(8, 8, width=3, height=1), 0.05, 2)
    far = m.transformed(np.eye(2), (3e7, -5e7))
    assert M.delaunay_emptiness(far).p == M.delaunay_emptiness(m).p


def test_invalid_tolerances_are_rejected():
    m = synth.hexagon_lattice(6, 6)
    for bad in (-0.1, 1.0, np.nan):
        with pytest.raises(M.ParameterError, match="eps_p"):
            M.compute_metrics(m, eps_p=bad, n_boot=0)
    for kw in ({"mean_spacing": 0}, {"mean_segments": 1}):
        with pytest.raises(M.ParameterError, match=next(iter(kw))):
            M.hausdorff_to_voronoi(m, **kw)


def test_new_parameters_are_in_the_result():
    m = synth.poisson_voronoi(200, size=1.0, rng=2)
    d = M.compute_metrics(m, n_boot=0, eps_p=0.02, r_min=0.001).to_dict()
    assert d["params"]["eps_p"] == 0.02 and d["params"]["r_min"] == 0.001
    assert d["params"]["d_H_window"] == "core"
    assert d["resolution"]["r_min"] == 0.001
    a, b = np.array(d["d_H_at"])
    assert np.hypot(*(a - b)) == pytest.approx(d["d_H"], rel=1e-9)
    assert d["d_M_rel"] == pytest.approx(d["d_M"] / np.sqrt(m.cell_areas[m.interior].mean()))
