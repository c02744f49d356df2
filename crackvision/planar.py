"""Planar subdivisions from polygons and segments: snapping, noding, the face walk.

The pieces :meth:`crackvision.mosaic.Mosaic.from_polygons` and
:meth:`~crackvision.mosaic.Mosaic.from_segments` are built from, as plain functions
over arrays (nodes ``(V, 2)`` float, rings as flat node indices with sizes or
offsets, edges ``(E, 2)`` node indices). This module knows nothing of the `Mosaic`
type.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

from .errors import MosaicError

__all__ = ["snap_points", "insert_hanging_nodes", "clean_rings", "clean_flat_rings", "prune_dangling",
           "cells_of_graph", "walk_faces", "cycle_rank"]


def snap_points(pts: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge points closer than `tol` (transitively); return the unique points and each input's index.

    Parameters
    ----------
    pts : (N, 2) float
    tol : float
        Points closer than this are one; each group is kept as its first point in
        lexicographic order.

    Returns
    -------
    nodes : (V, 2) float
    index : (N,) int
        The node of each input point.

    Examples
    --------
    >>> nodes, index = snap_points(np.array([[0.0, 0.0], [1.0, 0.0], [1e-12, 0.0]]), 1e-9)
    >>> nodes.tolist(), index.tolist()
    ([[0.0, 0.0], [1.0, 0.0]], [0, 1, 0])
    """
    uniq, inverse = np.unique(pts, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    if len(uniq) > 1 and tol > 0:
        pairs = cKDTree(uniq).query_pairs(tol, output_type="ndarray")
        if len(pairs):
            g = sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(uniq),) * 2)
            _, label = csgraph.connected_components(g, directed=False)
            first = np.full(label.max() + 1, -1)
            order = np.arange(len(uniq))[::-1]
            first[label[order]] = order
            rep = first[label]
            keep, new = np.unique(rep, return_inverse=True)
            uniq = uniq[keep]
            inverse = new.ravel()[inverse]
    return uniq, inverse


def insert_hanging_nodes(nodes: np.ndarray, rings: list[np.ndarray], tol: float) -> list[np.ndarray]:
    """Insert into each ring the nodes that lie on its sides (T-junctions of neighbours).

    Only sides used by one ring are searched (a side shared by two rings has no
    hanging node); a node within `tol` of a side, strictly between its ends, is
    inserted in order along it.

    Examples
    --------
    A 2 x 1 box under two unit squares: the middle node (1, 1) hangs on its top side.

    >>> nodes = np.array([[0, 0], [2, 0], [2, 1], [0, 1], [1, 1], [1, 2], [0, 2], [2, 2]], float)
    >>> rings = [np.array([0, 1, 2, 3]), np.array([3, 4, 5, 6]), np.array([4, 2, 7, 5])]
    >>> [r.tolist() for r in insert_hanging_nodes(nodes, rings, 1e-9)]
    [[0, 1, 2, 4, 3], [3, 4, 5, 6], [4, 2, 7, 5]]
    """
    u = np.concatenate(rings)
    sizes = np.array([len(r) for r in rings])
    starts = np.concatenate([[0], np.cumsum(sizes)])[:-1]
    nxt = np.arange(len(u)) + 1
    nxt[starts + sizes - 1] = starts
    v = u[nxt]
    key = np.minimum(u, v) * len(nodes) + np.maximum(u, v)
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    cand = np.flatnonzero(cnt[inv.ravel()] == 1)  # sides used once: boundary, or a hanging node
    if len(cand) == 0:
        return rings
    lines = shapely.linestrings(np.stack([nodes[u[cand]], nodes[v[cand]]], axis=1).reshape(-1, 2),
                                indices=np.repeat(np.arange(len(cand)), 2))
    tree = shapely.STRtree(shapely.points(nodes))
    li, ni = tree.query(lines, predicate="dwithin", distance=tol)
    side = cand[li]
    ok = (ni != u[side]) & (ni != v[side])
    side, ni = side[ok], ni[ok]
    if len(side) == 0:
        return rings
    p, q = nodes[u[side]], nodes[v[side]]
    d = q - p
    t = ((nodes[ni] - p) * d).sum(axis=1) / (d * d).sum(axis=1)
    inner = (t > 0) & (t < 1)
    side, ni, t = side[inner], ni[inner], t[inner]
    order = np.lexsort((t, side))
    side, ni = side[order], ni[order]
    ring_of = np.repeat(np.arange(len(rings)), sizes)
    out = [r.copy() for r in rings]
    inserts: dict[int, dict[int, list[int]]] = {}
    for s, n in zip(side.tolist(), ni.tolist()):
        inserts.setdefault(int(ring_of[s]), {}).setdefault(s - int(starts[ring_of[s]]), []).append(n)
    for r, by_pos in inserts.items():
        new = []
        for pos, node in enumerate(rings[r].tolist()):
            new.append(node)
            new.extend(by_pos.get(pos, []))
        out[r] = np.asarray(new, dtype=np.int64)
    return out


