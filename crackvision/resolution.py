"""A mosaic at a stated resolution r_min: the ends of every shorter edge merged.

A photo cannot show a crack edge shorter than about its crack width: the two
junctions at its ends look like one. So every mosaic is measured at a stated
resolution r_min (``docs/metrics.md``, "Resolution"): before any metric, the end
nodes of every edge shorter than r_min are merged into one node at their mean.

The rules, in the order they are applied:

1. **Which edges contract.** An edge contracts when it is shorter than r_min
   (strictly) and neither end lies on the domain boundary
   (:attr:`Mosaic.node_on_boundary`). So a boundary node never moves and never
   merges with an inner node, and two boundary nodes joined by a short edge along
   the frame are not merged either: the domain and the cells' boundary nodes stay
   exact, and the cell areas still sum to the domain area.
2. **Chains merge.** The contracting edges form a graph on the nodes; each of its
   connected components becomes one node at the mean of its members. Nodes in no
   contracting edge keep their exact coordinates.
3. **Rings are reduced.** In each cell ring, consecutive repeats of a node are
   removed (cyclically), and so are spikes ``a, b, a -> a`` (a backtrack into a
   node the cell only touched through a collapsed neighbour), repeatedly until
   none is left. A ring left with fewer than three nodes is dropped and counted;
   nodes left in no cell are removed and counted.
4. **Pinches are refused.** If a reduced ring still visits a merged node twice, the
   cell wraps round a pocket of cells whose mouth is shorter than r_min; merging
   would leave it touching itself at one point (a ring that is not a simple
   polygon, and that no planar mosaic can hold). Such a group of nodes is left
   unmerged (its short edges stay) and counted, and the rings are rebuilt.

Merging moves an inner node by less than the total length of its group's short
edges, so at an r_min small next to the cells every cell keeps its shape; at an
r_min comparable to the cells, a cell can fold over, which :meth:`Mosaic.validate`
reports. Cells keep their input order (:attr:`Resolved.input_cells`).

Everything is vectorised over nodes and cells; only the rings that contain a
merged node are reduced.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from .errors import ParameterError
from .mosaic import Mosaic

__all__ = ["Resolved", "at_resolution"]



@dataclass(frozen=True, eq=False)
class Resolved:
    """A mosaic at resolution r_min, with what the merge changed.

    Attributes
    ----------
    mosaic : Mosaic
        The mosaic at resolution `r_min`; the input object itself when nothing
        changed.
    r_min : float
        The resolution, in the mosaic's units.
    merged_nodes : int
        Nodes of the input that disappeared into merges: for each merged group
        of k nodes, k − 1.
    dropped_cells : int
        Cells left with fewer than three distinct nodes, and so dropped.
    unmerged_pinches : int
        Groups of nodes joined by short edges that were left unmerged because
        merging them would make a cell's ring visit the merged node twice
        (module docstring, rule 4). Their short edges remain in :attr:`mosaic`.
    orphaned_nodes : int
        Nodes (after merging) left in no cell once spikes and dropped cells were
        removed, and so removed. Input nodes = output nodes + `merged_nodes` +
        `orphaned_nodes`.
    input_cells : (F,) int64 ndarray
        For each cell of :attr:`mosaic`, its index in the input mosaic (read-only).
    """

    mosaic: Mosaic
    r_min: float
    merged_nodes: int = 0
    dropped_cells: int = 0
    unmerged_pinches: int = 0
    orphaned_nodes: int = 0
    input_cells: np.ndarray = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """A JSON-ready dict of the resolution and the counts (the mosaic itself is not included).

        Examples
        --------
        >>> from crackvision.synth import hexagon_lattice
        >>> at_resolution(hexagon_lattice(3, 3), 0.0).to_dict()
        {'r_min': 0.0, 'merged_nodes': 0, 'dropped_cells': 0, 'unmerged_pinches': 0, 'orphaned_nodes': 0}
        """
        return {
            "r_min": float(self.r_min),
            "merged_nodes": int(self.merged_nodes),
            "dropped_cells": int(self.dropped_cells),
            "unmerged_pinches": int(self.unmerged_pinches),
            "orphaned_nodes": int(self.orphaned_nodes),
        }


def _check_r_min(r_min) -> float:
    if isinstance(r_min, (bool, np.bool_)) or not isinstance(r_min, numbers.Real) or not (
        np.isfinite(r_min) and r_min >= 0
    ):
        raise ParameterError(
            f"r_min must be a finite number >= 0, got {r_min!r}: pass a length in the mosaic's units "
            "(0 for an exact mosaic, the shortest edge the source can resolve for a photo)"
        )
    return float(r_min)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


def _unchanged(mosaic: Mosaic, r_min: float, unmerged_pinches: int = 0) -> Resolved:
    return Resolved(mosaic, r_min, unmerged_pinches=unmerged_pinches,
                    input_cells=_readonly(np.arange(mosaic.n_cells, dtype=np.int64)))


def _ring_neighbours(ring: np.ndarray, n_rings: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sizes of the rings and the previous and next entry of each entry (cyclically, within its ring).

    `ring` is the non-decreasing ring id of each entry of the flat rings.
    """
    sizes = np.bincount(ring, minlength=n_rings)
    ends = np.cumsum(sizes)
    starts = ends - sizes
    idx = np.arange(len(ring))
    prev, nxt = idx - 1, idx + 1
    nz = sizes > 0
    prev[starts[nz]] = ends[nz] - 1
    nxt[ends[nz] - 1] = starts[nz]
    return sizes, prev, nxt


