"""Label topology: from a cell label image to junction nodes and the ring of each cell.

Geometry is on the pixel-corner lattice: pixel (row r, column c) covers
``[c, c+1] × [r, r+1]``, so the image is the box ``[0, W] × [0, H]`` with
x = column and y = row (:func:`corner_xy` is the one place that converts).

- A **junction** is a pixel corner where three or more labels meet (the region
  outside the image or the ROI counts as a label, so cracks reaching the border
  give border nodes). Adjacent junction corners are one cluster, one node.
- With a merge radius (no refinement), two nodes closer than it that share a
  boundary (two Y's that are one X) are merged, shortest first, never letting a
  merged group grow wider than the radius (no chaining).
- A cell with fewer than three nodes (an island, a lens) is absorbed into the
  neighbour it shares most of its boundary with.
- Each cell's ring is its nodes in order along its boundary; consecutive nodes
  must share a second label (the neighbour across the edge between them), which
  is checked, with a contour trace as the fallback.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from ..errors import NoInteriorCellsError

__all__ = ["corner_xy", "junction_corners", "label_sides", "label_graph", "LabelGraph", "Rings"]


@dataclass(frozen=True, eq=False)
class Rings:
    """Cell rings stored one after another: node indices, sizes, and the label of each ring's cell.

    Attributes
    ----------
    cell : (R,) int
        The label of each ring's cell.
    nodes : (K,) int
        Node indices of all rings, concatenated (not closed).
    sizes : (R,) int
        The number of nodes of each ring.

    Examples
    --------
    >>> r = Rings(np.array([1, 2]), np.array([0, 1, 2, 2, 1, 3]), np.array([3, 3]))
    >>> r.starts.tolist(), r.next_entry.tolist()
    ([0, 3], [1, 2, 0, 4, 5, 3])
    """

    cell: np.ndarray
    nodes: np.ndarray
    sizes: np.ndarray

    @property
    def starts(self) -> np.ndarray:
        """(R,) the index in :attr:`nodes` where each ring starts."""
        return np.concatenate([[0], np.cumsum(self.sizes)])[:-1]

    @property
    def next_entry(self) -> np.ndarray:
        """(K,) the index in :attr:`nodes` of the next entry of the same ring (the last wraps to the first)."""
        starts = self.starts
        nxt = np.arange(int(np.sum(self.sizes))) + 1
        nxt[starts + self.sizes - 1] = starts
        return nxt


@dataclass(frozen=True, eq=False)
class LabelGraph:
    """The junction nodes and cell rings of a label image (:func:`label_graph`).

    Attributes
    ----------
    labels : (H, W) int32
        The label image after the absorptions.
    pos : (V, 2) float
        Node positions (x, y) in pixels: the junctions, then the image corners that
        belong to a cell.
    node_sets : list of frozenset
        The labels around each node (0: outside the image or the ROI).
    rings : Rings
        Each cell's nodes in order along its boundary.
    n_junctions : int
        How many of the nodes are junctions (the others are image corners).
    n_junction_corners, n_nodes_merged, n_cells_absorbed, n_rings_traced : int
        Pixel corners where three labels meet; nodes merged within the merge radius;
        cells absorbed into a neighbour; rings ordered by a contour trace.
    """

    labels: np.ndarray
    pos: np.ndarray
    node_sets: list
    rings: Rings
    n_junctions: int
    n_junction_corners: int
    n_nodes_merged: int
    n_cells_absorbed: int
    n_rings_traced: int

    @property
    def node_kind(self) -> np.ndarray:
        """(V,) int: 0 inner node, 1 border node (on the frame or the ROI edge), 2 image corner."""
        kind = np.where(np.array([0 not in s for s in self.node_sets]), 0, 1)
        kind[self.n_junctions:] = 2
        return kind


def corner_xy(ij: np.ndarray) -> np.ndarray:
    """(N, 2) pixel-corner indices (row i, column j) -> (x, y) = (j, i).

    The only place where (row, column) turns into (x, y).

    Examples
    --------
    >>> corner_xy(np.array([[2, 5]])).tolist()
    [[5.0, 2.0]]
    """
    ij = np.asarray(ij, dtype=np.float64).reshape(-1, 2)
    return ij[:, ::-1].copy()


def junction_corners(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel corners where three or more labels meet.

    Parameters
    ----------
    labels : (H, W) int
        0 is "outside"; the frame beyond the image is outside too.

    Returns
    -------
    ij : (J, 2) int64
        Corner indices (row i in 0..H, column j in 0..W).
    corner_labels : (J, 4) int64
        The labels of the four pixels around each corner (with repeats).

    Examples
    --------
    >>> lab = np.array([[1, 1, 2], [1, 1, 2], [3, 3, 3]])
    >>> ij, cl = junction_corners(lab)
    >>> ij.tolist()   # inside at (2, 2); on the frame where each boundary meets it
    [[0, 2], [2, 0], [2, 2], [2, 3]]
    """
    lp = np.pad(np.asarray(labels), 1).astype(np.int32, copy=False)
    a, b, c, d = lp[:-1, :-1], lp[:-1, 1:], lp[1:, :-1], lp[1:, 1:]
    cand = ((a != b) & (c != d)) | ((a != c) & (b != d))
    ij = np.argwhere(cand)
    if len(ij) == 0:
        return ij.reshape(0, 2).astype(np.int64), np.zeros((0, 4), np.int64)
    q = np.column_stack([a[cand], b[cand], c[cand], d[cand]]).astype(np.int64)
    s = np.sort(q, axis=1)
    distinct = 1 + (np.diff(s, axis=1) != 0).sum(axis=1)
    keep = distinct >= 3
    return ij[keep].astype(np.int64), q[keep]


