"""From the cell labels to the Mosaic: junctions, cell rings, sub-pixel refinement.

Geometry is on the pixel-corner lattice: pixel (row r, column c) covers
``[c, c+1] × [r, r+1]``, so the image is the box ``[0, W] × [0, H]`` with
x = column and y = row (:func:`corner_xy` is the one place that converts).

- A **junction** is a pixel corner where three or more labels meet (the region
  outside the image or the ROI counts as a label, so cracks reaching the border
  give border nodes). Adjacent junction corners are one cluster, one node.
- Without refinement, two nodes closer than the crack width that share a
  boundary (two Y's that are one X) are merged, shortest first, never letting a
  merged group grow wider than the crack width (no chaining). With refinement
  the decision is taken after it, on the sub-pixel positions: every edge then
  shorter than the crack width is contracted (a connected group of such edges
  becomes one node).
- Each cell's ring is its nodes in order along its boundary; consecutive nodes
  must share a second label (the neighbour across the edge between them), which
  is checked, with a contour trace as the fallback.
- Refinement (optional): near each end of each edge, a straight line is fitted to
  the medial-axis points (the mid-points of the pixel sides between the two
  labels) between 0.75 w + 1 and half the edge from the node (4 w farther at most where
  the crack curves: its points stray from the line by over 0.5 px RMS); each interior node
  moves to the least-squares intersection of its lines. At the tip of an acute
  wedge (two cracks meeting at a small angle, as at most T-junctions of young
  mud cracks) the node moves instead to the intersection of the wedge's two
  sides, since the third edge's centre line runs between the two cracks there.
  Nodes move one by one, so two close ones can pass each other and turn a ring
  into a bow tie; in such a ring the moved nodes are pulled back towards their
  pixel positions, only as far as the ring needs to be simple (:func:`_untangle`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely.geometry import Polygon, box

from ..errors import NoInteriorCellsError
from ..mosaic import Mosaic

__all__ = ["corner_xy", "junction_corners", "label_sides", "mosaic_from_labels", "GraphInfo"]

# An edge too short to fit borrows the line of the next edge when the crack turns less than
# this many degrees between them (twice the default corner tolerance τ).
STRAIGHT_TURN = 20.0
# Nodes whose two closest crack directions are less than this many degrees apart are wedge
# tips: they may move farther than their shortest edge in the refinement.
WEDGE_ANGLE = 60.0
# Where the centre line strays from its fitted line by more than this (RMS, pixels), the crack
# curves, and the line near that end covers at most FIT_WIDTHS crack widths of it.
CURVED_PX = 0.5
FIT_WIDTHS = 4.0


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


@dataclass
class GraphInfo:
    n_junction_corners: int = 0
    n_nodes_merged: int = 0
    n_cells_absorbed: int = 0
    n_rings_traced: int = 0
    n_nodes_refined: int = 0
    n_nodes_untangled: int = 0
    stages: dict = field(default_factory=dict)
    labels: np.ndarray | None = None        # the label image the mosaic was built from (after absorptions)
    cell_labels: np.ndarray | None = None   # (F,) the label of each cell of the mosaic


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


def _boundary_points(labels: np.ndarray):
    """Mid-points of the pixel sides between two different labels, with the label pair."""
    xy, _, _, lo, hi = label_sides(labels)
    return xy, lo, hi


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


def _fit_lines(gid: np.ndarray, q: np.ndarray, m: int, wts: np.ndarray | None = None, spread: bool = False):
    """Total-least-squares line per group: (centre x, y, direction angle, ok[, variance across the line])."""
    wts = np.ones(len(gid)) if wts is None else wts
    n = np.bincount(gid, wts, minlength=m)
    cnt = np.bincount(gid, minlength=m)
    with np.errstate(invalid="ignore", divide="ignore"):
        mx = np.bincount(gid, wts * q[:, 0], m) / n
        my = np.bincount(gid, wts * q[:, 1], m) / n
        dx, dy = q[:, 0] - mx[gid], q[:, 1] - my[gid]
        sxx = np.bincount(gid, wts * dx * dx, m) / n
        syy = np.bincount(gid, wts * dy * dy, m) / n
        sxy = np.bincount(gid, wts * dx * dy, m) / n
    theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    tr = sxx + syy
    det = sxx * syy - sxy ** 2
    disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0))
    l1, l2 = tr / 2 + disc, tr / 2 - disc
    ok = (cnt >= 4) & np.isfinite(theta) & (l1 > 4.0 * np.maximum(l2, 1e-12))
    if spread:
        return mx, my, theta, ok, l2
    return mx, my, theta, ok


def _centre_points(grey: np.ndarray, q: np.ndarray, normal: np.ndarray, half: float) -> np.ndarray:
    """Move points across the crack to the darkness-weighted centre of the crack profile."""
    k = min(int(np.ceil(half * 2)), 16)   # samples every 0.5 px, at most 33 per profile
    t = np.linspace(-half, half, 2 * k + 1)
    sx = (q[:, 0:1] + normal[:, 0:1] * t[None, :] - 0.5).astype(np.float32)   # pixel centres sit at +0.5
    sy = (q[:, 1:2] + normal[:, 1:2] * t[None, :] - 0.5).astype(np.float32)
    if len(q) == 0:
        return q, np.zeros(0)
    chunk = 30000  # cv2.remap takes maps of fewer than 32767 rows
    v = np.concatenate([cv2.remap(grey, sx[i:i + chunk], sy[i:i + chunk], cv2.INTER_LINEAR,
                                  borderMode=cv2.BORDER_REPLICATE) for i in range(0, len(sx), chunk)])
    v = v.astype(np.float64)
    # ground level: a straight line through the means of the outer quarters of
    # the profile, so that shading across the crack does not pull the centre
    q4 = max(1, len(t) // 4)
    left, right = v[:, :q4].mean(axis=1), v[:, -q4:].mean(axis=1)
    tl, tr = t[:q4].mean(), t[-q4:].mean()
    base = left[:, None] + (right - left)[:, None] * ((t[None, :] - tl) / (tr - tl))
    wt = np.maximum(base - v, 0.0)
    tot = wt.sum(axis=1)
    off = np.where(tot > 0, (wt * t[None, :]).sum(axis=1) / np.maximum(tot, 1e-12), 0.0)
    return q + normal * off[:, None], tot


def _parallel(A: np.ndarray) -> np.ndarray:
    """Whether each node's normal-equation matrix Σ n nᵀ comes from (nearly) parallel lines only."""
    tr = A[..., 0, 0] + A[..., 1, 1]
    det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    return det < 0.05 * tr * tr / 4


