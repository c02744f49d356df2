"""T2 events and cell absorption (crackvision.topology) on hand-made mosaics."""

from __future__ import annotations

import numpy as np
import pytest

from crackvision.errors import MosaicError
from crackvision.io import read_run_history, write_node_history
from crackvision.mosaic import Mosaic
from crackvision.synth import square_lattice
from crackvision.topology import TopologyEvent, absorb_cell, merge_cell, replay, t2_point


def test_the_middle_square_of_a_block_merges_into_an_x_junction_at_its_centre():
    m = square_lattice(3, 3)
    after, removed = merge_cell(m, 4)
    after.validate()
    assert removed == 1 and after.n_cells == 8 and after.n_nodes == 16 - 4 + 1
    np.testing.assert_array_equal(after.nodes[-1], [1.5, 1.5])
    assert after.cell_areas.sum() == pytest.approx(9.0, abs=1e-12)
    # all eight neighbours meet at the new node (the corner cells held one corner of the square each);
    # by hand: a corner cell [0,1]^2 with (1,1) moved to (1.5,1.5) has area 1.5, a side cell becomes the
    # triangle (1,0), (2,0), (1.5,1.5) of area 0.75
    assert after.node_cell_counts[-1] == 8
    assert sorted(after.cell_areas) == pytest.approx([0.75] * 4 + [1.5] * 4)


def test_a_border_cell_merges_onto_the_boundary_and_its_neighbours_become_border_cells():
    m = square_lattice(3, 3)
    f = int(np.argmin(np.hypot(*(m.cell_centroids - [1.5, 0.5]).T)))  # the bottom middle cell
    np.testing.assert_allclose(t2_point(m, f), [1.5, 0.0])
    after, _ = merge_cell(m, f)
    after.validate()
    assert after.cell_areas.sum() == pytest.approx(9.0, abs=1e-12)
    # the middle cell now touches the boundary at (1.5, 0)
    mid = int(np.argmin(np.hypot(*(after.cell_centroids - [1.5, 1.5]).T)))
    assert not after.interior[mid]


def test_a_corner_cell_merges_into_the_corner():
    m = square_lattice(3, 3)
    f = int(np.argmin(np.hypot(*(m.cell_centroids - [0.5, 0.5]).T)))
    np.testing.assert_allclose(t2_point(m, f), [0.0, 0.0])
    merge_cell(m, f)[0].validate()


def test_a_triangle_neighbour_left_with_two_nodes_goes_with_the_cell():
    # a square [0,2]x[0,2] cut into: triangle T = (0,0),(1,0),(0.5,0.5)... built by hand:
    # nodes 0..3 the box corners, 4 = (1, 0) and 5 = (1, 1); cells: left half split by the diagonal 0-5
    nodes = [[0, 0], [2, 0], [2, 2], [0, 2], [1, 0], [1, 1]]
    cells = [[0, 4, 5], [4, 1, 2, 5], [0, 5, 2, 3]]
    flat = np.concatenate(cells)
    m = Mosaic(nodes, flat, np.r_[0, np.cumsum([len(c) for c in cells])], domain=(0, 0, 2, 2))
    m.validate()
    # removing cell 1 (right half) merges nodes 4, 1, 2, 5: the triangle 0-4-5 keeps only 0 and the new node
    after, removed = merge_cell(m, 1, point=[2.0, 1.0])
    assert removed == 2 and after.n_cells == 1


def test_absorbing_a_cell_joins_it_to_the_neighbour_with_the_longest_shared_side():
    # three cells in a row, the middle one shares 1 with the left and 1 with the right: ties go to the lower index
    m = square_lattice(3, 1)
    after, removed = absorb_cell(m, 1)
    after.validate()
    assert removed == 1 and after.n_cells == 2 and sorted(after.cell_areas) == pytest.approx([1.0, 2.0])
    assert int(after.node_cell_counts.max()) == 2  # no node gained springs


def test_absorbing_needs_one_shared_stretch():
    m = square_lattice(1, 1)
    with pytest.raises(MosaicError, match="no neighbouring cell"):
        absorb_cell(m, 0)


def test_a_history_with_events_replays_to_the_same_topology(tmp_path):
    m = square_lattice(4, 4)
    ev1 = TopologyEvent(cycle=3, cell=5, point=tuple(t2_point(m, 5)))
    a = merge_cell(m, 5)[0]
    ev2 = TopologyEvent(cycle=7, cell=0, point=(0.5, 0.5), kind="absorb")
    b = absorb_cell(a, 0)[0]
    path = write_node_history(tmp_path / "nodes.npz", [0, 5, 9], [m.nodes, a.nodes, b.nodes], events=[ev1, ev2])
    cycles, positions, events = read_run_history(path)
    assert [e["kind"] for e in events] == ["T2", "absorb"]
    for c, x in zip(cycles, positions):
        topo = replay(m, [e for e in events if e["cycle"] <= c])
        assert topo.nodes.shape == x.shape
    np.testing.assert_array_equal(replay(m, events).cell_nodes, b.cell_nodes)