def _label_sets(corner_labels: np.ndarray, group: np.ndarray, n_groups: int) -> tuple[np.ndarray, np.ndarray]:
    """Unique (group, label) incidence pairs, sorted by group then label."""
    g = np.repeat(group, 4)
    lab = corner_labels.ravel()
    key = np.unique(g * np.int64(2**31) + lab)
    return key // np.int64(2**31), key % np.int64(2**31)


def label_sides(labels: np.ndarray):
    """The pixel sides between two different labels.

    Returns
    -------
    xy : (S, 2) float
        Mid-point (x, y) of each side.
    pa, pb : (S,) int64
        Flat indices of the pixels on its two sides.
    lo, hi : (S,) int64
        The smaller and the larger of their two labels.

    Examples
    --------
    >>> xy, pa, pb, lo, hi = label_sides(np.array([[1, 2], [1, 2]]))
    >>> xy.tolist(), lo.tolist(), hi.tolist()
    ([[1.0, 0.5], [1.0, 1.5]], [1, 1], [2, 2])
    """
    L = np.asarray(labels)
    W = L.shape[1]
    i, j = np.nonzero(L[:, :-1] != L[:, 1:])
    i2, j2 = np.nonzero(L[:-1, :] != L[1:, :])
    xy = np.concatenate([np.column_stack([j + 1.0, i + 0.5]), np.column_stack([j2 + 0.5, i2 + 1.0])])
    pa = np.concatenate([i * W + j, i2 * W + j2]).astype(np.int64)
    pb = np.concatenate([i * W + j + 1, (i2 + 1) * W + j2]).astype(np.int64)
    la, lb = L.ravel()[pa], L.ravel()[pb]
    return xy, pa, pb, np.minimum(la, lb).astype(np.int64), np.maximum(la, lb).astype(np.int64)


def _merge_close(pos: np.ndarray, sets: list[frozenset], radius: float) -> tuple[np.ndarray, int]:
    """Greedy shortest-first merging of nodes closer than `radius` that share two labels.

    A group is never allowed to become wider than `radius`, so chains of nearby
    junctions are not merged transitively. Returns the group index of each node.
    """
    n = len(pos)
    group = np.arange(n)
    if n < 2 or radius <= 0:
        return group, 0
    pairs = cKDTree(pos).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return group, 0
    d = np.hypot(*(pos[pairs[:, 0]] - pos[pairs[:, 1]]).T)
    members = {k: [k] for k in range(n)}
    merged = 0
    for k in np.argsort(d, kind="stable"):
        u, v = int(pairs[k, 0]), int(pairs[k, 1])
        gu, gv = group[u], group[v]
        if gu == gv:
            continue
        if len((sets[u] & sets[v]) - {0}) < 2 and len(sets[u] & sets[v]) < 2:
            continue
        if (0 in sets[u]) != (0 in sets[v]):
            continue   # a crack reaching the frame near a junction is no second junction
        mu, mv = members[gu], members[gv]
        allp = pos[mu + mv]
        if len(allp) > 2:
            span = np.hypot(*(allp[:, None, :] - allp[None, :, :]).reshape(-1, 2).T).max()
            if span > radius:
                continue
        for m in mv:
            group[m] = gu
        members[gu] = mu + mv
        del members[gv]
        merged += 1
    _, group = np.unique(group, return_inverse=True)
    return group.ravel(), merged


