"""Junctions and rings from hand-drawn label images, and the renderer's ground truth."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from crackvision.image.graph import junction_corners, mosaic_from_labels
from crackvision.image.mask import crack_width, detect_polarity
from crackvision.image.skeleton import partition_cells
from crackvision.render import render_mosaic
from crackvision.synth import brick_wall, square_lattice


def test_t_junction_and_frame_nodes():
    # cell 1 on top, cells 2 and 3 below meeting it in a T
    lab = np.ones((30, 40), np.int32)
    lab[15:, :20] = 2
    lab[15:, 20:] = 3
    m, _ = mosaic_from_labels(lab, crack_width=2.0, refine=False)
    m.validate()
    assert sorted(m.cell_areas.tolist()) == [300.0, 300.0, 600.0]
    assert [20.0, 15.0] in m.nodes.tolist()  # the T
    assert not m.interior.any()


def test_four_cells_meeting_make_one_x_node():
    lab = np.ones((40, 40), np.int32)
    lab[:20, 20:] = 2
    lab[20:, :20] = 3
    lab[20:, 20:] = 4
    ij, _ = junction_corners(lab)
    assert [20, 20] in ij.tolist()
    m, _ = mosaic_from_labels(lab, crack_width=2.0, refine=False)
    assert (m.node_cell_counts == 4).sum() == 1


@pytest.mark.parametrize("offset, merged", [(1, True), (6, False)])
def test_close_y_pair_merges_only_below_the_crack_width(offset, merged):
    # two Y's `offset` px apart on a vertical line; crack width 3
    lab = np.ones((60, 60), np.int32)
    lab[:, 30:] = 2
    lab[30:, :30] = 3
    lab[30 + offset:, 30:] = 4
    pad = np.zeros((80, 80), np.int32)  # surround by a fifth cell so that the four are interior
    pad[:] = 5
    pad[10:70, 10:70] = lab
    m, _ = mosaic_from_labels(pad, crack_width=3.0, refine=False)
    counts = m.node_cell_counts[m.interior_nodes | (m.node_cell_counts >= 3)]
    assert (4 in counts.tolist()) == merged


def test_spur_makes_no_cell_and_no_node():
    mask = np.zeros((60, 60), bool)
    mask[29:32, :] = True       # a crack across
    mask[:29, 29:32] = True     # a crack up from it (a T)
    mask[40:50, 14:17] = True   # a spur hanging in the lower cell, touching nothing
    mask[31:41, 44:47] = True   # a spur from the crack into the lower cell
    part = partition_cells(mask, crack_width=3.0)
    assert part.n_cells == 3
    m, _ = mosaic_from_labels(part.labels, crack_width=3.0)
    assert m.n_cells == 3
    inside = ~m.node_on_boundary
    assert inside.sum() == 1 and m.node_cell_counts[inside].tolist() == [3]  # only the T, no spur node
    assert m.n_nodes == 1 + 3 + 4  # the T, three cracks meeting the frame, four image corners


def test_small_compact_cell_is_kept_and_thin_sliver_is_not():
    """A cell far below 1 % of the median area is kept if it holds a disk 2 w across.

    Four large cells (about 196 px square, so 1 % of the median is about 380 px²), a
    small square cell 18 px across (324 px², ground disk 18 px = 4.5 w) cut off in one
    corner, and a strip of ground 5 px wide (< 1.5 w: the gap closing fills it).
    """
    w = 4
    mask = np.zeros((400, 400), bool)
    mask[198:202, :] = True
    mask[:, 198:202] = True
    mask[40:44, 40:66] = True    # the small cell: ground [44, 62) x [44, 62) inside cracks 4 px wide
    mask[62:66, 40:66] = True
    mask[40:66, 40:44] = True
    mask[40:66, 62:66] = True
    mask[300:304, 250:330] = True   # a thin strip of ground [304, 309) between two cracks
    mask[309:313, 250:330] = True
    part = partition_cells(mask, crack_width=w)
    assert part.n_cells == 5
    assert part.labels[53, 53] not in (0, part.labels[100, 100])   # its own cell
    assert part.labels[306, 290] == part.labels[350, 290]   # the strip is not a cell


def test_crack_width_and_polarity_of_a_drawn_grid():
    g = np.ones((100, 100), np.float32)
    for k in (20, 50, 80):
        g[k - 2:k + 3, :] = 0
        g[:, k - 2:k + 3] = 0
    assert crack_width(g < 0.5) == pytest.approx(5.0, abs=0.6)
    assert detect_polarity(g) == "dark" and detect_polarity(1 - g) == "light"


def test_render_returns_truth_in_pixels_and_draws_cracks_only_inside():
    mos = brick_wall(4, 3, width=2.0, height=1.0)
    img, truth = render_mosaic(mos, px_per_unit=40.0, crack_width=4, rng=0)
    assert img.shape == (120, 320) and img.dtype == np.uint8
    assert truth.units == "px" and truth.domain.bounds == (0.0, 0.0, 320.0, 120.0)
    assert np.allclose(truth.cell_areas, mos.cell_areas * 1600)
    # the pixel at the centre of a crack is dark, the centre of a brick is light
    assert img[40, 100] < 100 and img[20, 40] > 150


def test_render_polarity_noise_jpeg_and_seed():
    mos = square_lattice(domain=(0, 0, 120, 100), side=30.0)
    a, _ = render_mosaic(mos, crack_width=3, polarity="light", noise=0.05, jpeg=80, rng=3)
    b, _ = render_mosaic(mos, crack_width=3, polarity="light", noise=0.05, jpeg=80, rng=3)
    assert np.array_equal(a, b)
    assert a[15, 30] > 150 and a[50, 50] < 120  # light crack at x = 30, dark cell


@pytest.mark.parametrize("width, supersample", [(w, ss) for w in (1.0, 1.5, 3.0, 5.5, 8.0) for ss in (1, 2, 4)
                                                if w * ss >= 1])   # narrower than one drawing pixel: 1 px
def test_render_draws_cracks_as_wide_as_asked(width, supersample):
    """The ink of the image equals the area of the crack network dilated by w/2 (shapely buffer)."""
    import shapely

    from crackvision.render import CRACK, GROUND
    from crackvision.synth import poisson_voronoi

    mos = poisson_voronoi(12, size=(300, 240), rng=4)
    img, truth = render_mosaic(mos, crack_width=width, supersample=supersample, rng=0)
    g8, c8 = np.round(GROUND * 255), np.round(CRACK * 255)   # the 8-bit ground and crack levels
    ink = (g8 - img.astype(np.float64)) / (g8 - c8)
    e = truth.edges[(truth.edge_cells >= 0).all(axis=1)]
    net = shapely.multilinestrings(list(truth.nodes[e]))
    area = shapely.intersection(net.buffer(width / 2, quad_segs=32), truth.domain).area
    length = net.length
    # ink / length is the mean crack width: within 0.1 px of w (OpenCV's thick lines were 0.2-2 px wider)
    assert abs(ink.sum() - area) <= 0.1 * length


def _t_beside_a_t(rot: float, phi: float, gap: float, L: float = 240.0):
    """Crack H straight through P; crack B ends on H at P (angle phi); crack C ends on B at Q, gap from P.

    Returns the mosaic (framed by a ring of cells, so the cells inside are interior) and, for
    Q and P, a point inside the cell that sees the crack run straight through it.
    """
    import shapely

    from crackvision.mosaic import Mosaic

    t, a = np.deg2rad(rot), np.deg2rad(phi)
    d = np.array([np.cos(t), np.sin(t)])
    n = np.array([-d[1], d[0]])
    P = np.array([L / 2, L / 2])
    dB = np.cos(a) * d + np.sin(a) * n
    nB = np.array([-dB[1], dB[0]])
    Q = P + gap * dB
    inside = shapely.box(20, 20, L - 20, L - 20)
    cracks = [[P - 300 * d, P + 300 * d], [P, P + 300 * dB], [Q, Q + 300 * nB]]
    segs = [np.asarray(shapely.LineString(s).intersection(inside).coords) for s in cracks]
    c = [(20, 20), (L - 20, 20), (L - 20, L - 20), (20, L - 20)]
    frame = [(0, 0), (L, 0), (L, L), (0, L)]
    segs += [[c[i], c[(i + 1) % 4]] for i in range(4)] + [[c[i], frame[i]] for i in range(4)]
    return Mosaic.from_segments(segs, domain=(0, 0, L, L)), [(Q, Q - 25 * nB + 25 * dB), (P, P - 30 * n)]


@pytest.mark.parametrize("rot, phi, gap", [(33, 57, 4.0), (33, 57, 5.0), (17, 75, 4.0)])
def test_t_beside_a_t_on_the_same_straight_crack_stays_straight(rot, phi, gap):
    # Q is 1.3-1.7 crack widths from P along B: the edge QP is too short for a line fit, and
    # P's own lines (the two halves of H) are parallel, so P was left a pixel off B and the
    # straight angle at Q turned into a corner (58 degrees, Q and P merged). Both must stay
    # straight angles, 180 +- 10 degrees, in the cells that see their crack run on.
    import shapely

    from crackvision.image import extract_mosaic

    truth, checks = _t_beside_a_t(rot, phi, gap)
    img, _ = render_mosaic(truth, crack_width=3.0, rng=0)
    m, _ = extract_mosaic(img)
    ang = np.degrees(m.corner_angles)
    nodes = m.nodes[m.cell_nodes]
    owner = np.repeat(np.arange(m.n_cells), np.diff(m.cell_offsets))
    for x, inside in checks:
        k = int(np.flatnonzero(shapely.contains_xy(m.to_polygons(), *inside))[0])
        sel = (np.hypot(*(nodes - x).T) < 3.0) & (owner == k)
        assert sel.sum() == 1, f"one node of the cell near {x.round(1)}"
        assert abs(ang[sel][0] - 180.0) < 10.0, f"angle at {x.round(1)}: {ang[sel][0]:.1f} (a straight crack)"


def _wedge_beside_a_t(rot: float, phi: float, gap: float, L: float = 240.0):
    """Crack H; crack B ends on H at P, phi degrees from it (a wedge); crack C ends on H at Q, gap before P."""
    import shapely

    from crackvision.mosaic import Mosaic

    t, a = np.deg2rad(rot), np.deg2rad(phi)
    d = np.array([np.cos(t), np.sin(t)])
    n = np.array([-d[1], d[0]])
    P = L / 2 + 30 * d
    Q = P - gap * d
    cracks = [[P - 300 * d, P + 300 * d], [P, P + 300 * (np.sin(a) * n - np.cos(a) * d)], [Q, Q - 300 * n]]
    inside = shapely.box(20, 20, L - 20, L - 20)
    segs = [np.asarray(shapely.LineString(s).intersection(inside).coords) for s in cracks]
    c = [(20, 20), (L - 20, 20), (L - 20, L - 20), (20, L - 20)]
    frame = [(0, 0), (L, 0), (L, L), (0, L)]
    segs += [[c[i], c[(i + 1) % 4]] for i in range(4)] + [[c[i], frame[i]] for i in range(4)]
    return Mosaic.from_segments(segs, domain=(0, 0, L, L)), P, Q


@pytest.mark.parametrize("rot, phi, gap", [(31, 20, 4.0), (31, 30, 4.0), (0, 20, 6.0)])
def test_wedge_tip_moves_past_its_shortest_edge(rot, phi, gap):
    # The ground of a wedge of angle phi ends w / (2 sin(phi/2)) = 2.9 w (phi = 20) short of its
    # tip P, where the junction of the labels sits; its shortest edge runs from there to the
    # T at Q, 1.3-2 w before P. The refinement must move it to P all the same (it stopped at
    # the shortest edge, 4-7.5 px off).
    from crackvision.image import extract_mosaic

    truth, P, Q = _wedge_beside_a_t(rot, phi, gap)
    assert min(np.hypot(*(truth.nodes - P).T)) < 1e-6 and min(np.hypot(*(truth.nodes - Q).T)) < 1e-6
    img, _ = render_mosaic(truth, crack_width=3.0, rng=0)
    m, _ = extract_mosaic(img)
    for x in (P, Q):
        assert np.hypot(*(m.nodes - x).T).min() < 1.5, f"no node within 1.5 px of {x.round(1)}"


def test_gap_shorter_than_two_crack_widths_is_bridged():
    # A 2 px crack with a 3 px gap: the far side of the gap lies inside the 2 w around the
    # crack end where its branch is traced, so it used to count as part of the branch and
    # the end was taken for a hair near a junction, left unjoined; the closing (radius
    # 2 px) does not join ends that thin either, and the two cells leaked into one.
    from crackvision.image.mask import bridge_gaps

    mask = np.zeros((40, 60), bool)
    mask[19:21, :25] = True
    mask[19:21, 28:] = True
    out, k = bridge_gaps(mask, 2.0)
    assert k >= 1 and out[19, 24:29].all()
    part = partition_cells(out, crack_width=2.0, bridge=False)
    assert part.n_cells == 2


def test_untangle_pulls_back_only_as_far_as_the_ring_needs():
    # A square whose two right-hand nodes the refinement moved so far that the ring
    # crosses itself; putting back the farther one alone does not untangle it, so both
    # go back, and then each moves out again as far as the ring stays simple.
    from crackvision.image.junctions import Rings
    from crackvision.image.repair import untangle

    pos0 = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    moved = np.array([[0, 0], [11.31, 13.05], [19.48, -4.92], [0, 10]])
    assert not shapely.Polygon(moved).is_valid
    out, pulled = untangle(pos0, moved, Rings(np.array([1]), np.arange(4), np.array([4])))
    assert shapely.Polygon(out).is_valid and pulled == 2
    kept = np.hypot(*(out[1] - pos0[1])) / np.hypot(*(moved[1] - pos0[1]))
    assert 0.5 < kept < 1.0


def test_contraction_removes_the_spike_it_leaves_in_a_ring():
    # Ring A reaches out to node 1 and back to node 6, which sits 0.5 px from node 0; the
    # short edge 0-6 of ring B merges them, and A would visit the merged node twice
    # (2, 0, 1, 0, 3): a spike of no area that makes A an invalid polygon.
    from crackvision.image.junctions import Rings
    from crackvision.image.repair import contract_short

    pos = np.array([[0, 0], [0, 5], [-5, -5], [5, -5], [0, 0], [0, 0], [0.5, 0], [0.25, -3]], float)
    rings = np.array([2, 0, 1, 6, 3, 0, 6, 7])
    sizes = np.array([5, 3])
    out, pos2, _, merged = contract_short(pos, Rings(np.array([1, 2]), rings, sizes), 1.0, np.zeros(len(pos), int))
    nodes, sizes2 = out.nodes, out.sizes
    assert merged == 1 and sizes2.tolist() == [3]   # B collapses to two nodes and is dropped
    a = nodes[:3]
    assert len(set(a.tolist())) == 3 and shapely.Polygon(pos2[a]).is_valid



@pytest.mark.parametrize("n", [1, 2, 3, 10, 11, 1001])
def test_histogram_median_is_numpys_median(n):
    from crackvision.image.mask import _hist_median

    for seed in range(20):
        a = np.random.default_rng(seed).integers(0, 256, n)
        assert _hist_median(np.bincount(a, minlength=256)) == np.median(a)


def test_rebuild_with_the_fit_cache_places_the_nodes_of_a_fresh_build():
    """A rebuild after merging two cells refits only the edges that changed, and its nodes are
    exactly those of a build from scratch (the cache holds fits, not approximations)."""
    from crackvision.image.network import merge_cells_across
    from crackvision.image.refine import EdgeFitCache
    from crackvision.synth import poisson_voronoi

    img, _ = render_mosaic(poisson_voronoi(40, size=(240.0, 200.0), rng=3), crack_width=4, blur=1.0, rng=1)
    grey = img.astype(np.float32) / 255.0   # cracks dark
    part = partition_cells(grey < 0.5, crack_width=4.0)
    cache = EdgeFitCache()
    m1, g1 = mosaic_from_labels(part.labels, crack_width=4.0, grey=grey, fit_cache=cache)
    first = cache.misses
    inner = np.flatnonzero((m1.edge_cells >= 0).all(axis=1))
    remove = np.zeros(len(m1.edges), bool)
    remove[inner[len(inner) // 2]] = True
    merged = merge_cells_across(g1.labels, g1.cell_labels, m1.edge_cells, remove)
    m2, _ = mosaic_from_labels(merged, crack_width=4.0, grey=grey, fit_cache=cache)
    m3, _ = mosaic_from_labels(merged, crack_width=4.0, grey=grey)
    assert np.array_equal(m2.nodes, m3.nodes) and np.array_equal(m2.cell_nodes, m3.cell_nodes)
    assert m2.n_cells == m1.n_cells - 1
    # only the edges that change are fitted again: the removed edge's two junctions go, and the
    # two pairs of edges that met there become two edges (a handful, not the mosaic's ~100)
    assert first > 50 and 0 < cache.misses - first <= 12 and cache.hits >= first - 12


def test_network_for_turns_a_reversed_path_and_picks_the_nearest_of_two_counterparts():
    """Each edge takes the traced path of the network's edge between the same cells, turned to run from
    its first node to its last; of two such edges, the one whose path lies nearest the chord."""
    from crackvision.image.network import CrackNetwork, network_for

    m = square_lattice(2, 2)
    e = 3                                    # nodes 1 -> 4, between cells 1 and 0
    a, b = m.nodes[m.edges[e, 0]], m.nodes[m.edges[e, 1]]
    bow = 0.5 * (a + b) + [0.1, 0.0]
    chords = CrackNetwork.of_chords(m)
    paths = chords.paths
    # the network's edge e runs the other way (4 -> 1) through the bow; a decoy between the same
    # two cells, listed first, lies far off the chord
    paths[e] = np.array([b, bow, a])
    decoy = np.array([a + [0.9, 0.0], b + [0.9, 0.0]])
    paths = [decoy] + paths
    sizes = np.array([len(p) for p in paths])
    width = np.arange(len(paths), dtype=float)
    net = CrackNetwork(np.vstack([m.edges[e], m.edges]), np.vstack([m.edge_cells[e], m.edge_cells]),
                       np.concatenate(paths), np.concatenate([[0], np.cumsum(sizes)]), width, width.copy(),
                       np.ones(len(paths), np.int64))
    out = network_for(m, net)
    assert np.array_equal(out.path(e), np.array([a, bow, b]))
    assert out.width[e] == width[e + 1]          # the bowed edge's, not the decoy's
    for k in range(len(m.edges)):                # every other edge keeps its chord
        if k != e:
            assert np.array_equal(out.path(k), m.nodes[m.edges[k]])
            assert out.width[k] == k + 1


def _profile_samples_one_path_at_a_time(coords, offsets, w):
    """The reference for crack_profile_widths' sampling: np.arange and np.interp along each path in turn."""
    pts, normals, owner = [], [], []
    for e in range(len(offsets) - 1):
        p = coords[offsets[e]:offsets[e + 1]]
        seg = np.diff(p, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        if cum[-1] <= 2.0 * w:
            continue
        s = np.arange(w, float(cum[-1]) - w, 1.0)
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
        tang = seg[k] / np.maximum(seg_len[k], 1e-12)[:, None]
        pts.append(np.column_stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])]))
        normals.append(np.column_stack([-tang[:, 1], tang[:, 0]]))
        owner.append(np.full(len(s), e))
    return np.vstack(pts), np.vstack(normals), np.concatenate(owner)


