"""The crack network of an extracted mosaic: each edge's traced crack, width, evidence and generation.

The mosaic of a photo (:func:`~crackvision.image.graph.mosaic_from_labels`) has
straight chords between junctions, as the paper's polygons do. The crack itself
runs along the line where the two cells' labels meet, the medial axis of the
crack. :func:`trace_network` keeps, for every edge of the mosaic:

- **its traced path**: the mid-points of the pixel sides between the two cells,
  ordered along the chord (by a nearest-neighbour walk where the crack bends back
  along it) and smoothed over one crack width, from node to node (sub-pixel; edges
  along the frame are their chords);
- **its width**: the median over the path of the crack's full width at half depth
  across it, read from the image (:func:`crack_profile_widths`; without the image,
  twice the ridge scale or the crack mask's width across it);
- **its ridge evidence**: the median ridge strength along it
  (:mod:`crackvision.image.ridge`; NaN without a ridge response).

:func:`crack_generations` orders the cracks: edges that continue each other
straight through a junction are one crack; when the widths split into a wide and a
thin class, the thin cracks are peeled off one at a time, thinnest first, each with
the dead ends and bridges it leaves, unless a wide crack would go with it (a crack
that ends in a T on another is younger, so the thin one it ends on is primary too);
what stays is generation 1, a closed network. :func:`merge_cells_across` removes
chosen edges by merging the labels on their two sides, so the mosaic without them
can be rebuilt.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

__all__ = ["CrackNetwork", "trace_network", "crack_profile_widths", "crack_generations", "merge_cells_across", "width_classes",
           "network_for", "traced_cells", "crack_interior_cells", "share_out_cells"]

# Edges that turn by less than this at a junction continue one crack through it.
THROUGH_TURN = 40.0
# A thin class of cracks exists when the two classes' widths differ by at least this factor...
WIDTH_RATIO = 1.5
# ... and each holds at least this share of the network's length.
CLASS_SHARE = 0.1
# Consecutive traced points farther apart than this (pixels) show a misordered path.
JUMP_PX = 2.5
# A thin crack ending on another is younger when narrower than this share of its width.
THINNER = 0.8


@dataclass(frozen=True, eq=False)
class CrackNetwork:
    """The traced cracks of a mosaic, one per edge of :attr:`Mosaic.edges`.

    Attributes
    ----------
    edges : (E, 2) int64
        Node pairs, as :attr:`Mosaic.edges` of the mosaic they were traced for.
    edge_cells : (E, 2) int64
        The cells on either side (-1 outside), as :attr:`Mosaic.edge_cells`.
    path_coords : (P, 2) float64
        All paths' points (x, y) in the mosaic's units, path after path.
    path_offsets : (E + 1,) int64
        Path e is ``path_coords[path_offsets[e]:path_offsets[e + 1]]``.
    width : (E,) float64
        Crack width along the edge, in the mosaic's units (NaN along the frame).
    ridge : (E,) float64
        Median ridge strength along the edge (crack contrast units; NaN if unknown).
    generation : (E,) int64
        1 for the first (oldest) generation; 0 for edges along the frame or ROI edge.
    """

    edges: np.ndarray
    edge_cells: np.ndarray
    path_coords: np.ndarray
    path_offsets: np.ndarray
    width: np.ndarray
    ridge: np.ndarray
    generation: np.ndarray

    def path(self, e: int) -> np.ndarray:
        """(k, 2) the traced path of edge `e`, from ``edges[e, 0]`` to ``edges[e, 1]``."""
        return self.path_coords[self.path_offsets[e]:self.path_offsets[e + 1]]

    @property
    def paths(self) -> list:
        """Every edge's path, as a list of (k, 2) arrays."""
        return np.split(self.path_coords, self.path_offsets[1:-1])

    @property
    def lengths(self) -> np.ndarray:
        """(E,) the length of every edge's traced path, in the mosaic's units."""
        coords = np.asarray(self.path_coords, np.float64).reshape(-1, 2)
        seg = np.hypot(*np.diff(coords, axis=0).T)
        owner = np.repeat(np.arange(len(self.edges)), np.diff(np.asarray(self.path_offsets)))
        same = owner[1:] == owner[:-1]  # the step from one path's last point to the next path's first is none
        return np.bincount(owner[1:][same], weights=seg[same], minlength=len(self.edges))

    @classmethod
    def of_chords(cls, mosaic) -> "CrackNetwork":
        """The network of a mosaic's chords: straight paths, no width or evidence, generation 1 (0 on the frame).

        Examples
        --------
        >>> from crackvision.synth import square_lattice
        >>> m = square_lattice(2, 2)
        >>> net = CrackNetwork.of_chords(m)
        >>> net.path(0).tolist() == m.nodes[m.edges[0]].tolist(), int(net.generation.max())
        (True, 1)
        """
        edges = np.asarray(mosaic.edges, np.int64)
        ecells = np.asarray(mosaic.edge_cells, np.int64)
        E = len(edges)
        return cls(edges, ecells, np.asarray(mosaic.nodes)[edges].reshape(-1, 2), np.arange(0, 2 * E + 1, 2),
                   np.full(E, np.nan), np.full(E, np.nan), np.where((ecells < 0).any(axis=1), 0, 1).astype(np.int64))

    def with_generation(self, generation) -> "CrackNetwork":
        """The same network with new generations."""
        return CrackNetwork(self.edges, self.edge_cells, self.path_coords, self.path_offsets, self.width,
                            self.ridge, np.asarray(generation, np.int64))

    def with_profile_widths(self, grey: np.ndarray, *, scale=1.0, crack_width: float = 1.0) -> "CrackNetwork":
        """The same network with each edge's width read from `grey`'s profile across its path.

        :func:`crack_profile_widths` along the traced paths, in the mosaic's units (NaN along
        the frame), in place of the ridge-scale widths of :func:`trace_network`; the pipeline
        reads them only for the networks it keeps. `scale` is the mosaic units per pixel of
        `grey`.
        """
        sxy = np.broadcast_to(np.asarray(scale, dtype=np.float64), (2,))
        width = crack_profile_widths(grey, self.path_coords / sxy, self.path_offsets, crack_width=float(crack_width))
        width[(self.edge_cells < 0).any(axis=1)] = np.nan
        width = width * float(np.sqrt(sxy[0] * sxy[1]))
        return CrackNetwork(self.edges, self.edge_cells, self.path_coords, self.path_offsets, width, self.ridge,
                            self.generation)


def _side_widths_and_ridge(pa, pb, *, ridge_scale, mask, strength) -> tuple[np.ndarray, np.ndarray]:
    """The crack width and ridge strength at each pixel side (pixels `pa`, `pb` of its two labels, flat indices).

    The width is twice the larger ridge scale of the two pixels (or the sum of their distances into the mask,
    or NaN); the strength the larger of the two (or NaN).
    """
    if ridge_scale is not None:
        rs = ridge_scale.ravel()
        p_width = 2.0 * np.maximum(rs[pa], rs[pb])
    elif mask is not None:
        dt = cv2.distanceTransform(np.asarray(mask, np.uint8), cv2.DIST_L2, 3).ravel()
        p_width = dt[pa] + dt[pb]
    else:
        p_width = np.full(len(pa), np.nan)
    p_ridge = (np.maximum(strength.ravel()[pa], strength.ravel()[pb]) if strength is not None
               else np.full(len(pa), np.nan))
    return p_width, p_ridge