def _nodes_from_labels(labels: np.ndarray, merge_radius: float):
    """Junction nodes: positions (x, y), and sorted (node, label) incidence pairs."""
    ij, cl = junction_corners(labels)
    H, W = labels.shape
    if len(ij) == 0:
        return np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0, np.int64), 0, 0
    xy = corner_xy(ij)
    # clusters of 8-adjacent junction corners
    # (a corner on the frame, one of whose labels is 0, never joins one inside: a junction
    # a pixel from the frame, with a crack running on to the frame, stays a junction, with
    # a short edge to the border node, so the cell beyond it does not touch the frame)
    tree = cKDTree(xy)
    pairs = tree.query_pairs(1.5, output_type="ndarray")
    at_frame = (cl == 0).any(axis=1)
    pairs = pairs[at_frame[pairs[:, 0]] == at_frame[pairs[:, 1]]]
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(xy),) * 2)
    n_cl, cl_id = connected_components(g, directed=False)
    cnt = np.bincount(cl_id, minlength=n_cl)
    pos = np.column_stack([np.bincount(cl_id, xy[:, 0], n_cl), np.bincount(cl_id, xy[:, 1], n_cl)]) / cnt[:, None]
    node, lab = _label_sets(cl, cl_id, n_cl)
    # merge close Y's into X's
    starts = np.searchsorted(node, np.arange(n_cl + 1))
    sets = [frozenset(lab[starts[k]:starts[k + 1]].tolist()) for k in range(n_cl)]
    group, n_merged = _merge_close(pos, sets, merge_radius)
    if n_merged:
        n_g = int(group.max()) + 1
        cnt_g = np.bincount(group, weights=cnt, minlength=n_g)
        pos = np.column_stack([np.bincount(group, pos[:, 0] * cnt, n_g), np.bincount(group, pos[:, 1] * cnt, n_g)])
        pos /= cnt_g[:, None]
        key = np.unique(group[node] * np.int64(2**31) + lab)
        node, lab = key // np.int64(2**31), key % np.int64(2**31)
    # border nodes sit on the frame: snap them onto it exactly
    on_border = np.zeros(len(pos), bool)
    on_border[node[lab == 0]] = True
    for k, val in ((0, 0.0), (0, float(W)), (1, 0.0), (1, float(H))):
        near = on_border & (np.abs(pos[:, k] - val) < 1.0)
        pos[near, k] = val
    return pos, node, lab, len(ij), n_merged


def _frame_corners(labels: np.ndarray, lab: np.ndarray) -> tuple[list, np.ndarray]:
    """The image corners that belong to a cell, as (x, y, label), and the labels with fewer than three nodes.

    `lab` is the label of each (node, label) incidence pair; an image corner counts
    as a node of the cell that covers it.
    """
    H, W = labels.shape
    n_lab = int(labels.max())
    per_cell = np.bincount(lab[lab > 0], minlength=n_lab + 1)
    corner_nodes = []
    for (x, y), (r, c) in (((0, 0), (0, 0)), ((W, 0), (0, W - 1)), ((W, H), (H - 1, W - 1)),
                           ((0, H), (H - 1, 0))):
        f = int(labels[r, c])
        if f > 0:
            corner_nodes.append((x, y, f))
            per_cell[f] += 1
    present = np.bincount(labels.ravel(), minlength=n_lab + 1) > 0
    few = np.flatnonzero(present & (per_cell < 3))
    return corner_nodes, few[few > 0]