def _flat_lines(pos, lines):
    """The fitted lines of all edge ends as flat arrays: node, edge, normal, centre, direction.

    The direction is the line's unit vector pointing from the node into its edge.
    """
    u = np.concatenate([x[0] for x in lines])
    e = np.concatenate([x[1] for x in lines])
    nn = np.concatenate([x[2] for x in lines])
    c = np.concatenate([x[3] for x in lines])
    d = np.column_stack([nn[:, 1], -nn[:, 0]])
    d[((c - pos[u]) * d).sum(axis=1) < 0] *= -1
    return u, e, nn, c, d


def _refine(pos, rings_cell, rings_nodes, rings_sizes, node_sets, labels, w, movable, grey=None):
    """Move nodes to the intersection of lines fitted to the crack centre lines near them.

    Each edge end gets a line fitted to the medial-axis points of the edge between
    0.75 w + 1 and half the edge from the node (where those points stray from their
    line by more than 0.5 px RMS, the crack curves: only up to 4 w farther); with `grey` (cracks dark), each point is
    first moved across the crack to the darkness-weighted centre of the crack's
    profile (w + 2 px each side, ground level a straight line through the
    profile's outer quarters; twice, the second time centred on the first), which is sub-pixel.
    A node its own lines cannot place also takes, for each edge too short to fit, the
    line of the edge that continues it straight (:func:`_continuation_lines`), and a T
    between two close junctions on a straight crack takes that crack's line
    (:func:`_straight_t`). A node moves up to its shortest edge (1-8 w); at the tip of a wedge of angle φ < 60° up to
    w / sin(φ/2) (at most 8 w), but that far only back along the wedge's bisector.
    Wedge tips are then moved by :func:`_wedge_tips`.
    """
    pts, lo, hi = _boundary_points(labels)
    key = lo * np.int64(2**31) + hi
    o = np.argsort(key, kind="stable")
    key_s, pts_s = key[o], pts[o]
    if grey is not None:  # profiles are read from the image smoothed at a quarter crack width
        grey = cv2.GaussianBlur(np.asarray(grey, np.float32), (0, 0), max(0.5, w / 4.0))
    # edges (a, b, neighbour) from consecutive ring nodes
    starts = np.concatenate([[0], np.cumsum(rings_sizes)])[:-1]
    nxt = np.arange(len(rings_nodes)) + 1
    nxt[starts + rings_sizes - 1] = starts
    cells = np.repeat(rings_cell, rings_sizes)
    ea, eb = rings_nodes, rings_nodes[nxt]
    nb = np.full(len(ea), -1, np.int64)
    for k in range(len(ea)):
        common = (node_sets[ea[k]] & node_sets[eb[k]]) - {int(cells[k])}
        if len(common) == 1:
            nb[k] = next(iter(common))
    ok = (nb > 0) & (cells < nb)  # each interior edge once
    ea, eb, ekey = ea[ok], eb[ok], cells[ok] * np.int64(2**31) + nb[ok]
    if len(ea) == 0:
        return pos, 0
    s0 = np.searchsorted(key_s, ekey, "left")
    s1 = np.searchsorted(key_s, ekey, "right")
    cnt = s1 - s0
    edge_id = np.repeat(np.arange(len(ea)), cnt)
    idx = np.repeat(s0 - np.concatenate([[0], np.cumsum(cnt)])[:-1], cnt) + np.arange(cnt.sum())
    p = pts_s[idx]
    elen = np.hypot(*(pos[eb] - pos[ea]).T)
    half = w + 2.0                # crack profile half-length: the crack and w/2 + 2 px of ground each side
    d0 = 0.75 * w + 1.0           # clear of the junction's own blob
    d1 = np.maximum(d0 + 3.0, np.minimum(0.5 * elen, elen - d0))
    # on a curved crack, only 4 w beyond the start: the crack's tangent near the node (a
    # line fitted farther along it meets the others off the junction)
    d1_curved = np.maximum(d0 + 3.0, np.minimum(d1, d0 + FIT_WIDTHS * w))
    new = pos.copy()
    A = np.zeros((len(pos), 2, 2))
    bvec = np.zeros((len(pos), 2))
    nlines = np.zeros(len(pos), np.int64)
    m = len(ea)
    lines = []   # per fitted edge end: node, edge, unit normal, centre
    for end in (ea, eb):
        dist = np.hypot(*(p - pos[end[edge_id]]).T)
        sel = (dist >= d0) & (dist <= d1[edge_id])
        _, _, _, _, spread = _fit_lines(edge_id[sel], p[sel], m, spread=True)
        curved = np.sqrt(np.nan_to_num(spread)) > CURVED_PX
        sel = (dist >= d0) & (dist <= np.where(curved, d1_curved, d1)[edge_id])
        gid, q = edge_id[sel], p[sel]
        mx, my, theta, good = _fit_lines(gid, q, m)
        if grey is not None and len(q):
            normal = np.column_stack([-np.sin(theta), np.cos(theta)])[gid]
            q2, tot = _centre_points(grey, q, normal, half)
            q2, tot = _centre_points(grey, q2, normal, half)  # again, centred on the crack
            okp = tot > 0
            mx, my, theta, good2 = _fit_lines(gid[okp], q2[okp], m)
            good &= good2
        e_ok = np.flatnonzero(good)
        u = end[e_ok]
        nn = np.column_stack([-np.sin(theta[e_ok]), np.cos(theta[e_ok])])
        c = np.column_stack([mx[e_ok], my[e_ok]])
        np.add.at(A, u, nn[:, :, None] * nn[:, None, :])
        np.add.at(bvec, u, nn * (nn * c).sum(axis=1)[:, None])
        np.add.at(nlines, u, 1)
        lines.append((u, e_ok, nn, c))
    # a node its own lines cannot place (fewer than two, or parallel: the two halves of the
    # crack a T sits on) borrows lines for its edges too short to fit
    unplaced = (nlines < 2) | _parallel(A)
    borrowed = _continuation_lines(pos, ea, eb, lines, unplaced)
    if len(borrowed[0]):
        u, nn, c, _ = borrowed
        np.add.at(A, u, nn[:, :, None] * nn[:, None, :])
        np.add.at(bvec, u, nn * (nn * c).sum(axis=1)[:, None])
        np.add.at(nlines, u, 1)
    # a T between two close junctions on a straight crack takes the crack's line
    _straight_t(pos, ea, eb, elen, lines, A, bvec, nlines, unplaced, d0, w)
    # a node may move up to its shortest edge (the tip of a thin wedge lies well
    # beyond the last pixel of the wedge), at least one and at most 8 crack widths
    reach = np.full(len(pos), np.inf)
    np.minimum.at(reach, ea, elen)
    np.minimum.at(reach, eb, elen)
    reach = np.clip(reach, max(1.0, w), max(1.0, 8.0 * w))
    # at the tip of a wedge of angle phi the ground ends w / (2 sin(phi/2)) short of where
    # the two cracks meet (farther when blurred): such a node may move twice that, even
    # past its shortest edge (which often runs from it to the tip)
    phi, bis = _wedge_angles(pos, lines)
    acute = phi < np.deg2rad(WEDGE_ANGLE)
    reach_tip = reach.copy()
    reach_tip[acute] = np.maximum(reach[acute], np.minimum(w / np.maximum(np.sin(phi[acute] / 2), 1e-9), 8.0 * w))
    cand = np.flatnonzero((nlines >= 2) & movable)
    cand = cand[~_parallel(A[cand])]
    M, b = A[cand], bvec[cand]
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    q = np.column_stack([M[:, 1, 1] * b[:, 0] - M[:, 0, 1] * b[:, 1],
                         M[:, 0, 0] * b[:, 1] - M[:, 1, 0] * b[:, 0]]) / det[:, None]
    step = q - pos[cand]
    dist = np.hypot(*step.T)
    # a wedge-tip node moves farther only towards the tip: back along its wedge's bisector
    ahead = -(step * bis[cand]).sum(axis=1) >= 0.8 * dist
    near = (dist <= reach[cand]) | ((dist <= reach_tip[cand]) & ahead)
    new[cand[near]] = q[near]
    # wedge tips: where two cracks meet at an acute angle the ground between them
    # ends well before they do, and the third edge's centre line runs between the
    # two cracks there; the tip is where the two wedge sides meet
    tip, tq = _wedge_tips(pos, lines, ea, eb, elen, d0, movable)
    new[tip] = tq
    return new, int(len(np.union1d(cand[near], tip)))