@pytest.mark.parametrize("w", [1.0, 2.2037894899, 3.7])
def test_profile_samples_of_all_paths_at_once_are_those_of_each_path_in_turn(w):
    """Bent paths with repeated points (zero-length segments), integer lengths (samples on a point) and
    paths too short to sample: the same points, normals and paths, to the last bit."""
    from crackvision.image.network import _profile_samples

    rng = np.random.default_rng(5)
    sizes = rng.integers(1, 12, 300)
    coords = np.cumsum(rng.normal(0.0, 3.0, (int(sizes.sum()), 2)), axis=0)
    coords[5] = coords[4]                                                  # a zero-length segment
    coords[sizes[0]:sizes[0] + 3] = [[0.0, 0.0], [4.0, 0.0], [4.0, 9.0]]   # lengths 4 and 13: samples on points
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    got = _profile_samples(coords, offsets, w)
    want = _profile_samples_one_path_at_a_time(coords, offsets, w)
    assert len(got[2]) > 1000
    for a, b in zip(got, want):
        assert a.shape == b.shape and np.array_equal(a, b)


@pytest.mark.parametrize("n", [1, 2, 10, 17, 18, 33])
def test_upper_decile_is_numpys_90th_percentile(n):
    from crackvision.image.network import _upper_decile

    rng = np.random.default_rng(n)
    for dtype in (np.float32, np.float64):
        v = rng.random((500, n)).astype(dtype)
        v[::5] = np.round(v[::5] * 3) / 3   # ties
        want = np.percentile(v, 90, axis=1)
        got = _upper_decile(v)
        assert got.dtype == want.dtype and np.array_equal(got, want)