def _reduce_rings(u: np.ndarray, ring: np.ndarray, n_rings: int) -> tuple[np.ndarray, np.ndarray]:
    """Remove consecutive repeats and spikes ``a, b, a -> a`` from flat rings until none is left.

    Both removals are backtrack cancellations of the closed walk a ring is, so they
    can be applied to all entries at once: a run of spikes is a walk alternating
    between two nodes, whose inner entries all go. Each pass removes at least one
    entry, so the loop ends; it takes as many passes as spikes are nested.
    """
    while len(u):
        _, prev, nxt = _ring_neighbours(ring, n_rings)
        up = u[prev]
        drop = (u == up) | (up == u[nxt])
        if not drop.any():
            break
        keep = ~drop
        u, ring = u[keep], ring[keep]
    return u, ring


def _group_positions(nodes: np.ndarray, group: np.ndarray, n_groups: int, merged: np.ndarray) -> np.ndarray:
    """(G, 2) position of each group: the exact node for a single node, the mean of its members otherwise.

    The mean is taken relative to one member, so that it is accurate to rounding
    however far the mosaic lies from the coordinate origin.
    """
    pos = np.empty((n_groups, 2))
    single = ~merged
    pos[group[single]] = nodes[single]
    members = np.flatnonzero(merged)
    g, first, inverse = np.unique(group[members], return_index=True, return_inverse=True)
    ref = nodes[members[first]]
    rel = nodes[members] - ref[inverse]
    count = np.bincount(inverse, minlength=len(g))
    mean = np.column_stack([np.bincount(inverse, weights=rel[:, k], minlength=len(g)) for k in (0, 1)])
    pos[g] = ref + mean / count[:, None]
    return pos