def _straight_t(pos, ea, eb, elen, lines, A, bvec, nlines, borrowed, d0, w):
    """A T on a straight crack between two close junctions takes that crack's line.

    Both of the node's edges along the crack are short (their fit windows reach the
    next junction's blob), so their own fits rest on a few points and turn the T's
    straight angle into a corner. When each short edge continues straight beyond its
    far node into a fitted line and the two lines agree (within 5° and w/2), they
    replace the node's own short fits, or join its lines where an edge has no fit
    and the node did not borrow it already (`borrowed`); `A`, `bvec` and `nlines`
    are updated in place.
    """
    short = elen < 2 * d0 + 3.0
    if not short.any():
        return
    strong = [(u[~short[e]], e[~short[e]], nn[~short[e]], c[~short[e]]) for u, e, nn, c in lines]
    bu, bn, bc, bk = _continuation_lines(pos, ea, eb, strong, np.ones(len(pos), bool))
    keep = short[bk]
    bu, bn, bc, bk = bu[keep], bn[keep], bc[keep], bk[keep]
    order = np.argsort(bu, kind="stable")
    bu, bn, bc, bk = bu[order], bn[order], bc[order], bk[order]
    first = np.flatnonzero(np.r_[True, bu[1:] != bu[:-1]])
    count = np.diff(np.r_[first, len(bu)])
    own = _lines_by_end(lines)
    cos5 = np.cos(np.deg2rad(5.0))
    for i in first[count == 2]:
        x = int(bu[i])
        n1, n2, c1, c2 = bn[i], bn[i + 1], bc[i], bc[i + 1]
        if abs(float(np.dot(n1, n2))) < cos5 or abs(float(np.dot(n1, c2 - c1))) > w / 2:
            continue
        for j in (i, i + 1):
            fit = own.get((x, int(bk[j])))
            if fit is not None:   # the crack's line replaces the short fit
                A[x] -= np.outer(fit[0], fit[0])
                bvec[x] -= fit[0] * float(np.dot(fit[0], fit[1]))
            elif borrowed[x]:
                continue          # an unplaced node already took this line
            else:
                nlines[x] += 1
            A[x] += np.outer(bn[j], bn[j])
            bvec[x] += bn[j] * float(np.dot(bn[j], bc[j]))


