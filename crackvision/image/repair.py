"""Repair after refinement: rings made valid again once nodes have moved one by one.

Refinement moves each node on its own, so two close nodes can pass each other and
turn a ring into a bow tie, and edges end up shorter than the crack width. Here
edges shorter than the merge width are contracted (a connected group of such edges
becomes one node), the spikes a contraction leaves are cut off, and in a ring that
crosses itself the moved nodes are pulled back towards their pixel positions, only
as far as the ring needs to be simple.
"""

from __future__ import annotations

import numpy as np
import shapely

from .junctions import Rings

__all__ = ["contract_short", "drop_spikes", "untangle", "repair_refined"]


def repair_refined(pos: np.ndarray, pos_px: np.ndarray, rings: Rings, kind: np.ndarray, *,
                   limit: float) -> tuple[Rings, np.ndarray, np.ndarray, int, int]:
    """Contract the edges shorter than `limit` and untangle the rings, twice if a node was pulled back.

    A node pulled back may lie within `limit` of a neighbour, so the contraction is
    repeated, and what the merge (nodes to their mean) crossed is untangled again.

    Parameters
    ----------
    pos, pos_px : (V, 2) float
        The refined and the pixel positions of the nodes.
    rings : Rings
    kind : (V,) int
        0 inner, 1 border, 2 image corner (:attr:`LabelGraph.node_kind`); only nodes of
        one kind merge.
    limit : float
        Merge width, pixels.

    Returns
    -------
    rings : Rings
    pos, pos_px : (V', 2) float
        The positions after the repair, and the pixel positions of the same nodes.
    n_merged, n_pulled : int
        Nodes merged away, nodes pulled back.

    Examples
    --------
    A square with one refined node 0.5 px from its neighbour: the two merge.

    >>> square = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [0.5, 10]], float)
    >>> rings = Rings(np.array([1]), np.array([0, 1, 2, 4, 3]), np.array([5]))
    >>> r, pos, _, merged, pulled = repair_refined(square, square, rings, np.zeros(5, int), limit=1.0)
    >>> r.sizes.tolist(), merged, pulled
    ([4], 1, 0)
    """
    rings, both, kind, n_merged = contract_short(np.hstack([pos, pos_px]), rings, limit, kind)
    pos, n_pulled = untangle(both[:, 2:], both[:, :2], rings)
    if n_pulled:   # a node pulled back may now lie within the limit of a neighbour
        both = np.hstack([pos, both[:, 2:]])
        rings, both, kind, n_again = contract_short(both, rings, limit, kind)
        n_merged += n_again
        # merging moves nodes to their mean: untangle what that crossed
        pos, n_back = untangle(both[:, 2:], both[:, :2], rings)
        n_pulled += n_back
    return rings, pos, both[:, 2:], n_merged, n_pulled


def contract_short(pos: np.ndarray, rings: Rings, limit: float, kind: np.ndarray) -> tuple[Rings, np.ndarray, np.ndarray, int]:
    """Merge the two ends of every edge shorter than `limit` (after refinement).

    `pos` may carry more columns than x, y (other positions of the same nodes): a
    merged node takes the mean of each; lengths are measured on the first two.
    Only nodes of one `kind` merge (0 inner, 1 border: on the frame or the ROI edge,
    2 image corner): a crack that reaches the frame near a junction makes no second
    junction, and merging would pull the junction onto the frame or the border node
    off it; a corner merged with a border node beside it would cut the corner off
    the corner cell. Rings left with fewer than three nodes are dropped. Returns the
    rings, the positions, the kinds and the number of merges.

    Examples
    --------
    >>> pos = np.array([[0, 0], [10, 0], [10, 10], [0.5, 0]], float)
    >>> r, p, k, merged = contract_short(pos, Rings(np.array([1]), np.array([0, 3, 1, 2]), np.array([4])), 1.0,
    ...                                  np.zeros(4, int))
    >>> r.nodes.tolist(), p[r.nodes[0]].tolist(), merged
    ([0, 1, 2], [0.25, 0.0], 1)
    """
    r_cell, r_nodes, r_sizes = rings.cell, rings.nodes, rings.sizes
    starts, nxt = rings.starts, rings.next_entry
    a, b = r_nodes, r_nodes[nxt]
    short = (np.hypot(*(pos[a, :2] - pos[b, :2]).T) < limit) & (kind[a] == kind[b])
    if not short.any():
        return rings, pos, kind, 0
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(pos)
    g = coo_matrix((np.ones(int(short.sum())), (a[short], b[short])), shape=(n, n))
    n_comp, comp = connected_components(g, directed=False)
    cnt = np.bincount(comp)
    newpos = np.column_stack([np.bincount(comp, col) for col in pos.T]) / cnt[:, None]
    newkind = np.zeros(n_comp, kind.dtype)
    newkind[comp] = kind   # a merged group is of one kind
    flat = comp[r_nodes]
    ring = np.repeat(np.arange(len(r_sizes)), r_sizes)
    prev = np.arange(len(flat)) - 1
    prev[starts] = starts + r_sizes - 1
    keep = flat != flat[prev]
    flat, ring = flat[keep], ring[keep]
    sizes = np.bincount(ring, minlength=len(r_sizes))
    flat, sizes = drop_spikes(flat, sizes)
    ring = np.repeat(np.arange(len(sizes)), sizes)
    good = sizes >= 3
    sel = good[ring]
    merged = int(n - n_comp)
    return Rings(r_cell[good], flat[sel], sizes[good]), newpos, newkind, merged