def _absorbing_map(labels: np.ndarray, few: np.ndarray) -> np.ndarray:
    """(n_labels + 1,) new label of each label: each of `few` goes to the neighbour it shares most sides with.

    Only neighbours not in `few` take a cell; a cell with none keeps its label.
    """
    n_lab = int(labels.max())
    _, _, _, lo, hi = label_sides(labels)
    both = (lo > 0)
    lo, hi = lo[both], hi[both]
    remap = np.arange(n_lab + 1)
    is_few = np.zeros(n_lab + 1, bool)
    is_few[few] = True
    a = np.concatenate([lo, hi])
    b = np.concatenate([hi, lo])
    sel = is_few[a] & ~is_few[b]
    if sel.any():
        keys, pc = np.unique(a[sel] * np.int64(n_lab + 1) + b[sel], return_counts=True)
        pa, pb = keys // (n_lab + 1), keys % (n_lab + 1)
        o = np.lexsort((-pc, pa))
        pa, pb = pa[o], pb[o]
        first = np.concatenate([[True], pa[1:] != pa[:-1]])
        remap[pa[first]] = pb[first]
    return remap


def _incidence(pos, node, lab, corner_nodes):
    """Nodes with the image corners appended: positions, label sets, and (node, cell) incidence pairs."""
    n_nodes = len(pos)
    node_sets = [set() for _ in range(n_nodes)]
    for u, l in zip(node.tolist(), lab.tolist()):
        node_sets[u].add(l)
    inc = lab > 0
    inc_node = [node[inc]]
    inc_cell = [lab[inc]]
    extra = []
    for x, y, f in corner_nodes:
        extra.append((x, y))
        node_sets.append({f, 0})
        inc_node.append(np.array([n_nodes + len(extra) - 1]))
        inc_cell.append(np.array([f]))
    if extra:
        pos = np.concatenate([pos, np.asarray(extra, float)])
    return pos, [frozenset(s) for s in node_sets], np.concatenate(inc_node), np.concatenate(inc_cell)


def label_graph(labels: np.ndarray, *, merge_radius: float = 0.0, rounds: int = 4) -> LabelGraph:
    """The junction nodes of a label image and the ring of each cell.

    Cells with fewer than three nodes are absorbed into their main neighbour and
    the nodes found again, up to `rounds` times.

    Parameters
    ----------
    labels : (H, W) int32
        Cell labels 1..F, 0 outside the region of interest.
    merge_radius : float
        Junctions closer than this (pixels) that share two labels are one node.
    rounds : int
        Rounds of absorption at most.

    Returns
    -------
    LabelGraph

    Raises
    ------
    NoInteriorCellsError
        If no cell has three or more nodes.

    Examples
    --------
    Three cells meeting in a T: three junctions on the frame, one inside, and the
    image corners.

    >>> lab = np.ones((40, 40), np.int32); lab[:, 20:] = 2; lab[20:, :] = 3
    >>> g = label_graph(lab)
    >>> g.n_junctions, len(g.pos), g.rings.sizes.tolist()
    (4, 8, [4, 4, 5])
    """
    n_absorbed = 0
    for _ in range(rounds):
        pos, node, lab, n_corners, n_merged = _nodes_from_labels(labels, merge_radius=merge_radius)
        corner_nodes, few = _frame_corners(labels, lab)
        if len(few) == 0:
            break
        remap = _absorbing_map(labels, few)
        n_absorbed += int((remap != np.arange(len(remap))).sum())
        if (remap == np.arange(len(remap))).all():
            break
        labels = remap[labels].astype(np.int32)
    n_junctions = len(pos)
    pos, node_sets, inc_node, inc_cell = _incidence(pos, node, lab, corner_nodes)
    ok = np.bincount(inc_cell, minlength=int(labels.max()) + 1)[inc_cell] >= 3
    inc_node, inc_cell = inc_node[ok], inc_cell[ok]
    if len(inc_cell) == 0:
        raise NoInteriorCellsError("no closed cell with three or more crack junctions was found")
    centroids = _cell_centroids(labels, int(labels.max()))
    r_cell, r_nodes, r_sizes, traced = _order_rings(pos, inc_node, inc_cell, node_sets, centroids, labels)
    return LabelGraph(labels=labels, pos=pos, node_sets=node_sets, rings=Rings(r_cell, r_nodes, r_sizes),
                      n_junctions=n_junctions, n_junction_corners=n_corners, n_nodes_merged=n_merged,
                      n_cells_absorbed=n_absorbed, n_rings_traced=traced)