def _wedge_angles(pos, lines) -> tuple[np.ndarray, np.ndarray]:
    """The two closest fitted crack directions at each node: their angle and bisector.

    Returns the angle (radians; π where a node has fewer than two lines) and the unit
    bisector of the two directions (pointing from the node into the wedge between them).
    """
    phi, bis = np.full(len(pos), np.pi), np.zeros((len(pos), 2))
    u, _, _, _, d = _flat_lines(pos, lines)
    o = np.argsort(u, kind="stable")
    u, d = u[o], d[o]
    i, j = [], []
    for k in range(1, len(u)):   # pairs of lines at the same node, k apart in the sorted list
        same = np.flatnonzero(u[k:] == u[:-k])
        if not len(same):
            break
        i.append(same)
        j.append(same + k)
    if not i:
        return phi, bis
    i, j = np.concatenate(i), np.concatenate(j)
    cos = (d[i] * d[j]).sum(axis=1)
    o = np.lexsort((-cos, u[i]))
    first = o[np.concatenate([[True], u[i][o][1:] != u[i][o][:-1]])]   # the closest pair per node
    node = u[i][first]
    phi[node] = np.arccos(np.clip(cos[first], -1.0, 1.0))
    b = d[i][first] + d[j][first]
    bis[node] = b / np.maximum(np.hypot(*b.T), 1e-12)[:, None]
    return phi, bis