def trace_network(mosaic, labels: np.ndarray, cell_labels: np.ndarray, *, mask: np.ndarray,
                  strength: np.ndarray | None = None, ridge_scale: np.ndarray | None = None,
                  scale=1.0, crack_width: float = 1.0, sides: tuple | None = None) -> CrackNetwork:
    """Trace every edge of a mosaic built from `labels` along its crack.

    Parameters
    ----------
    mosaic : Mosaic
        Built by :func:`~crackvision.image.graph.mosaic_from_labels` from `labels`.
    labels : (H, W) int
        The label image it was built from (:attr:`GraphInfo.labels`).
    cell_labels : (F,) int
        The label of each cell of `mosaic` (:attr:`GraphInfo.cell_labels`).
    mask : (H, W) bool or None
        The crack mask (for the widths when `ridge_scale` is not given; None: no widths).
    strength : (H, W) float, optional
        Ridge strength (for the evidence).
    ridge_scale : (H, W) float, optional
        The σ at which the ridge response peaked (:attr:`RidgeResponse.scale`): the
        widths are then 2 σ (a dark bar of width w responds most at σ = w/2), which
        does not depend on where a threshold cut the crack's sides.
        :meth:`CrackNetwork.with_profile_widths` measures them from the image's profile
        across each crack instead (:func:`crack_profile_widths`).
    scale : float or (sx, sy)
        Mosaic units per pixel of `labels`.
    crack_width : float
        w, pixels of `labels`: the paths are smoothed over w.
    sides : tuple, optional
        ``label_sides(labels)`` (:func:`~crackvision.image.junctions.label_sides`), when the
        caller has it (:attr:`GraphInfo.sides`).

    Returns
    -------
    CrackNetwork
        Generations all 1 (0 along the frame); see :func:`crack_generations`.

    Examples
    --------
    Two cells split by a crack that bows 4 px to the right of its chord:

    >>> from crackvision.image.graph import mosaic_from_labels
    >>> yy, xx = np.mgrid[:40, :40]
    >>> lab = np.where(xx < 20 + 4 * np.sin(np.pi * yy / 40), 1, 2).astype(np.int32)
    >>> m, gi = mosaic_from_labels(lab, crack_width=2.0, refine=False)
    >>> net = trace_network(m, gi.labels, gi.cell_labels, mask=np.zeros(lab.shape, bool), crack_width=2.0)
    >>> inner = int(np.flatnonzero((net.edge_cells >= 0).all(axis=1))[0])
    >>> p = net.path(inner); round(float(p[:, 0].max()), 1)   # the chord is x = 20
    24.0
    """
    from .junctions import label_sides

    labels = np.asarray(labels)
    sxy = np.broadcast_to(np.asarray(scale, dtype=np.float64), (2,))
    edges = np.asarray(mosaic.edges, np.int64)
    ecells = np.asarray(mosaic.edge_cells, np.int64)
    E = len(edges)
    nodes_px = np.asarray(mosaic.nodes) / sxy
    cell_labels = np.asarray(cell_labels, np.int64)
    # the label pair of each edge (0 for a side outside the mosaic)
    elab = np.where(ecells >= 0, cell_labels[np.maximum(ecells, 0)], 0)
    e_lo, e_hi = np.minimum(elab[:, 0], elab[:, 1]), np.maximum(elab[:, 0], elab[:, 1])
    nl = int(max(labels.max(), cell_labels.max() if len(cell_labels) else 0)) + 1
    e_key = e_lo * nl + e_hi
    xy, pa, pb, lo, hi = label_sides(labels) if sides is None else sides
    p_key = lo * nl + hi
    p_width, p_ridge = _side_widths_and_ridge(pa, pb, ridge_scale=ridge_scale, mask=mask, strength=strength)
    owner = _point_owners(xy, p_key, e_key, nodes_px, edges)
    sel = np.flatnonzero(owner >= 0)
    own = owner[sel]
    a, b = nodes_px[edges[own, 0]], nodes_px[edges[own, 1]]
    d = b - a
    dd = np.maximum((d * d).sum(axis=1), 1e-12)
    t = ((xy[sel] - a) * d).sum(axis=1) / dd
    inside = (t > 0.0) & (t < 1.0)
    sel, own, t = sel[inside], own[inside], t[inside]
    order = _group_order(t, own, E)
    sel, own = sel[order], own[order]
    counts = np.bincount(own, minlength=E)
    starts = np.concatenate([[0], np.cumsum(counts)])
    # a crack that bends back along its chord is misordered by the projection: consecutive
    # points (pixel-side mid-points, under 1 px apart along the crack) then jump; such edges
    # are ordered by walking from the point nearest the first node to its nearest unvisited one
    step = np.hypot(*np.diff(xy[sel], axis=0).T) if len(sel) > 1 else np.zeros(0)
    jump = np.zeros(E, bool)
    if len(step):
        same = own[1:] == own[:-1]
        jump[own[1:][same & (step > JUMP_PX)]] = True
    for e in np.flatnonzero(jump):
        seg = sel[starts[e]:starts[e + 1]]
        sel[starts[e]:starts[e + 1]] = seg[_walk(xy[seg], nodes_px[edges[e, 0]])]
    k_smooth = max(1, int(round(float(crack_width))))
    clear_of = 0.75 * float(crack_width) + 1.0
    pts = xy[sel]
    width = _group_median(p_width[sel], own, E)
    # the evidence away from the junctions at its ends (blob-like, so weak on any crack)
    clear = ((np.hypot(*(pts - nodes_px[edges[own, 0]]).T) >= clear_of)
             & (np.hypot(*(pts - nodes_px[edges[own, 1]]).T) >= clear_of))
    ridge = _group_median(p_ridge[sel][clear], own[clear], E)
    if k_smooth > 1 and len(pts):
        pts = _running_mean(pts, own, starts, counts, k_smooth)
    # each path: its first node, the points, its last node
    total = len(pts) + 2 * E
    path_start = starts[:-1] + 2 * np.arange(E)
    coords = np.empty((total, 2))
    coords[path_start] = nodes_px[edges[:, 0]]
    coords[path_start + counts + 1] = nodes_px[edges[:, 1]]
    inner_pos = np.repeat(path_start + 1, counts) + (np.arange(len(own)) - starts[own])
    coords[inner_pos] = pts
    coords, offsets = _simplify_paths(coords, np.repeat(np.arange(E), counts + 2), E, 0.25)
    coords = coords * sxy
    frame = (ecells < 0).any(axis=1)
    width[frame] = np.nan
    width = width * float(np.sqrt(sxy[0] * sxy[1]))
    generation = np.where(frame, 0, 1).astype(np.int64)
    return CrackNetwork(edges, ecells, coords, offsets, width, ridge, generation)