def drop_spikes(flat: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove the spikes a contraction leaves in a ring: a, b, a becomes a.

    A ring that reaches out to a node and back along the same edge (a thin spike of
    its cell whose base was contracted through a neighbour's short edge) visits the
    spike's base twice; the spike has no area, and the ring without it is simple.

    Examples
    --------
    >>> flat, sizes = drop_spikes(np.array([2, 0, 1, 0, 3]), np.array([5]))
    >>> flat.tolist(), sizes.tolist()
    ([2, 0, 3], [3])
    """
    starts = np.concatenate([[0], np.cumsum(sizes)])
    # the rings that visit a node twice: equal neighbours among their sorted (ring, node) keys
    span = int(flat.max()) + 1 if len(flat) else 1
    keys = np.sort(np.repeat(np.arange(len(sizes), dtype=np.int64), sizes) * span + flat)
    repeats = np.unique(keys[1:][keys[1:] == keys[:-1]] // span).tolist()
    if not repeats:
        return flat, sizes
    rings = [flat[starts[k]:starts[k + 1]].tolist() for k in range(len(sizes))]
    for k in repeats:
        r = rings[k]
        found = True
        while found and len(r) >= 3:
            found = False
            for i in range(len(r)):
                if r[i] == r[(i + 2) % len(r)]:   # r[i+1] is a spike's tip
                    drop = {(i + 1) % len(r), (i + 2) % len(r)}
                    r = [x for j, x in enumerate(r) if j not in drop]
                    found = True
                    break
        rings[k] = r
    sizes = np.array([len(r) for r in rings], dtype=np.int64)
    return np.array([x for r in rings for x in r], dtype=flat.dtype), sizes


def untangle(pos0: np.ndarray, pos: np.ndarray, rings: Rings, rounds: int = 4) -> tuple[np.ndarray, int]:
    """Pull back the refined nodes that make a ring cross itself.

    Refinement moves each node on its own; two nodes a few pixels apart at the tip
    of a thin wedge can pass each other and turn the ring into a bow tie (an invalid
    polygon, with a wrong area). In each such ring the moved nodes go back to their
    pixel positions `pos0`, the farthest moved first, until the ring is simple; then
    each of them moves out again as far as the ring allows (bisection on the fraction
    of its move, to 1/64). A node is shared by up to four rings, so the test is
    repeated up to `rounds` times. Returns the positions and how many nodes moved back.

    Examples
    --------
    A square whose two right-hand nodes crossed: both go back part of the way.

    >>> pos0 = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    >>> moved = np.array([[0, 0], [10, 12], [10, -2], [0, 10]], float)
    >>> out, pulled = untangle(pos0, moved, Rings(np.array([1]), np.arange(4), np.array([4])))
    >>> bool(shapely.Polygon(out).is_valid), pulled
    (True, 2)
    """
    r_nodes, r_sizes = rings.nodes, rings.sizes
    starts = np.concatenate([[0], np.cumsum(r_sizes)])
    ring = np.repeat(np.arange(len(r_sizes)), r_sizes)
    pos = pos.copy()
    pulled = np.zeros(len(pos), bool)
    for _ in range(rounds):
        bad = np.flatnonzero(~shapely.is_valid(shapely.polygons(shapely.linearrings(pos[r_nodes], indices=ring))))
        if len(bad) == 0:
            break
        changed = False
        for k in bad:
            nodes = r_nodes[starts[k]:starts[k + 1]]
            moved = np.hypot(*(pos[nodes] - pos0[nodes]).T)
            back = []
            for u in nodes[np.argsort(-moved)][: int((moved > 0).sum())]:
                back.append((u, pos[u].copy()))
                pos[u] = pos0[u]
                if shapely.is_valid(shapely.Polygon(pos[nodes])):
                    break
            for u, p1 in back[::-1]:   # the last one back first: it alone untangled the ring
                p0 = pos0[u]
                lo, hi = 0.0, 1.0      # keep the largest fraction of the move that leaves the ring simple
                for _ in range(6):
                    mid = 0.5 * (lo + hi)
                    pos[u] = p0 + mid * (p1 - p0)
                    lo, hi = (mid, hi) if shapely.is_valid(shapely.Polygon(pos[nodes])) else (lo, mid)
                pos[u] = p0 + lo * (p1 - p0)
                pulled[u] = changed = True
        if not changed:
            break
    return pos, int(pulled.sum())