def _lines_by_end(lines) -> dict:
    """The fitted lines keyed by edge end: (node, edge) -> (unit normal, centre)."""
    out = {}
    for u, e, nn, c in lines:
        for x, k, n1, c1 in zip(u.tolist(), e.tolist(), nn, c):
            out[(x, k)] = (n1, c1)
    return out


def _continuation_lines(pos, ea, eb, lines, unplaced, max_turn=STRAIGHT_TURN):
    """Lines for edge ends too short to fit, from the crack they continue straight.

    An edge shorter than the fit window has no centre-line points of its own, and
    its ends are placed by the other edges alone: a wedge tip 1.5 w from a
    T-junction on the same straight crack lands a pixel off that crack, which
    turns the T's straight angle by 10° or more. When the crack runs on straight
    through the edge's other end (the next edge there turns by less than
    `max_turn` degrees), the line fitted to that next edge near the shared node
    is the short edge's line as well.

    Parameters
    ----------
    pos : (V, 2) float
    ea, eb : (E,) int
        End nodes of the fitted edges.
    lines : list of (u, e, normal, centre)
        Fitted lines per edge end, as built by :func:`_refine` (ends at `ea`, then at `eb`).
    unplaced : (V,) bool
        Nodes their own lines cannot place (fewer than two, or nearly parallel); only
        these borrow, so a node its own lines fix is never pulled onto a neighbour's line.
    max_turn : float
        Degrees.

    Returns
    -------
    nodes : (L,) int
        The node of each borrowed line (the short edge's far end from the continuation).
    normals, centres : (L, 2) float
    edges : (L,) int
        The short edge each line is borrowed for.
    """
    have = _lines_by_end(lines)
    inc: dict[int, list[int]] = {}
    for k, (a, b) in enumerate(zip(ea.tolist(), eb.tolist())):
        inc.setdefault(a, []).append(k)
        inc.setdefault(b, []).append(k)
    cos_max = -np.cos(np.deg2rad(max_turn))
    out_u, out_k, out_n, out_c = [], [], [], []
    for k, (a, b) in enumerate(zip(ea.tolist(), eb.tolist())):
        for x, y in ((a, b), (b, a)):
            if (x, k) in have or not unplaced[x]:
                continue
            d = pos[x] - pos[y]
            dn = np.hypot(*d)
            if dn == 0:
                continue
            best, line = cos_max, None
            for k2 in inc.get(y, ()):
                if k2 == k or (y, k2) not in have:
                    continue
                n2, c2 = have[(y, k2)]
                t = np.array([n2[1], -n2[0]])
                z = ea[k2] if eb[k2] == y else eb[k2]
                if np.dot(t, pos[z] - pos[y]) < 0:
                    t = -t
                cosang = float(np.dot(t, d)) / dn
                if cosang < best:
                    best, line = cosang, (n2, c2)
            if line is not None and abs(np.dot(line[0], pos[x] - line[1])) <= dn:
                out_u.append(x)
                out_k.append(k)
                out_n.append(line[0])
                out_c.append(line[1])
    if not out_u:
        return np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.int64)
    return np.asarray(out_u, np.int64), np.asarray(out_n), np.asarray(out_c), np.asarray(out_k, np.int64)