def clean_rings(nodes: np.ndarray, rings: list[np.ndarray], *, return_kept: bool = False):
    """Drop repeated consecutive nodes, orient rings counter-clockwise, flatten.

    Rings that collapse to fewer than three nodes or to zero area are dropped;
    with `return_kept`, a third value says which rings were kept.

    Returns
    -------
    cell_nodes : (K,) int
    cell_offsets : (F + 1,) int
    kept : (R,) bool
        Only with `return_kept`.

    Raises
    ------
    MosaicError
        If no ring is given, or every ring collapses.

    Examples
    --------
    >>> nodes = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    >>> flat, offsets = clean_rings(nodes, [np.array([0, 3, 3, 2, 1]), np.array([0, 1, 0])])
    >>> flat.tolist(), offsets.tolist()   # repeat dropped, turned counter-clockwise; the flat ring gone
    ([1, 2, 3, 0], [0, 4])
    """
    if not len(rings):
        raise MosaicError("the mosaic is empty: no polygon was given")
    sizes = np.fromiter(map(len, rings), dtype=np.int64, count=len(rings))
    flat = np.concatenate([np.asarray(r, dtype=np.int64) for r in rings])
    return clean_flat_rings(nodes, flat, sizes, return_kept=return_kept)


def clean_flat_rings(nodes: np.ndarray, flat: np.ndarray, sizes: np.ndarray, *, return_kept: bool = False):
    """:func:`clean_rings` on flat rings given by their sizes (vectorised).

    Parameters
    ----------
    nodes : (V, 2) float
    flat : (K,) int
        The rings' node indices, one ring after another.
    sizes : (R,) int
        The length of each ring.

    Examples
    --------
    >>> nodes = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    >>> flat, offsets = clean_flat_rings(nodes, np.array([0, 1, 2, 3, 2, 1, 0]), np.array([4, 3]))
    >>> flat.tolist(), offsets.tolist()
    ([0, 1, 2, 3, 0, 1, 2], [0, 4, 7])
    """
    ring = np.repeat(np.arange(len(sizes)), sizes)
    starts = np.concatenate([[0], np.cumsum(sizes)])[:-1]
    prev = np.arange(len(flat)) - 1
    prev[starts] = starts + sizes - 1
    keep = flat != flat[prev]
    flat, ring = flat[keep], ring[keep]
    sizes = np.bincount(ring, minlength=len(sizes))
    starts = np.concatenate([[0], np.cumsum(sizes)])[:-1]
    nxt = np.arange(len(flat)) + 1
    nz = sizes > 0
    nxt[(starts + sizes - 1)[nz]] = starts[nz]
    rel = nodes[flat] - nodes[flat[np.repeat(starts, sizes)]]
    q = rel[nxt]
    cross = rel[:, 0] * q[:, 1] - rel[:, 1] * q[:, 0]
    area = np.bincount(ring, weights=cross, minlength=len(sizes))
    good = (sizes >= 3) & (area != 0)
    if not good.any():
        raise MosaicError("the mosaic is empty: every polygon collapsed to zero area")
    # reverse clockwise rings in place: position k of a ring maps to size-1-k
    pos = np.arange(len(flat)) - np.repeat(starts, sizes)
    rev = np.repeat(area < 0, sizes)
    src = np.where(rev, np.repeat(starts + sizes - 1, sizes) - pos, np.arange(len(flat)))
    flat = flat[src]
    sel = np.repeat(good, sizes)
    flat = flat[sel]
    sizes = sizes[good]
    if return_kept:
        return flat, np.concatenate([[0], np.cumsum(sizes)]), good
    return flat, np.concatenate([[0], np.cumsum(sizes)])