@pytest.mark.parametrize("n", [1, 7, 65536, 65537])
def test_group_order_is_numpys_lexsort(n):
    """The order by group then value is lexsort's, ties of equal values in their input order
    (the 16-bit radix sort of the groups up to 65536 groups, a stable sort above)."""
    from crackvision.image.network import _group_median, _group_order

    rng = np.random.default_rng(n)
    for ties in (False, True):
        group = rng.integers(0, n, 5000)
        values = rng.integers(0, 4, 5000).astype(float) if ties else rng.random(5000)
        assert np.array_equal(_group_order(values, group, n), np.lexsort((values, group)))
    # medians per group, against numpy's median of each group
    group, values = rng.integers(0, min(n, 50), 2000), rng.random(2000)
    values[::7] = np.nan
    med = _group_median(values, group, min(n, 50))
    for k in range(min(n, 50)):
        v = values[(group == k) & np.isfinite(values)]
        assert (np.isnan(med[k]) and len(v) == 0) or med[k] == np.median(v)


def test_drop_spikes_changes_only_the_rings_that_visit_a_node_twice():
    from crackvision.image.repair import drop_spikes

    # rings: a square, a spike 0-1-0 at the base of ring 1, a ring visiting node 5 twice
    # without a spike (5, 6, 5, 7, 8 -> the spike 6 goes), a triangle
    rings = [[0, 1, 2, 3], [4, 0, 1, 0, 3], [5, 6, 5, 7, 8], [9, 10, 11]]
    flat, sizes = np.concatenate(rings), np.array([len(r) for r in rings])
    out, out_sizes = drop_spikes(flat, sizes)
    assert out_sizes.tolist() == [4, 3, 3, 3]
    assert out.tolist() == [0, 1, 2, 3, 4, 0, 3, 5, 7, 8, 9, 10, 11]
    # no ring visits a node twice: the arrays come back as they are
    same, same_sizes = drop_spikes(np.concatenate([rings[0], rings[3]]), np.array([4, 3]))
    assert same.tolist() == [0, 1, 2, 3, 9, 10, 11] and same_sizes.tolist() == [4, 3]