def _wedge_tips(pos, lines, ea, eb, elen, d0, movable):
    """Nodes at the tip of an acute wedge, and the tips: where the wedge's two sides meet.

    At a three-edge node the two edges with the smallest angle between them bound
    a wedge of ground. The ground ends where the two cracks touch, short of the
    tip by about w / (2 sin(φ/2)) for a wedge of angle φ, so the node (where the
    labels meet) sits there, and the third edge's centre line starts between the
    two cracks, not on the one that runs on. When the wedge is acute and its two
    sides' lines meet ahead of the node (along the third edge, before its far end)
    and farther than the fit window's start, the third line is not used: the node
    moves to the two sides' intersection.

    Parameters
    ----------
    pos : (V, 2) float
        Node positions.
    lines : list of (u, e, normal, centre)
        The fitted lines per edge end: node (L,), edge (L,), unit normal (L, 2) and
        centre point (L, 2).
    ea, eb : (E,) int
        The end nodes of the fitted (interior) edges.
    elen : (E,) float
        Their lengths.
    d0 : float
        Start of the fit window from the node, pixels.
    movable : (V,) bool

    Returns
    -------
    nodes : (T,) int
    tips : (T, 2) float
    """
    u, e, nn, c, d = _flat_lines(pos, lines)
    deg = np.bincount(np.concatenate([ea, eb]), minlength=len(pos))
    nl = np.bincount(u, minlength=len(pos))
    three = (nl == 3) & (deg == 3) & movable
    sel = three[u]
    u, e, nn, c, d = u[sel], e[sel], nn[sel], c[sel], d[sel]
    if len(u) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 2))
    o = np.argsort(u, kind="stable")
    u, e = u[o].reshape(-1, 3), e[o].reshape(-1, 3)
    nn, c, d = nn[o].reshape(-1, 3, 2), c[o].reshape(-1, 3, 2), d[o].reshape(-1, 3, 2)   # d: into the edge
    node = u[:, 0]
    p = pos[node]
    pairs = np.array([[0, 1], [0, 2], [1, 2]])
    third = np.array([2, 1, 0])
    cosang = np.stack([(d[:, i] * d[:, j]).sum(axis=-1) for i, j in pairs], axis=1)
    k = np.argmax(cosang, axis=1)                               # the smallest angle: the wedge
    r = np.arange(len(node))
    i, j, t = pairs[k, 0], pairs[k, 1], third[k]
    n1, n2 = nn[r, i], nn[r, j]
    b1, b2 = (n1 * c[r, i]).sum(axis=1), (n2 * c[r, j]).sum(axis=1)
    det = n1[:, 0] * n2[:, 1] - n1[:, 1] * n2[:, 0]
    acute = (cosang[r, k] > 0) & (np.abs(det) > 1e-3)
    sdet = np.where(acute, det, 1.0)
    x = np.column_stack([(b1 * n2[:, 1] - b2 * n1[:, 1]) / sdet, (n1[:, 0] * b2 - n2[:, 0] * b1) / sdet])
    dx = x - p
    dist = np.hypot(dx[:, 0], dx[:, 1])
    et = e[r, t]
    along = (dx * d[r, t]).sum(axis=1)
    ok = acute & (dist > d0) & (along > 0.5 * dist) & (dist < elen[et])
    return node[ok], x[ok]


def _ring_next(r_sizes):
    """Index of the next entry of each ring entry (rings stored one after another)."""
    starts = np.concatenate([[0], np.cumsum(r_sizes)])[:-1]
    nxt = np.arange(int(np.sum(r_sizes))) + 1
    nxt[starts + r_sizes - 1] = starts
    return starts, nxt


def _contract_short(pos, r_cell, r_nodes, r_sizes, limit, kind):
    """Merge the two ends of every edge shorter than `limit` (after refinement).

    `pos` may carry more columns than x, y (other positions of the same nodes): a
    merged node takes the mean of each; lengths are measured on the first two.
    Only nodes of one `kind` merge (0 inner, 1 border: on the frame or the ROI edge,
    2 image corner): a crack that reaches the frame near a junction makes no second
    junction, and merging would pull the junction onto the frame or the border node
    off it; a corner merged with a border node beside it would cut the corner off
    the corner cell. Rings left with fewer than three nodes are dropped. Returns the
    rings, the positions, the kinds and the number of merges.
    """
    starts, nxt = _ring_next(r_sizes)
    a, b = r_nodes, r_nodes[nxt]
    short = (np.hypot(*(pos[a, :2] - pos[b, :2]).T) < limit) & (kind[a] == kind[b])
    if not short.any():
        return r_nodes, r_sizes, r_cell, pos, kind, 0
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
    flat, sizes = _drop_spikes(flat, sizes)
    ring = np.repeat(np.arange(len(sizes)), sizes)
    good = sizes >= 3
    sel = good[ring]
    merged = int(n - n_comp)
    return flat[sel], sizes[good], r_cell[good], newpos, newkind, merged


def _drop_spikes(flat, sizes):
    """Remove the spikes a contraction leaves in a ring: a, b, a becomes a.

    A ring that reaches out to a node and back along the same edge (a thin spike of
    its cell whose base was contracted through a neighbour's short edge) visits the
    spike's base twice; the spike has no area, and the ring without it is simple.
    """
    starts = np.concatenate([[0], np.cumsum(sizes)])
    repeats = [k for k in range(len(sizes)) if len(np.unique(flat[starts[k]:starts[k + 1]])) < sizes[k]]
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


def _untangle(pos0, pos, r_nodes, r_sizes, rounds: int = 4):
    """Pull back the refined nodes that make a ring cross itself.

    Refinement moves each node on its own; two nodes a few pixels apart at the tip
    of a thin wedge can pass each other and turn the ring into a bow tie (an invalid
    polygon, with a wrong area). In each such ring the moved nodes go back to their
    pixel positions `pos0`, the farthest moved first, until the ring is simple; then
    each of them moves out again as far as the ring allows (bisection on the fraction
    of its move, to 1/64). A node is shared by up to four rings, so the test is
    repeated up to `rounds` times. Returns the positions and how many nodes moved back.
    """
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