def prune_dangling(nodes: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove dead-end edges repeatedly, then unused nodes.

    Examples
    --------
    A triangle with a spur of two edges from node 2:

    >>> nodes = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [2, 2]], float)
    >>> kept, edges = prune_dangling(nodes, np.array([[0, 1], [1, 2], [2, 0], [2, 3], [3, 4]]))
    >>> len(kept), edges.tolist()
    (3, [[0, 1], [1, 2], [2, 0]])
    """
    while len(edges):
        deg = np.bincount(edges.ravel(), minlength=len(nodes))
        dead = deg[edges].min(axis=1) <= 1
        if not dead.any():
            break
        edges = edges[~dead]
    used = np.zeros(len(nodes), bool)
    used[edges.ravel()] = True
    remap = np.cumsum(used) - 1
    return nodes[used], remap[edges]


def cells_of_graph(nodes: np.ndarray, edges: np.ndarray, domain: Polygon):
    """The cells of a noded planar graph: prune spurs and bridges, walk the faces, keep those in the domain.

    Returns (cell_nodes, cell_offsets, nodes) with unused nodes dropped.

    A bridge (a crack with the same face on both sides) joins two parts of the
    network by a single crack; once it is removed the far part lies inside one
    cell, which would then have a hole. Cells are simple polygons, so that is an
    error, as is a part that touches nothing at all.

    Raises
    ------
    MosaicError
        If no cell is enclosed, or a part of the network (a closed crack loop, a
        hole of the domain) is joined to the rest by at most one crack.

    Examples
    --------
    The unit square's sides and one diagonal: two triangles.

    >>> from shapely.geometry import box
    >>> nodes = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    >>> flat, offsets, used = cells_of_graph(nodes, np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]]), box(0, 0, 1, 1))
    >>> np.diff(offsets).tolist(), len(used)
    ([3, 3], 4)
    """
    while True:
        nodes, edges = prune_dangling(nodes, edges)
        if len(edges) == 0:
            raise MosaicError("the segments and the domain boundary enclose no cell")
        label, flat, offsets, area = walk_faces(nodes, edges)
        bridge = label[0::2] == label[1::2]  # the same face on both sides: bounds no cell
        if not bridge.any():
            break
        edges = edges[~bridge]
    outer = area <= 0  # the unbounded face of each connected part is clockwise
    if outer.sum() > 1:
        raise MosaicError(
            f"{int(outer.sum()) - 1} part(s) of the crack network (a closed crack loop, or a hole of the "
            "domain) are joined to the rest by at most one crack, so a cell would surround them like a hole; "
            "connect them by two or more cracks, or remove them"
        )
    ring_of = np.repeat(np.arange(len(area)), np.diff(offsets))
    keep = ~outer
    if len(domain.interiors):  # faces that fill a hole of the domain are not cells
        polys = shapely.polygons(shapely.linearrings(nodes[flat], indices=ring_of))
        inside = shapely.within(shapely.point_on_surface(polys), domain)
        keep &= inside
    sel = keep[ring_of]
    cell_nodes = flat[sel]
    cell_offsets = np.concatenate([[0], np.cumsum(np.diff(offsets)[keep])])
    used = np.zeros(len(nodes), bool)
    used[cell_nodes] = True
    remap = np.cumsum(used) - 1
    return remap[cell_nodes], cell_offsets, nodes[used]


def walk_faces(nodes: np.ndarray, edges: np.ndarray):
    """Faces of a planar straight-line graph by a half-edge walk.

    Half-edge 2e goes edges[e, 0] -> edges[e, 1], 2e + 1 the other way. The face
    on the left of a half-edge a -> b continues with the half-edge leaving b
    just clockwise of b -> a. Bounded faces come out counter-clockwise (positive
    area); the unbounded face of each connected component is clockwise.

    Returns
    -------
    label : (2E,) int
        The face of each half-edge.
    flat, offsets : int arrays
        The faces as rings of node indices (flat, with offsets).
    area : (faces,) float
        Twice the signed area of each face.

    Examples
    --------
    A triangle has two faces: inside (area +1, twice 1/2) and outside (-1).

    >>> label, flat, offsets, area = walk_faces(np.array([[0, 0], [1, 0], [0, 1]], float),
    ...                                         np.array([[0, 1], [1, 2], [2, 0]]))
    >>> sorted(area.tolist()), np.diff(offsets).tolist()
    ([-1.0, 1.0], [3, 3])
    """
    E = len(edges)
    org = np.empty(2 * E, np.int64)
    dst = np.empty(2 * E, np.int64)
    org[0::2], dst[0::2] = edges[:, 0], edges[:, 1]
    org[1::2], dst[1::2] = edges[:, 1], edges[:, 0]
    twin = np.arange(2 * E) ^ 1
    d = nodes[dst] - nodes[org]
    ang = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((ang, org))  # outgoing half-edges, counter-clockwise around each node
    pos = np.empty(2 * E, np.int64)
    pos[order] = np.arange(2 * E)
    counts = np.bincount(org, minlength=len(nodes))
    start = np.concatenate([[0], np.cumsum(counts)])[:-1]
    t = twin
    local = pos[t] - start[org[t]]
    nxt = order[start[org[t]] + (local - 1) % counts[org[t]]]
    # label the cycles of the permutation nxt, then rank each half-edge in its cycle
    g = sparse.coo_matrix((np.ones(2 * E), (np.arange(2 * E), nxt)), shape=(2 * E, 2 * E))
    n_faces, label = csgraph.connected_components(g, directed=True, connection="weak")
    root = np.full(n_faces, 2 * E)
    np.minimum.at(root, label, np.arange(2 * E))
    rank = cycle_rank(nxt, root[label])
    face_order = np.lexsort((rank, label))
    sizes = np.bincount(label, minlength=n_faces)
    # signed areas of the faces, relative to each face's first node
    o = org[face_order]
    lab = label[face_order]
    first = np.repeat(o[np.concatenate([[0], np.cumsum(sizes)])[:-1]], sizes)
    p = nodes[o] - nodes[first]
    q = nodes[dst[face_order]] - nodes[first]
    cross = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
    area = np.bincount(lab, weights=cross, minlength=n_faces)
    return label, o, np.concatenate([[0], np.cumsum(sizes)]), area


def cycle_rank(nxt: np.ndarray, root: np.ndarray) -> np.ndarray:
    """Position of each element along its cycle of `nxt`, counted from the cycle's root.

    Pointer jumping: O(H log L) for H elements in cycles of length at most L.

    Examples
    --------
    One cycle 0 -> 2 -> 1 -> 0 rooted at 0:

    >>> cycle_rank(np.array([2, 0, 1]), np.array([0, 0, 0])).tolist()
    [0, 2, 1]
    """
    H = len(nxt)
    idx = np.arange(H)
    is_root = idx == root
    # distance to the root going forward; roots are at distance 0
    dist = np.where(is_root, 0, 1)
    ptr = np.where(is_root, idx, nxt)
    while True:
        done = is_root[ptr]
        if done.all():
            break
        dist = dist + np.where(done, 0, dist[ptr])
        ptr = np.where(done, ptr, ptr[ptr])
    # dist is the number of steps from an element to its root; rank = cycle length - dist
    length = np.bincount(root, minlength=H)[root]
    return np.where(is_root, 0, length - dist)