def test_through_pairs_at_an_x_a_t_a_y_and_two_bends():
    """Edges continuing each other straight through a node pair up; at a T the third edge is the stem."""
    from types import SimpleNamespace

    from crackvision.image.network import _through_pairs

    c30, s30 = np.cos(np.pi / 6), 0.5
    nodes = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1],                  # X at node 0
                      [10, 0], [11, 0], [9, 0], [10, 1],                         # T at node 5
                      [20, 0], [21, 0], [20 - s30, c30], [20 - s30, -c30],       # Y at node 9
                      [30, 0], [31, 0], [30 - np.cos(0.1), np.sin(0.1)],         # bend of 5.7 degrees at 13
                      [40, 0], [41, 0], [40, 1]], float)                         # bend of 90 degrees at 16
    edges = np.array([[0, 1], [0, 2], [0, 3], [0, 4], [5, 6], [5, 7], [5, 8], [9, 10], [9, 11], [9, 12],
                      [13, 14], [13, 15], [16, 17], [16, 18]])
    pairs, stems = _through_pairs(SimpleNamespace(nodes=nodes, edges=edges), np.ones(len(edges), bool))
    assert sorted(map(sorted, pairs.tolist())) == [[0, 1], [2, 3], [4, 5], [10, 11]]
    assert stems.tolist() == [[6, 4]] or stems.tolist() == [[6, 5]]