def _assemble(pos, labels, r_cell, r_nodes, r_sizes, *, scale, roi_used, units):
    """The Mosaic of the rings at node positions `pos` (pixels): rings oriented, unused nodes dropped.

    Returns the mosaic, which rings were kept, and which of `pos` it uses.
    """
    H, W = labels.shape
    # cells touching label 0 (frame or ROI edge) are not interior
    lp = np.pad(labels, 1)
    border = np.zeros(int(labels.max()) + 1, bool)
    edge0 = (lp[1:-1, :-2] == 0) | (lp[1:-1, 2:] == 0) | (lp[:-2, 1:-1] == 0) | (lp[2:, 1:-1] == 0)
    border[np.unique(labels[edge0])] = True
    interior = ~border[r_cell]
    # orient rings counter-clockwise (positive area in x, y)
    starts = np.concatenate([[0], np.cumsum(r_sizes)])
    xy = pos[r_nodes]
    nxt = np.arange(len(r_nodes)) + 1
    nxt[starts[1:] - 1] = starts[:-1]
    rel = xy - np.repeat(xy[starts[:-1]], r_sizes, axis=0)
    cross = rel[:, 0] * rel[nxt, 1] - rel[:, 1] * rel[nxt, 0]
    area = np.add.reduceat(cross, starts[:-1])
    good = area > 0
    rev = area < 0
    flat = r_nodes.copy()
    for k in np.flatnonzero(rev):
        flat[starts[k]:starts[k + 1]] = flat[starts[k]:starts[k + 1]][::-1]
    good |= rev
    keep = np.repeat(good, r_sizes)
    flat, sizes, interior = flat[keep], r_sizes[good], interior[good]
    used = np.zeros(len(pos), bool)
    used[flat] = True
    remap = np.cumsum(used) - 1
    sxy = np.broadcast_to(np.asarray(scale, dtype=np.float64), (2,))
    nodes = pos[used] * sxy
    cell_nodes = remap[flat]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    if roi_used:
        polys = shapely.polygons(shapely.linearrings(nodes[cell_nodes], indices=np.repeat(np.arange(len(sizes)), sizes)))
        union = shapely.union_all(shapely.make_valid(polys))
        if not isinstance(union, Polygon):
            parts = [p for p in shapely.get_parts(union) if isinstance(p, Polygon)]
            union = max(parts, key=lambda p: p.area)
        domain = Polygon(union.exterior)
    else:
        domain = box(0.0, 0.0, W * sxy[0], H * sxy[1])
    mosaic = Mosaic(nodes, cell_nodes, offsets, domain=domain, units=units, interior=interior)
    return mosaic, good, used