def _assemble_rings(mosaic: Mosaic, group: np.ndarray, touched_cells: np.ndarray, sel: np.ndarray, u: np.ndarray,
                    ring: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells' rings in group ids: untouched cells as they were, touched ones reduced, short rings dropped.

    `sel` (corners) marks the corners of the touched cells, whose reduced rings are
    `u` (group ids) with `ring` (index into `touched_cells`). Returns which cells are
    kept (F,), the offsets of the kept rings and their flat group ids.
    """
    cn, cell = mosaic.cell_nodes, mosaic.corner_cell
    red_sizes, _, _ = _ring_neighbours(ring, len(touched_cells))
    sizes = mosaic.cell_sizes.copy()
    sizes[touched_cells] = red_sizes
    keep_cell = sizes >= 3
    out_sizes = np.where(keep_cell, sizes, 0)
    out_offsets = np.concatenate([[0], np.cumsum(out_sizes)])
    flat = np.empty(out_offsets[-1], dtype=np.int64)
    old = np.flatnonzero(~sel)
    old_cell = cell[old]
    flat[out_offsets[old_cell] + (old - mosaic.cell_offsets[old_cell])] = group[cn[old]]
    red_starts = np.cumsum(red_sizes) - red_sizes
    new_cell = touched_cells[ring]
    kept = keep_cell[new_cell]
    pos_in_ring = np.arange(len(ring)) - red_starts[ring]
    flat[out_offsets[new_cell[kept]] + pos_in_ring[kept]] = u[kept]
    return keep_cell, out_offsets, flat


def at_resolution(mosaic: Mosaic, r_min: float) -> Resolved:
    """The mosaic at resolution `r_min`: the end nodes of every shorter edge merged at their mean.

    The rules (which edges contract, chains, spikes, dropped cells, pinches) are in
    the module docstring; in short, edges shorter than `r_min` whose two ends are
    inner nodes contract, each connected group of them becomes one node at the mean
    of its members, and cells left with fewer than three distinct nodes are dropped.
    Boundary nodes never move, so the cells still tile the domain exactly.

    Parameters
    ----------
    mosaic : Mosaic
        Not modified.
    r_min : float
        The resolution, in the mosaic's units: a finite number >= 0. Edges strictly
        shorter than it contract.

    Returns
    -------
    Resolved
        The mosaic at resolution `r_min` (the input object itself when no edge
        contracts, e.g. for ``r_min = 0``) and the counts of merged nodes,
        dropped cells, unmerged pinches and orphaned nodes. Domain and units are
        kept; interior flags given explicitly to the input are kept for the
        surviving cells, otherwise the new mosaic computes them.

    Raises
    ------
    ParameterError
        If `r_min` is negative, NaN, infinite or not a number.

    Examples
    --------
    Four cells in a box, whose central X junction is drawn as two Y junctions
    joined by an edge of length 0.1:

    >>> from crackvision.mosaic import Mosaic
    >>> P, Q = (0.95, 1.0), (1.05, 1.0)
    >>> m = Mosaic.from_polygons([[(0, 1), P, (1, 2), (0, 2)],
    ...                           [(2, 1), (2, 2), (1, 2), P, Q],
    ...                           [(0, 0), (1, 0), Q, P, (0, 1)],
    ...                           [(1, 0), (2, 0), (2, 1), Q]])
    >>> r = at_resolution(m, 0.2)
    >>> r.merged_nodes, r.dropped_cells, m.n_nodes, r.mosaic.n_nodes
    (1, 0, 10, 9)
    >>> int(r.mosaic.node_cell_counts.max())   # the two Y's are one X
    4
    >>> at_resolution(m, 0.05).mosaic is m     # no edge is shorter than 0.05
    True
    """
    r = _check_r_min(r_min)
    if r == 0.0:
        return _unchanged(mosaic, r)
    short = np.flatnonzero(mosaic.edge_lengths < r)
    if len(short) == 0:
        return _unchanged(mosaic, r)
    e = mosaic.edges[short]
    ends, where = np.unique(e, return_inverse=True)
    inner_ends = ~mosaic.node_on_boundary[ends][where.reshape(e.shape)].any(axis=1)
    e = e[inner_ends]
    if len(e) == 0:
        return _unchanged(mosaic, r)

    V, F = mosaic.n_nodes, mosaic.n_cells
    g = sparse.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(V, V))
    n_groups, group = csgraph.connected_components(g, directed=False)
    cn, cell = mosaic.cell_nodes, mosaic.corner_cell
    unmerged_pinches = 0
    while True:
        group_sizes = np.bincount(group, minlength=n_groups)
        merged = group_sizes[group] > 1  # (V,) node is in a merged group
        if not merged.any():  # every merge was refused
            return _unchanged(mosaic, r, unmerged_pinches)
        touched = np.zeros(F, bool)
        touched[cell[merged[cn]]] = True
        touched_cells = np.flatnonzero(touched)
        sel = touched[cell]
        local = np.cumsum(touched) - 1
        u, ring = _reduce_rings(group[cn[sel]], local[cell[sel]], len(touched_cells))
        # a merged node visited twice by one reduced ring is a pinch (module docstring, rule 4)
        key = ring * np.int64(n_groups) + u
        key.sort()
        twice = np.unique(key[1:][key[1:] == key[:-1]] % n_groups)
        twice = twice[group_sizes[twice] > 1]  # (a ring of the input visiting a node twice is not ours to fix)
        if len(twice) == 0:
            break
        # leave those groups unmerged: each of their nodes becomes its own group again
        refused = np.isin(group, twice)
        unmerged_pinches += len(twice)
        group = np.where(refused, n_groups + np.arange(V), group)
        _, group = np.unique(group, return_inverse=True)
        group = group.ravel()
        n_groups = int(group.max()) + 1

    keep_cell, out_offsets, flat = _assemble_rings(mosaic, group, touched_cells, sel, u, ring)

    # nodes: merged groups at their mean, then drop those left in no cell
    positions = _group_positions(mosaic.nodes, group, n_groups, merged)
    used = np.zeros(n_groups, bool)
    used[flat] = True
    remap = np.cumsum(used) - 1
    if not keep_cell.any():  # pragma: no cover - boundary nodes never merge, so boundary cells survive
        raise ParameterError(f"r_min = {r} merges every cell away; use a smaller r_min")
    interior = mosaic.interior[keep_cell] if mosaic.interior_explicit else None
    out = Mosaic(positions[used], remap[flat], out_offsets[np.r_[True, keep_cell]], domain=mosaic.domain,
                 units=mosaic.units, interior=interior)
    return Resolved(
        out,
        r,
        merged_nodes=V - n_groups,
        dropped_cells=int((~keep_cell).sum()),
        unmerged_pinches=unmerged_pinches,
        orphaned_nodes=int(n_groups - used.sum()),
        input_cells=_readonly(np.flatnonzero(keep_cell)),
    )