def _line_in_band(band_level: float) -> np.ndarray:
    """A dark line 3 px wide (0.1) down the middle of a band 16 px wide (`band_level`) on light ground (1.0),
    blurred by 1 px: a thin crack running through a stain."""
    import cv2

    g = np.full((80, 120), 1.0, np.float32)
    g[:, 52:68] = band_level
    g[:, 59:62] = 0.1
    return cv2.GaussianBlur(g, (0, 0), 1.0)


@pytest.mark.xfail(strict=True, reason="the ground is read over +-4 w, so a stain narrower than that around a thin "
                   "crack widens it (docs/image.md, the mud photos' primary networks); a ground read nearer the crack also "
                   "narrows the wide mud cracks' stepped walls")
@pytest.mark.parametrize("band_level", [0.7, 0.5])
def test_the_width_of_a_thin_line_in_a_darker_band_is_the_lines(band_level):
    """By construction the crack is the 3 px line, the band a stain around it; main reads 4.9 px at
    band level 0.7 (above the half level 0.55: the blurred line's skirt on the band) and 13.7 px at 0.5
    (below it: the band's width)."""
    from crackvision.image.network import crack_profile_widths

    path = np.array([[60.0, 5.0], [60.0, 75.0]])
    width = crack_profile_widths(_line_in_band(band_level), path, np.array([0, 2]), crack_width=3.0)[0]
    assert abs(width - 3.0) < 1.0, width
