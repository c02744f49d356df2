"""The Mosaic type: hand-drawn fixtures, constructors, invariants, immutability."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from crackvision import Mosaic, MosaicError
from crackvision import synth

TWO_SQUARES = dict(
    nodes=[[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]],
    cell_nodes=[0, 1, 4, 5, 1, 2, 3, 4],
    cell_offsets=[0, 4, 8],
    domain=(0, 0, 2, 1),
)


def two_squares():
    d = TWO_SQUARES
    return Mosaic(d["nodes"], d["cell_nodes"], d["cell_offsets"], domain=d["domain"])


def test_two_squares_by_hand():
    m = two_squares()
    assert m.n_nodes == 6 and m.n_cells == 2 and m.n_edges == 7
    np.testing.assert_array_equal(m.cell_areas, [1.0, 1.0])
    np.testing.assert_array_equal(m.cell_perimeters, [4.0, 4.0])
    np.testing.assert_array_equal(m.cell_centroids, [[0.5, 0.5], [1.5, 0.5]])
    np.testing.assert_allclose(m.corner_angles, np.pi / 2)
    # the shared edge 1-4 has a cell on each side, the others one
    shared = np.flatnonzero((m.edges == [1, 4]).all(axis=1))[0]
    assert sorted(m.edge_cells[shared].tolist()) == [0, 1]
    assert ((m.edge_cells >= 0).sum(axis=1) == 1).sum() == 6
    assert m.node_cell_counts.tolist() == [1, 2, 1, 1, 2, 1]
    assert not m.interior.any()
    assert m.cell_adjacency.toarray().tolist() == [[0, 1], [1, 0]]
    m.validate()


def test_arrays_are_read_only_and_inputs_untouched():
    nodes = np.array(TWO_SQUARES["nodes"], dtype=float)
    cells = np.array(TWO_SQUARES["cell_nodes"])
    before = nodes.copy(), cells.copy()
    m = Mosaic(nodes, cells, TWO_SQUARES["cell_offsets"], domain=TWO_SQUARES["domain"])
    for a in (m.nodes, m.cell_nodes, m.cell_offsets, m.cell_areas, m.edges, m.interior, m.cell_centroids):
        with pytest.raises(ValueError):
            a[0] = 0
    nodes[0, 0] = 99.0  # the mosaic holds its own copy
    assert m.nodes[0, 0] == 0.0
    np.testing.assert_array_equal(cells, before[1])


def test_with_nodes_returns_a_new_mosaic():
    m = two_squares()
    moved = m.nodes.copy()
    moved[4] = [1.2, 1.0]
    m2 = m.with_nodes(moved)
    assert m2 is not m
    assert m.cell_areas.tolist() == [1.0, 1.0]
    np.testing.assert_allclose(m2.cell_areas, [1.1, 0.9])
    np.testing.assert_allclose(m2.cell_areas.sum(), 2.0)


def test_from_segments_t_junction_spur_and_crossing():
    # a full-width crack at y = 1, a half crack ending on it (T), a dead-end spur, and an X
    segs = [[[0, 1], [2, 1]], [[1, 1], [1, 2]], [[0.5, 0], [0.5, 0.5]], [[1.5, 0], [1.5, 1]]]
    m = Mosaic.from_segments(segs, domain=(0, 0, 2, 2)).validate()
    assert sorted(m.cell_areas.tolist()) == [0.5, 1.0, 1.0, 1.5]
    # the spur made no node: only T-junction nodes, box corners and box crossings remain
    assert not np.isclose(m.nodes, [0.5, 0.5]).all(axis=1).any()
    x = Mosaic.from_segments([[[0, 1], [2, 1]], [[1, 0], [1, 2]]], domain=(0, 0, 2, 2)).validate()
    centre = np.flatnonzero(np.isclose(x.nodes, [1, 1]).all(axis=1))
    assert len(centre) == 1 and x.node_cell_counts[centre[0]] == 4


def test_from_segments_clips_to_domain():
    m = Mosaic.from_segments([[[-5, 1], [5, 1]]], domain=(0, 0, 2, 2)).validate()
    assert sorted(m.cell_areas.tolist()) == [2.0, 2.0]


def test_from_polygons_inserts_t_junction_nodes():
    m = Mosaic.from_polygons([box(0, 0, 2, 1), box(0, 1, 1, 2), box(1, 1, 2, 2)]).validate()
    assert m.cell_sizes.tolist() == [5, 4, 4]
    np.testing.assert_allclose(m.cell_areas, [2, 1, 1])


def test_from_polygons_merges_nearly_equal_vertices():
    eps = 1e-12
    a = [[0, 0], [1, 0], [1, 1], [0, 1]]
    b = [[1 + eps, 0], [2, 0], [2, 1], [1, 1 - eps]]
    m = Mosaic.from_polygons([a, b]).validate()
    assert m.n_nodes == 6


@pytest.mark.parametrize(
    "make",
    [
        lambda: synth.hexagon_lattice(7, 5),
        lambda: synth.square_lattice(6, 4, side=0.3),
        lambda: synth.triangle_lattice(9, 5),
        lambda: synth.brick_wall(5, 6, width=3, height=1),
        lambda: synth.hexagon_lattice(domain=(0, 0, 12, 9), rotation=23.0, offset=(0.31, -0.2)),
        lambda: synth.brick_wall(domain=(0, 0, 10, 10), rotation=-35, offset=(0.5, 0.25)),
        lambda: synth.poisson_voronoi(400, size=(3.0, 2.0), rng=3),
    ],
)
def test_synthetic_mosaics_are_valid_and_fill_their_domain(make):
    m = make().validate()
    np.testing.assert_allclose(m.cell_areas.sum(), m.domain.area, rtol=1e-12)
    assert m.n_nodes - m.n_edges + m.n_cells == 1  # Euler, one component


@settings(max_examples=25, deadline=None)
@given(rotation=st.floats(0, 90), ox=st.floats(0, 1), oy=st.floats(0, 1))
def test_rotated_square_lattice_in_a_box_is_valid(rotation, ox, oy):
    m = synth.square_lattice(domain=(0, 0, 6, 5), rotation=rotation, offset=(ox, oy)).validate()
    np.testing.assert_allclose(m.cell_areas.sum(), 30.0, rtol=1e-9)  # nodes closer than 1e-9 merge
    # interior cells are whole unit squares
    np.testing.assert_allclose(m.cell_areas[m.interior], 1.0, rtol=1e-9)


def test_voronoi_mosaic_of_a_grid_is_the_grid():
    pts = [[x + 0.5, y + 0.5] for x in range(4) for y in range(3)]
    m = synth.voronoi_mosaic(pts, domain=(0, 0, 4, 3)).validate()
    np.testing.assert_allclose(m.cell_areas, 1.0)
    np.testing.assert_allclose(np.sort(m.cell_centroids, axis=0), np.sort(np.array(pts), axis=0))


# ---------------------------------------------------------------------------
# bad input


def test_empty_mosaic_is_rejected():
    with pytest.raises(MosaicError, match="empty"):
        Mosaic(np.zeros((0, 2)), [], [0], domain=(0, 0, 1, 1))
    with pytest.raises(MosaicError, match="empty"):
        Mosaic.from_polygons([])
    # no crack at all: the domain itself is the one (border) cell
    only = Mosaic.from_segments(np.zeros((0, 2, 2)), domain=(0, 0, 1, 1))
    assert only.n_cells == 1 and not only.interior.any()


def test_non_finite_coordinates_are_rejected():
    d = dict(TWO_SQUARES)
    nodes = np.array(d["nodes"], dtype=float)
    nodes[2, 1] = np.nan
    with pytest.raises(MosaicError, match="non-finite"):
        Mosaic(nodes, d["cell_nodes"], d["cell_offsets"], domain=d["domain"])
    with pytest.raises(MosaicError, match="non-finite"):
        Mosaic.from_segments([[[0, 0], [np.inf, 1]]], domain=(0, 0, 1, 1))
    with pytest.raises(MosaicError, match="non-finite"):
        Mosaic.from_polygons([[[0, 0], [1, 0], [np.nan, 1]]])


def test_bad_indices_and_small_rings_are_rejected():
    with pytest.raises(MosaicError, match="outside"):
        Mosaic([[0, 0], [1, 0], [1, 1]], [0, 1, 5], [0, 3], domain=(0, 0, 1, 1))
    with pytest.raises(MosaicError, match="at least 3"):
        Mosaic([[0, 0], [1, 0], [1, 1]], [0, 1], [0, 2], domain=(0, 0, 1, 1))


def test_validate_finds_crossing_edges_and_gaps():
    # two squares overlapping: edges cross, areas exceed the domain
    m = Mosaic([[0, 0], [2, 0], [2, 2], [0, 2], [1, 1], [3, 1], [3, 3], [1, 3]],
               [0, 1, 2, 3, 4, 5, 6, 7], [0, 4, 8], domain=(0, 0, 3, 3))
    with pytest.raises(MosaicError, match="cross") as err:
        m.validate()
    assert "domain area" in str(err.value)


def test_validate_finds_clockwise_cells():
    m = Mosaic([[0, 0], [1, 0], [1, 1], [0, 1]], [0, 3, 2, 1], [0, 4], domain=(0, 0, 1, 1))
    with pytest.raises(MosaicError, match="clockwise"):
        m.validate()


def test_validate_finds_a_missing_t_junction_node():
    # the lower box does not list (1, 1) although its neighbours meet there
    m = Mosaic([[0, 0], [2, 0], [2, 1], [1, 1], [0, 1], [1, 2], [0, 2], [2, 2]],
               [0, 1, 2, 4, 4, 3, 5, 6, 3, 2, 7, 5], [0, 4, 8, 12], domain=(0, 0, 2, 2))
    with pytest.raises(MosaicError, match="neighbour's side"):
        m.validate()


def test_invalid_domain_is_rejected():
    with pytest.raises(MosaicError, match="domain"):
        Mosaic([[0, 0], [1, 0], [1, 1]], [0, 1, 2], [0, 3], domain=(0, 0, 0, 1))
    bowtie = Polygon([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(MosaicError, match="invalid"):
        Mosaic([[0, 0], [1, 0], [1, 1]], [0, 1, 2], [0, 3], domain=bowtie)


# ---------------------------------------------------------------------------
# networks with loops, holes and traced curves


def loop(x0, y0, x1, y1):
    return [[[x0, y0], [x1, y0]], [[x1, y0], [x1, y1]], [[x1, y1], [x0, y1]], [[x0, y1], [x0, y0]]]


def test_from_segments_refuses_a_cell_with_a_hole():
    # a closed crack loop touching nothing, or joined to the network by one crack only (a bridge)
    with pytest.raises(MosaicError, match="at most one crack"):
        Mosaic.from_segments(loop(1, 1, 2, 2) + [[[0, 3], [4, 3]]], domain=(0, 0, 4, 4))
    with pytest.raises(MosaicError, match="at most one crack"):
        Mosaic.from_segments(loop(1, 1, 2, 2) + [[[2, 1.5], [4, 1.5]]], domain=(0, 0, 4, 4))
    # joined by two cracks, the loop is an ordinary cell
    m = Mosaic.from_segments(loop(1, 1, 2, 2) + [[[2, 1.5], [4, 1.5]], [[1, 1.5], [0, 1.5]]],
                             domain=(0, 0, 4, 4)).validate()
    assert sorted(m.cell_areas.tolist()) == [1.0, 5.5, 9.5]


def test_domain_with_a_hole():
    dom = Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(1, 1), (2, 1), (2, 2), (1, 2)]])
    # a crack through the hole cuts the region in two: the hole itself is not a cell
    m = Mosaic.from_segments([[[0, 1.5], [4, 1.5]]], domain=dom).validate()
    assert sorted(m.cell_areas.tolist()) == [5.5, 9.5] and m.cell_areas.sum() == dom.area
    with pytest.raises(MosaicError, match="at most one crack"):
        Mosaic.from_segments([[[0, 3], [4, 3]]], domain=dom)
    # eight unit squares around a hole: Euler's formula counts the hole (V - E + F = 1 - 1)
    ring = [box(x, y, x + 1, y + 1) for x in range(3) for y in range(3) if (x, y) != (1, 1)]
    annulus = Mosaic.from_polygons(ring).validate()
    assert len(annulus.domain.interiors) == 1 and annulus.n_nodes - annulus.n_edges + annulus.n_cells == 0


def test_to_junctions_makes_chord_polygons_of_traced_cells():
    # 4 × 4 unit squares, each vertical crack traced through a vertex bent by 0.2 at mid-height
    cells = []
    for x in range(4):
        for y in range(4):
            left = [[x, y + 1], [x + 0.2 if x else x, y + 0.5], [x, y]]
            right = [[x + 1, y], [x + 1.2 if x < 3 else x + 1, y + 0.5], [x + 1, y + 1]]
            cells.append(left[2:] + right + left[:1] + left[1:2])
    m = Mosaic.from_polygons(cells).validate()
    chords = m.to_junctions().validate()
    inner = chords.interior
    np.testing.assert_allclose(chords.cell_areas[inner], 1.0)  # chord polygons are unit squares
    assert (chords.cell_sizes[inner] == 4).all() and chords.n_nodes < m.n_nodes


def test_caches_are_read_only_and_shared_topology_is_safe():
    m = synth.poisson_voronoi(50, rng=2)
    with pytest.raises(ValueError):
        m.cell_adjacency.data[:] = 7
    moved = m.with_nodes(m.nodes + 0.01)
    assert moved.edges is m.edges  # topology carried over
    np.testing.assert_allclose(moved.cell_centroids, m.cell_centroids + 0.01)