def mosaic_from_labels(labels: np.ndarray, *, crack_width: float, refine: bool = True, scale=1.0,
                       units: str = "px", roi_used: bool = False, grey: np.ndarray | None = None,
                       merge_width: float | None = None) -> tuple[Mosaic, GraphInfo]:
    """Build the chord-polygon Mosaic of a cell label image.

    Parameters
    ----------
    labels : (H, W) int32
        Cell labels 1..F, 0 outside the region of interest.
    crack_width : float
        Crack width w in pixels of `labels` as the mask shows it (sets the fit
        window, and the merge radius unless `merge_width` is given).
    refine : bool
        Sub-pixel refinement of interior nodes by line fits; close junctions are
        then merged on the refined positions (edges shorter than w contracted)
        instead of on the pixel corners.
    scale : float or (sx, sy)
        Multiply coordinates by this (working scale back to the photo's pixels,
        times units per pixel); two factors when the resized image's aspect ratio
        differs slightly from the photo's.
    units : str
    roi_used : bool
        If true the domain is the union of the cells, else the image box.
    grey : (H, W) float, optional
        The photo with cracks dark, for sub-pixel centre lines in the refinement.
    merge_width : float, optional
        Junctions closer than this (pixels of `labels`) are one; default `crack_width`.
        The pipeline passes the width measured at full resolution when the cracks
        are so thin at the working scale that the mask shows them wider.

    Returns
    -------
    mosaic : Mosaic
        Cells touching label 0 (the ROI edge or the frame) are not interior.
    info : GraphInfo

    Raises
    ------
    NoInteriorCellsError
        If no cell has three or more junctions.

    Examples
    --------
    >>> lab = np.ones((40, 40), np.int32); lab[:, 20:] = 2; lab[20:, :] = 3
    >>> m, _ = mosaic_from_labels(lab, crack_width=2.0)
    >>> m.n_cells, sorted(m.cell_areas.tolist())
    (3, [400.0, 400.0, 800.0])
    """
    info = GraphInfo()
    labels = np.ascontiguousarray(labels, dtype=np.int32)
    H, W = labels.shape
    w = float(crack_width)
    wm = w if merge_width is None else float(merge_width)
    for _ in range(4):
        pos, node, lab, n_corners, n_merged = _nodes_from_labels(labels, merge_radius=0.0 if refine else wm)
        n_lab = int(labels.max())
        inc = lab > 0
        per_cell = np.bincount(lab[inc], minlength=n_lab + 1)
        # image corners belong to the cell that covers them
        corner_nodes = []
        for (x, y), (r, c) in (((0, 0), (0, 0)), ((W, 0), (0, W - 1)), ((W, H), (H - 1, W - 1)),
                               ((0, H), (H - 1, 0))):
            f = int(labels[r, c])
            if f > 0:
                corner_nodes.append((x, y, f))
                per_cell[f] += 1
        present = np.bincount(labels.ravel(), minlength=n_lab + 1) > 0
        few = np.flatnonzero(present & (per_cell < 3))
        few = few[few > 0]
        if len(few) == 0:
            break
        # absorb cells with fewer than three nodes (islands, lenses) into their main neighbour
        _, lo, hi = _boundary_points(labels)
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
        info.n_cells_absorbed += int((remap != np.arange(n_lab + 1)).sum())
        if (remap == np.arange(n_lab + 1)).all():
            break
        labels = remap[labels].astype(np.int32)
    info.n_junction_corners = n_corners
    info.n_nodes_merged = n_merged
    n_nodes = len(pos)
    node_sets = [set() for _ in range(n_nodes)]
    for u, l in zip(node.tolist(), lab.tolist()):
        node_sets[u].add(l)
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
    node_sets = [frozenset(s) for s in node_sets]
    inc_node = np.concatenate(inc_node)
    inc_cell = np.concatenate(inc_cell)
    ok = np.bincount(inc_cell, minlength=int(labels.max()) + 1)[inc_cell] >= 3
    inc_node, inc_cell = inc_node[ok], inc_cell[ok]
    if len(inc_cell) == 0:
        raise NoInteriorCellsError("no closed cell with three or more crack junctions was found")
    centroids = _cell_centroids(labels, int(labels.max()))
    r_cell, r_nodes, r_sizes, traced = _order_rings(pos, inc_node, inc_cell, node_sets, centroids, labels)
    info.n_rings_traced = traced
    if refine:
        movable = np.array([0 not in s for s in node_sets])
        pos_px = pos
        pos, info.n_nodes_refined = _refine(pos, r_cell, r_nodes, r_sizes, node_sets, labels, w, movable, grey)
        kind = np.where(movable, 0, 1)
        kind[n_nodes:] = 2   # the image corners
        r_nodes, r_sizes, r_cell, both, kind, n_c = _contract_short(np.hstack([pos, pos_px]), r_cell, r_nodes,
                                                                   r_sizes, wm, kind)
        pos, info.n_nodes_untangled = _untangle(both[:, 2:], both[:, :2], r_nodes, r_sizes)
        if info.n_nodes_untangled:   # a node pulled back may now lie within w of a neighbour
            both = np.hstack([pos, both[:, 2:]])
            r_nodes, r_sizes, r_cell, both, kind, n_u = _contract_short(both, r_cell, r_nodes, r_sizes, wm, kind)
            n_c += n_u
            # merging moves nodes to their mean: untangle what that crossed
            pos, n_again = _untangle(both[:, 2:], both[:, :2], r_nodes, r_sizes)
            info.n_nodes_untangled += n_again
        info.n_nodes_merged += n_c
    pos0 = both[:, 2:] if refine else pos
    mosaic, good, used = _assemble(pos, labels, r_cell, r_nodes, r_sizes, scale=scale, roi_used=roi_used,
                                   units=units)
    if refine:
        # refinement moves each node on its own; where the cells it leaves overlap, leave
        # gaps or cross (a node pushed past a neighbour's edge, or out of the frame), the
        # nodes involved go back to their pixel positions, which tile the frame
        reverted = np.zeros(len(pos), bool)
        for _ in range(4):
            bad = np.flatnonzero(used)[mosaic.broken_nodes()]
            bad = bad[np.any(pos[bad] != pos0[bad], axis=1)]
            if len(bad) == 0:
                break
            pos = pos.copy()
            pos[bad] = pos0[bad]
            reverted[bad] = True
            mosaic, good, used = _assemble(pos, labels, r_cell, r_nodes, r_sizes, scale=scale, roi_used=roi_used,
                                           units=units)
        info.n_nodes_untangled += int(reverted.sum())
    info.labels = labels
    info.cell_labels = np.asarray(r_cell)[good]
    return mosaic, info