def _cell_centroids(labels: np.ndarray, n: int) -> np.ndarray:
    """Pixel centroids (x, y) of labels 0..n; NaN where a label has no sampled pixel.

    The centroid only orders each cell's junctions by angle, so on large images
    (above 4 MP) every other row and column is enough.
    """
    step = 2 if labels.size > 4_000_000 else 1
    L = labels[::step, ::step]
    h, w = L.shape
    flat = L.ravel()
    cnt = np.bincount(flat, minlength=n + 1).astype(np.float64)
    cols = np.arange(w, dtype=np.float64) * step + 0.5
    rows = (np.arange(h, dtype=np.float64) * step + 0.5)[:, None]
    sx = np.bincount(flat, weights=np.broadcast_to(cols, (h, w)).ravel(), minlength=n + 1)
    sy = np.bincount(flat, weights=np.broadcast_to(rows, (h, w)).ravel(), minlength=n + 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.column_stack([sx / cnt, sy / cnt])


def _order_rings(pos, inc_node, inc_cell, node_sets, centroids, labels):
    """Order each cell's nodes along its boundary; return flat rings and the traced count."""
    missing = ~np.isfinite(centroids[:, 0])
    if missing[inc_cell].any():   # cells too small to be sampled: the mean of their junctions
        k = np.bincount(inc_cell, minlength=len(centroids)).astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.column_stack([np.bincount(inc_cell, pos[inc_node, 0], len(centroids)),
                                    np.bincount(inc_cell, pos[inc_node, 1], len(centroids))]) / k[:, None]
        centroids = np.where(missing[:, None], mean, centroids)
    d = pos[inc_node] - centroids[inc_cell]
    ang = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((ang, inc_cell))
    cell = inc_cell[order]
    nodes = inc_node[order]
    ucell, start, size = np.unique(cell, return_index=True, return_counts=True)
    # check: consecutive nodes share a label other than the cell
    nxt = np.arange(len(nodes)) + 1
    ends = start + size - 1
    nxt[ends] = start
    bad_cells = []
    a, b = nodes, nodes[nxt]
    for k in range(len(nodes)):
        common = node_sets[a[k]] & node_sets[b[k]]
        if len(common) < 2:
            bad_cells.append(cell[k])
    bad = set(bad_cells)
    rings = {}
    traced = 0
    for f in bad:
        k = int(np.searchsorted(ucell, f))
        members = nodes[start[k]:start[k] + size[k]]
        ring = _trace_ring(labels, int(f), pos[members])
        rings[int(f)] = members[ring] if ring is not None else members
        traced += 1
    out_cells, out_nodes, out_sizes = [], [], []
    for k, f in enumerate(ucell.tolist()):
        r = rings.get(f)
        if r is None:
            r = nodes[start[k]:start[k] + size[k]]
        out_cells.append(f)
        out_nodes.append(r)
        out_sizes.append(len(r))
    return np.asarray(out_cells), np.concatenate(out_nodes), np.asarray(out_sizes), traced


def _trace_ring(labels: np.ndarray, f: int, node_xy: np.ndarray):
    """Order the nodes of cell f along its traced outer contour."""
    rows, cols = np.nonzero(labels == f)
    if len(rows) == 0:
        return None
    r0, c0 = rows.min(), cols.min()
    crop = np.zeros((rows.max() - r0 + 3, cols.max() - c0 + 3), np.uint8)
    crop[rows - r0 + 1, cols - c0 + 1] = 1
    contours, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    cnt = max(contours, key=len).reshape(-1, 2).astype(np.float64)
    cnt += np.array([c0 - 1 + 0.5, r0 - 1 + 0.5])
    _, idx = cKDTree(cnt).query(node_xy)
    return np.argsort(idx, kind="stable")