def crack_profile_widths(grey: np.ndarray, coords: np.ndarray, offsets: np.ndarray, *,
                         crack_width: float) -> np.ndarray:
    """(E,) the width of each traced crack, from the image's intensity profile across it.

    Every path is sampled each pixel along its length; at each sample the image is
    read across the path over ±4 w (w = `crack_width`). The crack there is the dip
    around the darkest point within w of the path, and its width is the dip's full
    width at half depth: the run of the profile darker than halfway between that
    darkest point and the ground, the ground being the lower of the profile's
    90th percentiles on the two sides. An edge's width is the
    median over its samples farther than w from its ends (a junction's other cracks
    lie across the profile there). This does not depend on where a threshold cut the
    crack's sides, and it reads cracks up to 8 w wide.

    Parameters
    ----------
    grey : (H, W) float
        The image with the cracks dark.
    coords : (P, 2) float
        The paths' points (x, y), pixels of `grey`.
    offsets : (E + 1,) int
        Path e is ``coords[offsets[e]:offsets[e + 1]]``.
    crack_width : float
        w, pixels: the scene's typical crack width.

    Returns
    -------
    (E,) float64
        Pixels; NaN for a path no longer than 2 w.

    Examples
    --------
    A dark bar 6 px wide, blurred, on light ground; the path runs along its middle:

    >>> g = np.full((60, 80), 0.8, np.float32); g[:, 37:43] = 0.1
    >>> g = cv2.GaussianBlur(g, (0, 0), 1.0)
    >>> path = np.array([[40.0, 5.0], [40.0, 55.0]])
    >>> crack_profile_widths(g, path, np.array([0, 2]), crack_width=3.0).round(1).tolist()
    [6.0]
    """
    g = np.ascontiguousarray(grey, dtype=np.float32)
    w = max(float(crack_width), 1.0)
    E = len(offsets) - 1
    step = max(0.5, w / 8.0)
    t = np.arange(-4.0 * w, 4.0 * w + 0.5 * step, step)
    K = len(t)
    mid = K // 2
    centre = np.abs(t) <= w
    pts, normals, owner = _profile_samples(np.asarray(coords, np.float64), np.asarray(offsets, np.int64), w)
    out = np.full(E, np.nan)
    if not len(pts):
        return out
    widths = np.empty(len(pts))
    idx = np.arange(K)[None, :]
    buf = np.empty((min(len(pts), 16384), K))
    for c0 in range(0, len(pts), 16384):
        q, n = pts[c0:c0 + 16384], normals[c0:c0 + 16384]
        b = buf[:len(q)]
        mx = np.add(np.multiply(n[:, 0, None], t, out=b), q[:, 0, None], out=b).astype(np.float32)
        my = np.add(np.multiply(n[:, 1, None], t, out=b), q[:, 1, None], out=b).astype(np.float32)
        v = cv2.remap(g, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        rows = np.arange(len(v))
        i0 = np.argmin(np.where(centre[None, :], v, np.inf), axis=1)
        low = v[rows, i0]
        ground = np.minimum(_upper_decile(v[:, :mid]), _upper_decile(v[:, mid + 1:]))
        half = 0.5 * (low + ground)
        above = ~(v < half[:, None])
        # the last sample at or above half before i0 (-1: none), the first after it (K: none)
        before = above & (idx < i0[:, None])
        after = above & (idx > i0[:, None])
        left = np.where(before.any(axis=1), K - 1 - np.argmax(before[:, ::-1], axis=1), -1)
        right = np.where(after.any(axis=1), np.argmax(after, axis=1), K)
        # the half-depth crossings, interpolated between samples (at the reach's end when none)
        lc, rc = np.clip(left, 0, K - 2), np.clip(right, 1, K - 1)
        fl = (v[rows, lc] - half) / np.maximum(v[rows, lc] - v[rows, lc + 1], 1e-12)
        fr = (v[rows, rc] - half) / np.maximum(v[rows, rc] - v[rows, rc - 1], 1e-12)
        x_left = np.where(left < 0, 0.0, lc + np.clip(fl, 0.0, 1.0))
        x_right = np.where(right >= K, K - 1.0, rc - np.clip(fr, 0.0, 1.0))
        widths[c0:c0 + len(q)] = (x_right - x_left) * step
    return _group_median(widths, owner, E)


def _upper_decile(v: np.ndarray) -> np.ndarray:
    """(S,) each row's 90th percentile, exactly ``np.percentile(v, 90, axis=1)`` (linear interpolation).

    One sort of the contiguous rows instead of numpy's partition along a moved axis: the two
    order statistics are the same values, and NumPy's vectorised sort of rows of a few dozen
    values is four times faster than their partition.
    """
    n = v.shape[1]
    vi = (n - 1) * np.true_divide(90, 100)
    p = int(np.floor(vi))
    if vi >= n - 1:
        return v.max(axis=1)
    part = np.sort(v, axis=1)
    prev, nxt = part[:, p], part[:, p + 1]
    gamma = float(vi - p)
    diff = nxt - prev
    return nxt - diff * (1 - gamma) if gamma >= 0.5 else prev + diff * gamma


def _path_lengths(seg_len: np.ndarray, seg_start: np.ndarray, n_seg: np.ndarray, n_points: int) -> np.ndarray:
    """(P,) each point's length along its path from the path's first point.

    Summed segment after segment within each path (all paths at once, one step per
    segment index), so each path's values are exactly its own ``np.cumsum``.
    """
    cum = np.zeros(n_points)
    order = np.argsort(-n_seg, kind="stable")
    longest_first = n_seg[order]
    first = seg_start[order]
    for j in range(int(longest_first[0]) if len(order) else 0):
        a = first[:int(np.searchsorted(-longest_first, -j, side="left"))] + j   # the paths with more than j segments
        cum[a + 1] = cum[a] + seg_len[a]
    return cum


def _profile_samples(coords: np.ndarray, offsets: np.ndarray, w: float):
    """The points every pixel along each path longer than 2 w, from w to its length - w, their unit normals
    and their paths: (S, 2), (S, 2), (S,).

    The same values as ``np.arange(w, L - w, 1.0)`` along each path of length L, placed by
    ``np.interp`` on the path's cumulative length, for all paths at once.
    """
    coords, offsets = coords[offsets[0]:offsets[-1]], offsets - offsets[0]
    E = len(offsets) - 1
    starts = offsets[:-1]
    n_seg = np.maximum(np.diff(offsets) - 1, 0)
    seg = np.diff(coords, axis=0) if len(coords) > 1 else np.zeros((0, 2))
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = _path_lengths(seg_len, starts, n_seg, len(coords))
    total = np.where(n_seg > 0, cum[np.maximum(offsets[1:] - 1, 0)], 0.0)
    # np.arange(w, total - w, 1.0): ceil((total - w - w) / 1) samples at w + i ((w + 1) - w)
    n_s = np.where(total > 2.0 * w, np.ceil((total - w) - w), 0).astype(np.int64)
    S = int(n_s.sum())
    zero = np.zeros((0, 2))
    if S == 0:
        return zero, zero, np.zeros(0, np.int64)
    owner = np.repeat(np.arange(E), n_s)
    i = np.arange(S) - np.repeat(np.cumsum(n_s) - n_s, n_s)
    s = w + i * ((w + 1.0) - w)
    # j: the last point of the path at or before s (np.searchsorted(cum, s, "right") - 1), by one sort of
    # the paths' points and samples, points first where equal
    path_of_point = np.repeat(np.arange(E), np.diff(offsets))
    keys_path = np.concatenate([path_of_point, owner])
    keys_val = np.concatenate([cum, s])
    is_sample = np.concatenate([np.zeros(len(cum), np.int8), np.ones(S, np.int8)])
    o = np.lexsort((is_sample, keys_val, keys_path))
    points_before = np.cumsum(is_sample[o] == 0)
    pos = np.empty(len(o), np.int64)
    pos[o] = np.arange(len(o))
    j = points_before[pos[len(cum):]] - 1 - starts[owner]
    last = n_seg[owner]
    g = starts[owner] + np.minimum(j, last)   # the point index in coords
    x0 = cum[g]
    at_point = (j >= last) | (x0 == s)
    gn = np.where(at_point, g, g + 1)
    xs = np.empty((S, 2))
    for c in range(2):
        y0, y1 = coords[g, c], coords[gn, c]
        slope = (y1 - y0) / np.where(at_point, 1.0, cum[gn] - x0)
        xs[:, c] = np.where(at_point, y0, slope * (s - x0) + y0)
    k = starts[owner] + np.clip(j, 0, np.maximum(last - 1, 0))
    tang = seg[k] / np.maximum(seg_len[k], 1e-12)[:, None]
    return xs, np.column_stack([-tang[:, 1], tang[:, 0]]), owner


def _point_owners(xy, p_key, e_key, nodes_px, edges) -> np.ndarray:
    """(P,) the edge each centre-line point belongs to: the nearest chord among the edges of its label pair; -1 if none."""
    from ..hausdorff import point_segment_distance

    # points of each label pair, and the edges of each pair (usually one)
    o_e = np.argsort(e_key, kind="stable")
    sorted_keys = e_key[o_e]
    first = np.searchsorted(sorted_keys, p_key, side="left")
    last = np.searchsorted(sorted_keys, p_key, side="right")
    has = last > first
    owner = np.full(len(p_key), -1, np.int64)
    single = has & (last - first == 1)
    owner[single] = o_e[first[single]]
    for k in np.flatnonzero(has & (last - first > 1)).tolist():
        cand = o_e[first[k]:last[k]]
        ab = np.hstack([nodes_px[edges[cand, 0]], nodes_px[edges[cand, 1]]])
        owner[k] = cand[int(np.argmin(point_segment_distance(np.broadcast_to(xy[k], (len(cand), 2)), ab)))]
    return owner


def _running_mean(pts, own, starts, counts, k: int) -> np.ndarray:
    """Running mean over `k` points within each edge, its ends repeated; only on edges of more than `k` points."""
    j_local = np.arange(len(own)) - starts[own]
    c_own = counts[own]
    acc = np.zeros_like(pts)
    for o in range(-(k // 2), k - k // 2):
        acc += pts[starts[own] + np.clip(j_local + o, 0, c_own - 1)]
    return np.where((c_own > k)[:, None], acc / k, pts)


def _walk(pts: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Order of `pts` by a nearest-neighbour walk from the point nearest `start`."""
    n = len(pts)
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1]) if n <= 3000 else None
    if d is None:
        return np.lexsort((pts[:, 1], pts[:, 0]))
    seen = np.zeros(n, bool)
    k = int(np.argmin(np.hypot(*(pts - start).T)))
    out = np.empty(n, np.int64)
    for i in range(n):
        out[i] = k
        seen[k] = True
        if i + 1 < n:
            row = np.where(seen, np.inf, d[k])
            k = int(np.argmin(row))
    return out


def _group_order(values: np.ndarray, group: np.ndarray, n: int, *, stable: bool = True) -> np.ndarray:
    """The order of `values` by `group` (integers in [0, n)), then by value: ``np.lexsort((values, group))``.

    Two sorts, the groups' a radix sort of 16-bit integers when n <= 65536 (NumPy's stable sort
    of such keys), four times faster than lexsort on a million points; `stable` False sorts
    the values unstably (equal values of a group may then come in another order).

    Examples
    --------
    >>> _group_order(np.array([3.0, 1.0, 2.0, 1.0]), np.array([1, 0, 1, 0]), 2).tolist()
    [1, 3, 2, 0]
    """
    o = np.argsort(values, kind="stable" if stable else None)
    g = group[o]
    return o[np.argsort(g.astype(np.uint16) if n <= 65536 else g, kind="stable")]


def _group_median(values: np.ndarray, group: np.ndarray, n: int) -> np.ndarray:
    """(n,) median of `values` per group (NaN for an empty group)."""
    out = np.full(n, np.nan)
    ok = np.isfinite(values)
    values, group = values[ok], group[ok]
    if len(values) == 0:
        return out
    # the order of equal values does not change a median: any sort of the values will do
    o = _group_order(values, group, n, stable=False)
    v, g = values[o], group[o]
    cnt = np.bincount(g, minlength=n)
    st = np.concatenate([[0], np.cumsum(cnt)])[:-1]
    has = cnt > 0
    lo = st[has] + (cnt[has] - 1) // 2
    hi = st[has] + cnt[has] // 2
    out[has] = 0.5 * (v[lo] + v[hi])
    return out


def _group_weighted_median(values: np.ndarray, weights: np.ndarray, group: np.ndarray, n: int) -> np.ndarray:
    """(n,) weighted median per group (NaN for an empty group).

    The smallest value at which the group's cumulative weight, in increasing order of
    value, reaches half its total.

    Examples
    --------
    >>> _group_weighted_median(np.array([1.0, 2.0, 9.0, 5.0]), np.array([1.0, 1.0, 3.0, 1.0]),
    ...                        np.array([0, 0, 0, 2]), 3).tolist()
    [9.0, nan, 5.0]
    """
    out = np.full(n, np.nan)
    if len(values) == 0:
        return out
    o = np.lexsort((values, group))
    v, g = values[o], group[o]
    c = np.cumsum(weights[o])
    cnt = np.bincount(g, minlength=n)
    end = np.cumsum(cnt)
    start = end - cnt
    has = np.flatnonzero(cnt > 0)
    base = np.where(start[has] > 0, c[np.maximum(start[has] - 1, 0)], 0.0)
    half = base + 0.5 * (c[end[has] - 1] - base)
    idx = np.clip(np.searchsorted(c, half, side="left"), start[has], end[has] - 1)
    out[has] = v[idx]
    return out


def _simplify_paths(coords: np.ndarray, index: np.ndarray, n: int, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Douglas-Peucker (shapely, all paths at once), ends kept: coordinates and offsets."""
    import shapely

    lines = shapely.linestrings(coords, indices=index)
    simple = shapely.simplify(lines, tol, preserve_topology=False)
    out, idx = shapely.get_coordinates(simple, return_index=True)
    cnt = np.bincount(idx, minlength=n)
    if (cnt < 2).any():   # a closed or degenerate path simplified away: keep it as it was
        return coords, np.concatenate([[0], np.cumsum(np.bincount(index, minlength=n))]).astype(np.int64)
    return out, np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)


def width_classes(width: np.ndarray, length: np.ndarray) -> float | None:
    """The width separating thin from wide cracks, or None when the widths do not split.

    Otsu's threshold on the length-weighted log widths proposes two classes; they are two
    when the length-weighted density of the log widths has a valley between the classes'
    mean log widths, read with a Gaussian kernel of Silverman's bandwidth for the
    classes' pooled within-class spread, ``0.9 sigma_W n_eff ** -0.2`` (``n_eff`` the
    number of chains the length weights amount to, ``(sum L) ** 2 / sum L ** 2``). A
    skewed single class (most length at a few widths, a tail of wider ones) has no such
    valley: its density falls from its mode all the way. The split is at the bottom of
    the valley, and holds when the two classes' length-weighted median widths differ by
    at least 1.5 times and each holds at least 10 % of the length.

    Examples
    --------
    >>> w = np.r_[np.full(50, 8.0), np.full(50, 3.0)]; L = np.ones(100)
    >>> 3.0 < width_classes(w, L) < 8.0, width_classes(np.full(100, 5.0), L)
    (True, None)
    >>> from scipy.stats import gamma   # one class, a tail of wide ones: no valley
    >>> skewed = np.exp(gamma(2.0, scale=0.3).ppf((np.arange(400) + 0.5) / 400))
    >>> width_classes(skewed, np.ones(400)) is None
    True
    """
    ok = np.isfinite(width) & (width > 0) & (length > 0)
    if ok.sum() < 10:
        return None
    lw, L = np.log(width[ok]), length[ok]
    o = np.argsort(lw)
    lw, L = lw[o], L[o]
    c = np.cumsum(L)
    total = c[-1]
    m = np.cumsum(L * lw)
    w0 = c[:-1] / total
    mu0 = m[:-1] / c[:-1]
    mu1 = (m[-1] - m[:-1]) / (total - c[:-1])
    between = w0 * (1 - w0) * (mu1 - mu0) ** 2
    between[np.diff(lw) <= 0] = -1.0   # split only between distinct values
    k = int(np.argmax(between))
    if between[k] <= 0:
        return None
    split = _density_valley(lw, L, mu0[k], mu1[k], between[k])
    if split is None:
        return None
    thin = lw < split
    share = L[thin].sum() / total
    if not (CLASS_SHARE <= share <= 1 - CLASS_SHARE):
        return None
    one = np.zeros(len(lw), np.int64)
    median_thin = _group_weighted_median(lw[thin], L[thin], one[thin], 1)[0]
    median_wide = _group_weighted_median(lw[~thin], L[~thin], one[~thin], 1)[0]
    if np.exp(median_wide) < WIDTH_RATIO * np.exp(median_thin):
        return None
    return float(np.exp(split))


def _density_valley(lw: np.ndarray, L: np.ndarray, lo: float, hi: float, between: float) -> float | None:
    """The log width of the deepest point of the length-weighted density of `lw` between `lo` and `hi`
    (the two classes' mean log widths), when it is a valley (the density higher on both sides), else None.

    The kernel is Gaussian, of Silverman's bandwidth for the within-class spread (the total
    variance less `between`, Otsu's between-class variance); on a flat bottom, its middle.
    """
    wts = L / L.sum()
    mean = float(wts @ lw)
    within = max(float(wts @ (lw - mean) ** 2) - between, 0.0)
    n_eff = 1.0 / float(wts @ wts)
    h = max(0.9 * np.sqrt(within) * n_eff ** -0.2, 1e-9)
    grid = np.linspace(lo, hi, 256)
    f = np.exp(-0.5 * ((grid[:, None] - lw[None, :]) / h) ** 2) @ wts
    i = int(np.argmin(f))
    if not (f[:i + 1].max() > f[i] < f[i:].max()):
        return None
    j = i   # argmin gives the bottom's first point
    while j + 1 < len(f) and f[j + 1] <= f[i]:
        j += 1
    return float(0.5 * (grid[i] + grid[j]))


def _through_pairs(mosaic, inner: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of edges that continue each other straight through a node, and the stems of T's.

    Returns (pairs (K, 2) of edge ids, t_stems (S, 2) of [stem edge, through edge]).
    At each node, edges are paired greedily, most opposite first, while they turn by
    less than THROUGH_TURN; at a node with one pair and one edge left over, that edge
    is the stem of a T and ends on the pair.
    """
    edges = np.asarray(mosaic.edges)
    nodes = np.asarray(mosaic.nodes)
    ends = np.concatenate([edges[:, 0], edges[:, 1]])
    eid = np.concatenate([np.arange(len(edges)), np.arange(len(edges))])
    other = np.concatenate([edges[:, 1], edges[:, 0]])
    keep = inner[eid]
    ends, eid, other = ends[keep], eid[keep], other[keep]
    vec = nodes[other] - nodes[ends]
    ang = np.arctan2(vec[:, 1], vec[:, 0])
    order = np.argsort(ends, kind="stable")
    ends, eid, ang = ends[order], eid[order], ang[order]
    bounds = np.flatnonzero(np.r_[True, ends[1:] != ends[:-1], True])
    s0, k = bounds[:-1], np.diff(bounds)
    cos_lim = np.cos(np.deg2rad(180.0 - THROUGH_TURN))
    # nodes of two and three edges (nearly all) at once; the greedy pairing at larger nodes
    pairs, stems = _pairs_of_two_and_three(eid, ang, s0[k == 2], s0[k == 3], cos_lim)
    big_pairs = []
    for a0, a1 in zip(s0[k > 3].tolist(), bounds[1:][k > 3].tolist()):
        found = _greedy_pairs(ang[a0:a1], cos_lim)
        big_pairs.append([(eid[a0 + i], eid[a0 + j]) for i, j in found])
    big = s0[k > 3]
    # in the order of the nodes, as one pass over them gives
    p_node = np.concatenate([pairs[0], np.repeat(big, [len(p) for p in big_pairs])]).astype(np.int64)
    p_all = np.concatenate([pairs[1], np.asarray([q for p in big_pairs for q in p], np.int64).reshape(-1, 2)])
    p_all = p_all[np.argsort(p_node, kind="stable")]
    stems_sorted = stems[1][np.argsort(stems[0], kind="stable")]
    return p_all.reshape(-1, 2), stems_sorted.reshape(-1, 2)


def _pairs_of_two_and_three(eid, ang, two, three, cos_lim):
    """The through pairs at nodes of two edges (first at `two`) and of three (first at `three`), and the T stems.

    Two edges pair when they turn by less than THROUGH_TURN; of three, the most opposite two
    (the first of (0, 1), (0, 2), (1, 2) on a tie), and the third is then the stem of a T.
    Returns ((node, (K, 2) pairs), (node, (S, 2) [stem, through edge])).
    """
    ok2 = np.cos(ang[two] - ang[two + 1]) <= cos_lim
    c = np.stack([np.cos(ang[three] - ang[three + 1]), np.cos(ang[three] - ang[three + 2]),
                  np.cos(ang[three + 1] - ang[three + 2])], axis=1).reshape(-1, 3)
    best = np.argmin(c, axis=1)
    ok3 = c[np.arange(len(three)), best] <= cos_lim
    i, j, r = (np.array(x)[best] for x in ((0, 0, 1), (1, 2, 2), (2, 1, 0)))
    p2 = np.column_stack([eid[two], eid[two + 1]])[ok2]
    p3 = np.column_stack([eid[three + i], eid[three + j]])[ok3]
    st = np.column_stack([eid[three + r], eid[three + i]])[ok3]
    node = np.concatenate([two[ok2], three[ok3]])
    return (node, np.vstack([p2, p3]).reshape(-1, 2)), (three[ok3], st.reshape(-1, 2))


def _greedy_pairs(a: np.ndarray, cos_lim: float) -> list:
    """Index pairs of the directions `a` (radians) at one node, most opposite first, while they turn by
    less than THROUGH_TURN."""
    k = len(a)
    cosm = np.cos(a[:, None] - a[None, :])
    np.fill_diagonal(cosm, 2.0)
    used = np.zeros(k, bool)
    found = []
    while True:
        cm = np.where(used[:, None] | used[None, :], 2.0, cosm)
        i, j = np.unravel_index(int(np.argmin(cm)), cm.shape)
        if cm[i, j] > cos_lim:
            break
        used[i] = used[j] = True
        found.append((int(i), int(j)))
    return found


def crack_generations(mosaic, network: CrackNetwork) -> tuple[CrackNetwork, dict]:
    """Order the cracks into generations (1 oldest) from their widths and T-junctions.

    Cracks are chains of edges continuing each other through junctions (turn < 40°).
    A crack's width is the length-weighted median of its edges'. When the widths
    split into two classes (:func:`width_classes`), the primary network is peeled
    out of the whole one: the cracks of the thin class are removed one at a time,
    the thinnest first, each with the dead ends its removal leaves (a crack that
    ended on it and now ends nowhere), so that what stays is always a closed network
    whose cells merge. A removal that would leave a crack of the wide class dead-ended
    is not made: a wide crack ending in a T on a thin one is younger than it (the
    through-going crack at a T was there first), so the thin one is primary too.
    The cracks that stay are generation 1. Among the removed ones, a crack ending in
    a T on a removed crack of which it is less than 0.8 times as wide is one
    generation younger than it (2 for one ending on the primary network). A network
    whose widths do not split is one generation.

    Returns
    -------
    network : CrackNetwork
        With :attr:`~CrackNetwork.generation` set (0 along the frame).
    report : dict
        ``levels`` (number of generations), ``split_width`` (mosaic units, or None),
        ``cracks`` (number of chains), ``t_junctions``, ``kept_thin`` (cracks of the
        thin class kept in the primary network because a wide one ends on them).

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> m = hexagon_lattice(domain=(0, 0, 100, 90), side=10.0)
    >>> crack_generations(m, CrackNetwork.of_chords(m))[1]["levels"]   # no widths: one generation
    1
    """
    edge_cells = np.asarray(network.edge_cells)
    inner = (edge_cells >= 0).all(axis=1)
    E = len(inner)
    length = np.asarray(mosaic.edge_lengths, np.float64)
    pairs, stems = _through_pairs(mosaic, inner)
    g = sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(E, E))
    n_chain, chain = csgraph.connected_components(g, directed=False)
    width = np.asarray(network.width, np.float64)
    # chain width: length-weighted median of its edges' widths
    ok = inner & np.isfinite(width)
    cw = _group_weighted_median(width[ok], length[ok], chain[ok], n_chain)
    chain_len = np.bincount(chain[inner], weights=length[inner], minlength=n_chain)
    split = width_classes(cw, chain_len)
    level = np.ones(n_chain, np.int64)
    kept = inner.copy()
    kept_thin = 0
    if split is not None:
        thin = np.isfinite(cw) & (cw < split)
        kept, kept_thin = _peel(edge_cells, inner, chain, cw, thin, np.isfinite(cw) & ~thin)
        removed = np.zeros(n_chain, bool)
        removed[chain[inner & ~kept]] = True
        level[removed] = 2
        if len(stems):
            # among the removed cracks, one ending in a T on a removed crack it is less than
            # 0.8 times as wide as is a generation younger; widths fall strictly along each
            # step, so the levels settle
            s_chain, t_chain = chain[stems[:, 0]], chain[stems[:, 1]]
            ts = (s_chain != t_chain) & removed[s_chain] & removed[t_chain] & np.isfinite(cw[t_chain])
            s_chain, t_chain = s_chain[ts], t_chain[ts]
            step = (cw[s_chain] < THINNER * cw[t_chain]).astype(np.int64)
            for _ in range(8):
                new = level.copy()
                np.maximum.at(new, s_chain, level[t_chain] + step)
                if (new == level).all():
                    break
                level = new
    gen = np.where(inner, np.where(kept, 1, np.maximum(level[chain], 2)), 0).astype(np.int64)
    report = {"levels": int(gen.max()) if gen.any() else 1, "split_width": split, "cracks": int(n_chain),
              "t_junctions": int(len(stems)), "kept_thin": int(kept_thin)}
    return network.with_generation(gen), report


def _peel(edge_cells: np.ndarray, kept: np.ndarray, chain: np.ndarray, cw: np.ndarray, thin: np.ndarray,
          wide: np.ndarray) -> tuple[np.ndarray, int]:
    """(E,) the edges of `kept` that stay after removing the thin chains, thinnest first.

    Removing a chain merges the cells on either side of its edges; every edge whose
    two sides are then one cell goes with it (the dead ends and bridges it leaves).
    The removal is undone when that takes an edge of a wide chain. `kept` holds inner
    edges only. Returns the kept mask and the number of thin chains kept.
    """
    kept = np.asarray(kept, bool).copy()
    ec = np.asarray(edge_cells, np.int64)
    F = int(ec.max()) + 1 if len(ec) else 0
    comp = np.arange(max(F, 1))
    # the merged cells of what was removed before
    for e in np.flatnonzero(~kept & (ec >= 0).all(axis=1)).tolist():
        a, b = comp[ec[e, 0]], comp[ec[e, 1]]
        if a != b:
            comp[comp == b] = a
    chain_edges = [[] for _ in range(len(cw))]
    for e in np.flatnonzero(kept).tolist():
        chain_edges[chain[e]].append(e)
    wide_edge = wide[chain] & kept
    n_kept_thin = 0
    for c in sorted(np.flatnonzero(thin).tolist(), key=lambda k: (cw[k], k)):
        gone = [e for e in chain_edges[c] if kept[e]]
        if not gone:
            continue
        trial = comp.copy()
        for e in gone:
            a, b = trial[ec[e, 0]], trial[ec[e, 1]]
            if a != b:
                trial[trial == b] = a
        left = np.flatnonzero(kept)
        lost = left[trial[ec[left, 0]] == trial[ec[left, 1]]]
        if wide_edge[lost].any():   # a wide crack would go with it: it ends on this one, which stays
            n_kept_thin += 1
            continue
        comp = trial
        kept[lost] = False
    return kept, n_kept_thin


def crack_interior_cells(mosaic, network: CrackNetwork, labels: np.ndarray, cell_labels: np.ndarray, *,
                         scale=1.0) -> np.ndarray:
    """(F,) bool: the cells that are the inside of a wide crack, narrower than the crack around them.

    A wide crack whose floor holds light ground (a crumb of mud, a light streak) is
    traced along both walls, with a sliver cell between. The crack around a cell is
    read edge by edge: an edge's crack width is the widest of its own
    (:attr:`CrackNetwork.width`) and those of the edges it continues straight through
    a junction at either end (turn < 40°; where the walls of a split crack meet, the
    crack goes on whole). A cell is the inside of a crack when its width, 2 × area /
    perimeter (a strip's width) of its pixels of `labels` with its traced paths, is
    below the length-weighted median crack width of its edges: a real cell is wider
    than the cracks that bound it. So is a cell whose traced polygon's (along its
    paths) 2 × area / perimeter is below half that width: a real cell's polygon, along
    the cracks' centre lines, holds half a crack width all round; a sliver where wide
    cracks meet holds their nearest pixels, but its polygon is thin.

    Parameters
    ----------
    mosaic : Mosaic
        Built from `labels`.
    network : CrackNetwork
        Its traced cracks, with widths (:meth:`CrackNetwork.with_profile_widths`).
    labels : (H, W) int
        The label image (:attr:`GraphInfo.labels`); `cell_labels` the label of each cell.
    scale : float or (sx, sy)
        Mosaic units per pixel of `labels`.

    Returns
    -------
    (F,) bool
        Never true for a cell along the frame or the ROI edge (the frame cuts cells thin).

    Examples
    --------
    A strip 6 px wide (label 3) between the cells on either side of a crack: inside the
    crack when the crack is 10 px wide, a cell when it is 3 px wide.

    >>> import dataclasses
    >>> from crackvision.image.graph import mosaic_from_labels
    >>> yy, xx = np.mgrid[:60, :90]
    >>> lab = np.where(xx < 43, np.where(yy < 30, 1, 4), 2).astype(np.int32); lab[10:50, 40:46] = 3
    >>> m, gi = mosaic_from_labels(lab, crack_width=2.0, refine=False)
    >>> net = trace_network(m, gi.labels, gi.cell_labels, mask=np.zeros(lab.shape, bool), crack_width=2.0)
    >>> [gi.cell_labels[crack_interior_cells(m, dataclasses.replace(net, width=np.full(len(m.edges), w)),
    ...                                      gi.labels, gi.cell_labels)].tolist() for w in (10.0, 3.0)]
    [[3], []]
    """
    ec = np.asarray(network.edge_cells, np.int64)
    inner = (ec >= 0).all(axis=1)
    F = int(mosaic.n_cells)
    width = np.where(inner, np.asarray(network.width, np.float64), np.nan)
    pairs, _ = _through_pairs(mosaic, inner)
    crack = width.copy()
    if len(pairs):
        np.fmax.at(crack, pairs[:, 0], width[pairs[:, 1]])
        np.fmax.at(crack, pairs[:, 1], width[pairs[:, 0]])
    ok = inner & np.isfinite(crack)
    length = np.asarray(mosaic.edge_lengths, np.float64)[ok]
    cell_crack = _group_weighted_median(np.r_[crack[ok], crack[ok]], np.r_[length, length],
                                        np.r_[ec[ok, 0], ec[ok, 1]], F)
    sxy = np.broadcast_to(np.asarray(scale, dtype=np.float64), (2,))
    lab = np.asarray(labels)
    area = np.bincount(lab.ravel(), minlength=int(lab.max()) + 1)[np.asarray(cell_labels)] * float(sxy[0] * sxy[1])
    path_len = network.lengths
    both = ec >= 0
    perim = np.bincount(ec[both], weights=np.broadcast_to(path_len[:, None], ec.shape)[both], minlength=F)
    thickness = 2.0 * area / np.maximum(perim, 1e-12)
    # a sliver where wide cracks meet holds their nearest pixels, but its traced polygon is thinner than half
    # their width: a real cell's polygon, along the cracks' centre lines, holds half a crack width all round
    # (the chord polygon, smaller, picks the candidates: a cell with few corners and curved sides has a small one)
    chord = 2.0 * np.asarray(mosaic.cell_areas, np.float64) / np.maximum(np.asarray(mosaic.cell_perimeters), 1e-12)
    maybe = np.flatnonzero(np.isfinite(cell_crack) & (2.0 * chord < cell_crack) & (thickness >= cell_crack))
    if len(maybe):
        t_area, t_perim = traced_cells(mosaic, network, maybe)
        traced = 2.0 * t_area[maybe] / np.maximum(t_perim[maybe], 1e-12)
        thickness[maybe] = np.minimum(thickness[maybe], 2.0 * traced)
    frame = np.zeros(F, bool)
    frame[ec[~inner].ravel()[ec[~inner].ravel() >= 0]] = True
    return ~frame & np.isfinite(cell_crack) & (thickness < cell_crack)


def share_out_cells(labels: np.ndarray, cell_labels: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The label image with the chosen cells' pixels given to the nearest other cell (0 outside stays 0).

    The pixels of a cell inside a crack go to the cells on either side, so their
    boundary runs along the middle of the crack.

    Examples
    --------
    >>> lab = np.array([[1, 1, 3, 3, 2, 2]] * 2)
    >>> share_out_cells(lab, np.array([1, 2, 3]), np.array([False, False, True])).tolist()
    [[1, 1, 1, 2, 2, 2], [1, 1, 1, 2, 2, 2]]
    """
    lab = np.asarray(labels)
    gone = np.isin(lab, np.asarray(cell_labels)[np.asarray(cells, bool)])
    src = (gone | (lab == 0)).astype(np.uint8)
    if not gone.any() or src.all():
        return lab.astype(np.int32)
    _, nearest = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    seeds = np.concatenate([[0], lab.ravel()[src.ravel() == 0]]).astype(np.int32)
    out = lab.astype(np.int32).copy()
    out[gone] = seeds[nearest[gone]]
    return out


def merge_cells_across(labels: np.ndarray, cell_labels: np.ndarray, edge_cells: np.ndarray,
                       remove: np.ndarray) -> np.ndarray:
    """The label image with the cells on either side of each removed edge merged into one.

    Parameters
    ----------
    labels : (H, W) int
    cell_labels : (F,) int
        The label of each mosaic cell.
    edge_cells : (E, 2) int
        The cells on either side of each edge (-1 outside).
    remove : (E,) bool
        Edges to remove (edges with a side outside are never removed).

    Returns
    -------
    (H, W) int32

    Examples
    --------
    >>> lab = np.array([[1, 1, 2, 2], [3, 3, 4, 4]])
    >>> merge_cells_across(lab, np.array([1, 2, 3, 4]), np.array([[0, 1], [2, 3], [0, 2]]),
    ...                    np.array([True, False, False])).tolist()
    [[1, 1, 1, 1], [2, 2, 3, 3]]
    """
    labels = np.asarray(labels)
    edge_cells = np.asarray(edge_cells)
    rm = np.asarray(remove, bool) & (edge_cells >= 0).all(axis=1)
    n = int(labels.max()) + 1
    cl = np.asarray(cell_labels, np.int64)
    a, b = cl[edge_cells[rm, 0]], cl[edge_cells[rm, 1]]
    g = sparse.coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    _, comp = csgraph.connected_components(g, directed=False)
    # renumber 1..k in order of first appearance, keeping 0 outside
    present = np.bincount(labels.ravel(), minlength=n) > 0
    present[0] = False
    roots = np.unique(comp[present])
    new_id = np.zeros(comp.max() + 1, np.int32)
    new_id[roots] = np.arange(1, len(roots) + 1)
    remap = new_id[comp]
    remap[0] = 0
    return remap[labels].astype(np.int32)


def network_for(mosaic, network: CrackNetwork, input_cells=None) -> CrackNetwork:
    """The network's traced cracks on the edges of another mosaic with the same cells.

    The measured mosaic of a photo is the extracted one at a resolution r_min
    (:func:`crackvision.resolution.at_resolution`): some short edges contracted, cells
    the same (``input_cells`` gives, for each cell of `mosaic`, its cell in the
    network's mosaic). Each edge of `mosaic` takes the path, width, evidence and
    generation of the network's edge between the same two cells (the one whose chord
    lies nearest, if they share several), with its ends moved onto the edge's nodes;
    an edge with no counterpart keeps its chord.

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(2, 2)
    >>> network_for(m, CrackNetwork.of_chords(m)).path(0).tolist() == m.nodes[m.edges[0]].tolist()
    True
    """
    edges = np.asarray(mosaic.edges, np.int64)
    ecells = np.asarray(mosaic.edge_cells, np.int64)
    cells = ecells if input_cells is None else np.where(ecells >= 0, np.asarray(input_cells)[np.maximum(ecells, 0)], -1)
    nodes = np.asarray(mosaic.nodes)
    E = len(edges)
    k, flip = _counterparts(nodes, edges, cells, network)
    width = np.full(E, np.nan)
    ridge = np.full(E, np.nan)
    gen = np.where((ecells < 0).any(axis=1), 0, 1).astype(np.int64)
    has = k >= 0
    width[has], ridge[has], gen[has] = (np.asarray(a)[k[has]] for a in (network.width, network.ridge,
                                                                          network.generation))
    # each path: the edge's first node, the counterpart's inner points (reversed where it runs the
    # other way), the edge's last node
    src_off = np.asarray(network.path_offsets, np.int64)
    n_in = np.where(has, np.maximum(src_off[k + 1] - src_off[k] - 2, 0), 0)
    offsets = np.concatenate([[0], np.cumsum(n_in + 2)]).astype(np.int64)
    coords = np.empty((int(offsets[-1]), 2))
    coords[offsets[:-1]] = nodes[edges[:, 0]]
    coords[offsets[1:] - 1] = nodes[edges[:, 1]]
    e_of = np.repeat(np.arange(E), n_in)
    j = np.arange(int(n_in.sum())) - np.repeat(np.cumsum(n_in) - n_in, n_in)
    ke = k[e_of]
    src = np.where(flip[e_of], src_off[ke + 1] - 2 - j, src_off[ke] + 1 + j)
    coords[offsets[e_of] + 1 + j] = np.asarray(network.path_coords)[src]
    return CrackNetwork(edges, ecells, coords, offsets, width, ridge, gen)


def _counterparts(nodes, edges, cells, network: CrackNetwork) -> tuple[np.ndarray, np.ndarray]:
    """For each edge (E,): the network's edge between the same two cells (-1: none), and whether its path runs
    from the edge's last node to its first (nearer that way round).

    Of several edges between the same cells, the first whose path's mean point lies
    nearest the edge's midpoint.
    """
    src = np.asarray(network.edge_cells, np.int64)
    E = len(edges)
    k = np.full(E, -1, np.int64)
    if E == 0 or len(src) == 0:
        return k, np.zeros(E, bool)
    big = int(max(src.max(), cells.max(), 0)) + 2

    def key(pairs):
        return (pairs.min(axis=1) + 1) * big + (pairs.max(axis=1) + 1)

    order = np.argsort(key(src), kind="stable")
    sorted_keys = key(src)[order]
    want = key(cells)
    first = np.searchsorted(sorted_keys, want, "left")
    count = np.searchsorted(sorted_keys, want, "right") - first
    one = count == 1
    k[one] = order[first[one]]
    for e in np.flatnonzero(count > 1).tolist():
        cand = order[first[e]:first[e] + count[e]].tolist()
        mid = 0.5 * (nodes[edges[e, 0]] + nodes[edges[e, 1]])
        k[e] = min(cand, key=lambda c: float(np.hypot(*(network.path(c).mean(axis=0) - mid))))
    has = k >= 0
    off = np.asarray(network.path_offsets, np.int64)
    pc = np.asarray(network.path_coords)
    q0, q1 = pc[off[k[has]]], pc[off[k[has] + 1] - 1]
    pu, pv = nodes[edges[has, 0]], nodes[edges[has, 1]]

    def dist(a, b):
        d = a - b
        return np.hypot(d[:, 0], d[:, 1])

    flip = np.zeros(E, bool)
    flip[has] = dist(q0, pu) + dist(q1, pv) > dist(q1, pu) + dist(q0, pv)
    return k, flip


def traced_cells(mosaic, network: CrackNetwork, cells=None) -> tuple[np.ndarray, np.ndarray]:
    """Areas and perimeters of the cells bounded by the traced cracks instead of the chords.

    Each cell's ring is walked edge by edge along :meth:`CrackNetwork.path` (the network
    must be of `mosaic`: :func:`network_for`). Returns (F,) areas and perimeters in the
    mosaic's units; with `cells` (indices), only those cells' (NaN for the others).

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(2, 2)
    >>> a, p = traced_cells(m, CrackNetwork.of_chords(m))
    >>> np.allclose(a, m.cell_areas), np.allclose(p, m.cell_perimeters)
    (True, True)
    """
    edges = np.asarray(network.edges)
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(edges.tolist())}
    seg_len = network.lengths
    nodes = np.asarray(mosaic.nodes)
    which = range(mosaic.n_cells) if cells is None else np.asarray(cells, np.int64).tolist()
    areas = np.zeros(mosaic.n_cells) if cells is None else np.full(mosaic.n_cells, np.nan)
    perims = areas.copy()
    for f in which:
        ring = mosaic.cell(f).tolist()
        pts = []
        per = 0.0
        for u, v in zip(ring, ring[1:] + ring[:1]):
            k = index.get((min(u, v), max(u, v)))
            q = network.path(k) if k is not None else nodes[[u, v]]
            if k is not None and edges[k, 0] != u:
                q = q[::-1]
            pts.append(q[:-1])
            per += seg_len[k] if k is not None else float(np.hypot(*(q[1] - q[0])))
        xy = np.vstack(pts)
        x, y = xy[:, 0], xy[:, 1]
        areas[f] = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
        perims[f] = per
    return areas, perims
