"""d_H and d_M: how far a crack network lies from the Voronoi diagram of its cell centroids.

Definitions (``docs/metrics.md``, section d_H): A is every crack edge of the
mosaic (the domain's own boundary is not a crack); B is the Voronoi diagram of
the centroids of all cells, clipped to the domain. The window W is the union of
the core cells: interior cells all of whose neighbours (every cell that shares a
node with it) are interior too, or the interior cells when there is no core
cell. Then

- d_H = max(sup_{a ∈ A∩W} d(a, B), sup_{b ∈ B∩W} d(b, A)), both suprema over the
  points inside the same window, the distances to the whole other set;
- d_M = the mean of the same distances over the points of A∩W and B∩W,
  weighted by length.

The distances from a point to a set of segments are exact. For a convex domain
they are local: a point x in the Voronoi region of centroid i is nearest to one
of the Voronoi edges of region i (a segment from x to any other point of B
crosses the region's boundary first), and a point inside a mosaic cell is
nearest to one of that cell's crack edges. Otherwise a k-d tree over pieces of
the other set gives the exact nearest segment (:class:`_NearestSegment`).

The supremum along each segment is bounded adaptively (:func:`_directed`),
so d_H is within δ/2 of the exact value, as for a subdivision at spacing δ, at
a fraction of the cost. d_M is integrated by Simpson's rule on pieces at most
``mean_spacing`` long, over every segment of a set of at most ``mean_segments``
segments, else over a random sample of that many (its standard error reported).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from scipy import sparse
from scipy.spatial import Delaunay, QhullError, cKDTree

from .errors import MosaicError, NoInteriorCellsError, ParameterError
from .mosaic import Mosaic

__all__ = [
    "DEFAULT_DELTA_REL",
    "DEFAULT_MEAN_SEGMENTS",
    "DEFAULT_MEAN_SPACING_REL",
    "HausdorffResult",
    "hausdorff_to_voronoi",
    "segment_hausdorff",
    "window_cells",
]

DEFAULT_DELTA_REL = 0.005  # d_H accuracy δ, times sqrt(mean interior-cell area)
DEFAULT_MEAN_SPACING_REL = 0.1  # d_M quadrature pieces at most this long, times sqrt(mean interior-cell area)
DEFAULT_MEAN_SEGMENTS = 20_000  # d_M: a set with more segments is sampled


# ---------------------------------------------------------------------------
# distances from points to segments


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    L2 = (ab * ab).sum(axis=1)
    t = np.where(L2 > 0, ((p - a) * ab).sum(axis=1) / np.where(L2 > 0, L2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[:, None] * ab
    return np.hypot(*(p - q).T)


def _unique_rows(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique rows of an (M, 2) float array and the inverse map (faster than np.unique(axis=0))."""
    order = np.lexsort((x[:, 1], x[:, 0]))
    xs = x[order]
    new = np.ones(len(x), dtype=bool)
    new[1:] = (xs[1:] != xs[:-1]).any(axis=1)
    label = np.cumsum(new) - 1
    inverse = np.empty(len(x), dtype=np.int64)
    inverse[order] = label
    return xs[new], inverse


class _NearestSegment:
    """Exact nearest segment of a set Q for many query points.

    Q is cut into pieces no longer than its median segment length (and at least
    a quarter of the mean, so that a few long segments among many short ones do
    not make millions of pieces); a k-d tree
    holds the pieces' midpoints. For a point x, the k nearest midpoints give an
    upper bound u of the distance; any piece that could be closer has its
    midpoint within u + h of x (h: the longest half-piece), so when the k-th
    midpoint is farther than that, the answer is exact; otherwise k grows.
    """

    def __init__(self, Q: np.ndarray):
        self.Q = Q

    @cached_property
    def _pieces(self):
        Q = self.Q
        length = np.hypot(*(Q[:, 1] - Q[:, 0]).T)
        positive = length[length > 0]
        # pieces about as long as a typical segment, but never so short that they multiply
        piece = max(float(np.median(positive)) if len(positive) else 1.0, float(length.sum()) / (4 * len(Q)), 1e-300)
        n = np.maximum(1, np.ceil(length / piece).astype(np.int64))
        seg = np.repeat(np.arange(len(Q)), n)
        k = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
        t0 = (k / n[seg])[:, None]
        t1 = ((k + 1) / n[seg])[:, None]
        a = Q[seg, 0] + t0 * (Q[seg, 1] - Q[seg, 0])
        b = Q[seg, 0] + t1 * (Q[seg, 1] - Q[seg, 0])
        half = 0.5 * float(np.hypot(*(b - a).T).max())
        return seg, a, b, half, cKDTree(0.5 * (a + b))

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest segment index and exact distance for each point of x (M, 2)."""
        piece_seg, pa, pb, half, tree = self._pieces
        best_q = np.empty(len(x), dtype=np.int64)
        best_d = np.empty(len(x))
        todo = np.arange(len(x))
        k = min(6, len(pa))
        while len(todo):
            # threads pay off only for large queries (and the machine may be shared)
            r, j = tree.query(x[todo], k=k, workers=-1 if len(todo) > 20000 else 1)
            r, j = r.reshape(len(todo), -1), j.reshape(len(todo), -1)
            pts = np.repeat(x[todo], j.shape[1], axis=0)
            d = _point_segment_distance(pts, pa[j.ravel()], pb[j.ravel()]).reshape(j.shape)
            arg = d.argmin(axis=1)
            rows = np.arange(len(todo))
            u = d[rows, arg]
            exact = (r[:, -1] - half >= u) | (k >= len(pa))
            best_q[todo[exact]] = piece_seg[j[rows, arg][exact]]
            best_d[todo[exact]] = u[exact]
            todo = todo[~exact]
            k = min(4 * k, len(pa))
        return best_q, best_d


def _by_count(count: np.ndarray):
    """Rows grouped by their count: yields (count, rows) for every count > 0 that occurs."""
    order = np.argsort(count, kind="stable")
    sorted_count = count[order]
    bounds = np.flatnonzero(np.diff(sorted_count)) + 1
    for rows in np.split(order, bounds):
        if len(rows) and count[rows[0]] > 0:
            yield int(count[rows[0]]), rows


class _Segments:
    """A set of segments in planar arrays, for fast distances from many points."""

    def __init__(self, Q: np.ndarray):
        self.x0, self.y0 = Q[:, 0, 0].copy(), Q[:, 0, 1].copy()
        self.dx, self.dy = Q[:, 1, 0] - Q[:, 0, 0], Q[:, 1, 1] - Q[:, 0, 1]
        L2 = self.dx * self.dx + self.dy * self.dy
        self.inv_L2 = np.where(L2 > 0, 1.0 / np.where(L2 > 0, L2, 1.0), 0.0)

    def squared_distance(self, px: np.ndarray, py: np.ndarray, seg: np.ndarray) -> np.ndarray:
        """Squared distances from points (px, py), broadcast against segment indices `seg`."""
        ux, uy = px - self.x0[seg], py - self.y0[seg]
        dx, dy = self.dx[seg], self.dy[seg]
        t = np.clip((ux * dx + uy * dy) * self.inv_L2[seg], 0.0, 1.0)
        ux -= t * dx
        uy -= t * dy
        return ux * ux + uy * uy


def _ragged_nearest(x: np.ndarray, region: np.ndarray, ptr: np.ndarray, seg: np.ndarray,
                    Q: _Segments) -> tuple[np.ndarray, np.ndarray]:
    """Nearest of the segments ``seg[ptr[r]:ptr[r + 1]]`` of Q for each point x with region r.

    Points whose region is -1 or has no segment get index -1 and distance inf.
    """
    best_q = np.full(len(x), -1, dtype=np.int64)
    best_d = np.full(len(x), np.inf)
    r = np.where(region >= 0, region, 0)
    count = np.where(region >= 0, ptr[r + 1] - ptr[r], 0)
    for c, rows in _by_count(count):
        cand = seg[ptr[r[rows]][:, None] + np.arange(c)]
        d2 = Q.squared_distance(x[rows, 0][:, None], x[rows, 1][:, None], cand)
        k = d2.argmin(axis=1)
        pick = np.arange(len(rows))
        best_q[rows] = cand[pick, k]
        best_d[rows] = np.sqrt(d2[pick, k])
    return best_q, best_d


class _NearestByRegion:
    """Exact nearest segment of Q, from the segments of the region that holds each point.

    ``locate(x)`` gives each point's region (or -1); the region's candidate
    segments are ``seg[ptr[r]:ptr[r + 1]]``. Correct when every segment from a
    point of a region to Q leaves the region through one of its candidates (a
    convex domain). Points with no region fall back to :class:`_NearestSegment`.
    """

    def __init__(self, Q: np.ndarray, locate, ptr: np.ndarray, seg: np.ndarray):
        self.Q, self._locate, self._ptr, self._seg = Q, locate, ptr, seg
        self._planar = _Segments(Q)

    @cached_property
    def _global(self) -> _NearestSegment:
        return _NearestSegment(self.Q)

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, d = _ragged_nearest(x, self._locate(x), self._ptr, self._seg, self._planar)
        lost = q < 0
        if lost.any():
            q[lost], d[lost] = self._global(x[lost])
        return q, d


def _csr_lists(owner: np.ndarray, item: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Lists of items per owner 0..n-1 as (ptr, items)."""
    order = np.argsort(owner, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=n))])
    return ptr, item[order]


# ---------------------------------------------------------------------------
# supremum and mean of the distance along segments


def _directed_sup(P: np.ndarray, nearest, tol: float, ends=None):
    """sup over the segments P of the distance to the segments ``nearest.Q``, within `tol`.

    Distances from points to Q are exact. The sup along each segment of P is
    bounded from above on every interval of it: by the 1-Lipschitz bound
    (f0 + f1 + h) / 2, and by the distance to either end's nearest segment of
    Q, which is convex along the interval so its maximum is at an end.
    Intervals whose bound exceeds the best value found plus `tol` are cut into
    four until none does.

    `ends`, optional, is ``(points, index)`` with ``P == points[index]``: the
    segments' end points given once each, so that each is queried once.

    Returns (value, error_bound, point_on_P, nearest_point_on_Q).
    """
    Q = nearest.Q
    if ends is None:
        ends, inverse = _unique_rows(P.reshape(-1, 2))  # segments share their ends: query each once
    else:
        points, index = ends
        used, inverse = np.unique(index, return_inverse=True)
        ends = points[used]
    qe, fe = nearest(ends)
    inverse = inverse.reshape(-1, 2)
    p0, p1 = P[:, 0], P[:, 1]
    q0, f0, q1, f1 = qe[inverse[:, 0]], fe[inverse[:, 0]], qe[inverse[:, 1]], fe[inverse[:, 1]]
    k = int(np.argmax(fe))
    best, best_point = float(fe[k]), ends[k]
    final_bound = best
    split = np.array([0.25, 0.5, 0.75])  # each refinement cuts an interval in four: fewer rounds
    for _ in range(64):
        h = np.hypot(*(p1 - p0).T)
        lip = 0.5 * (f0 + f1 + h)
        via0 = np.maximum(f0, _point_segment_distance(p1, Q[q0, 0], Q[q0, 1]))
        via1 = np.maximum(f1, _point_segment_distance(p0, Q[q1, 0], Q[q1, 1]))
        upper = np.minimum(lip, np.minimum(via0, via1))
        active = upper > best + tol
        if (~active).any():
            final_bound = max(final_bound, float(upper[~active].max()))
        if not active.any():
            break
        p0, p1, q0, q1, f0, f1 = (x[active] for x in (p0, p1, q0, q1, f0, f1))
        n = len(p0)
        pm = (p0[:, None, :] + split[None, :, None] * (p1 - p0)[:, None, :]).reshape(-1, 2)
        qm, fm = nearest(pm)
        if fm.max() > best:
            k = int(np.argmax(fm))
            best, best_point = float(fm[k]), pm[k]
        pts = np.concatenate([p0[:, None], pm.reshape(n, 3, 2), p1[:, None]], axis=1)  # (n, 5, 2)
        qs = np.column_stack([q0, qm.reshape(n, 3), q1])
        fs = np.column_stack([f0, fm.reshape(n, 3), f1])
        p0, p1 = pts[:, :-1].reshape(-1, 2), pts[:, 1:].reshape(-1, 2)
        q0, q1 = qs[:, :-1].ravel(), qs[:, 1:].ravel()
        f0, f1 = fs[:, :-1].ravel(), fs[:, 1:].ravel()
    qb, _ = nearest(np.asarray(best_point, dtype=float)[None, :])
    a, b = Q[qb[0], 0], Q[qb[0], 1]
    ab = b - a
    t = np.clip(np.dot(best_point - a, ab) / max(np.dot(ab, ab), 1e-300), 0, 1)
    return float(best), float(max(final_bound - best, 0.0)), best_point, a + t * ab


def _segment_integrals(P: np.ndarray, nearest, spacing: float) -> np.ndarray:
    """(S,) ∫ d(x, Q) dx along each segment of P: Simpson's rule on pieces at most `spacing` long."""
    length = np.hypot(*(P[:, 1] - P[:, 0]).T)
    n = np.maximum(1, np.ceil(length / spacing).astype(np.int64))
    seg = np.repeat(np.arange(len(P)), n)
    k = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
    step = (P[seg, 1] - P[seg, 0]) / n[seg, None]
    a = P[seg, 0] + k[:, None] * step
    b = np.where((k + 1 == n[seg])[:, None], P[seg, 1], a + step)
    ends, inverse = _unique_rows(np.concatenate([a, b]))  # pieces share their ends: query each once
    _, fe = nearest(ends)
    _, fm = nearest(0.5 * (a + b))
    simpson = (length[seg] / n[seg]) * (fe[inverse[: len(a)]] + 4.0 * fm + fe[inverse[len(a):]]) / 6.0
    return np.bincount(seg, weights=simpson, minlength=len(P))


def _mean_distance(sets, spacing: float, max_segments: int) -> tuple[float, float]:
    """Length-weighted mean distance over several (segments, nearest) sets, and its standard error.

    A set of more than `max_segments` segments has its integral estimated from
    a uniform random sample of that many segments (fixed seed), scaled to the
    whole set; the total length is exact. The standard error is that of the
    sampling (0 when every segment is integrated).
    """
    rng = np.random.default_rng(0)
    total, var, length = 0.0, 0.0, 0.0
    for P, nearest in sets:
        N = len(P)
        length += float(np.hypot(*(P[:, 1] - P[:, 0]).T).sum())
        if N <= max_segments:
            total += float(_segment_integrals(P, nearest, spacing).sum())
            continue
        pick = rng.choice(N, size=max_segments, replace=False)
        I = _segment_integrals(P[pick], nearest, spacing)
        total += N * float(I.mean())
        var += N**2 * (1 - max_segments / N) * float(I.var(ddof=1)) / max_segments
    return total / length, float(np.sqrt(var)) / length


def segment_hausdorff(A, B, *, tol: float) -> tuple[float, float]:
    """Hausdorff distance between two sets of segments, within `tol`.

    Parameters
    ----------
    A, B : (S, 2, 2) array_like
        Segments ``[[x0, y0], [x1, y1]]``.
    tol : float
        Accuracy: the result is at most `tol` below the true distance and never above it.

    Returns
    -------
    d : float
        A lower bound of the Hausdorff distance, within `tol` of it.
    error : float
        The achieved bound on (true − d), ≤ `tol`.

    Examples
    --------
    Two parallel unit segments 0.3 apart, one shifted along by 0.4:

    >>> d, err = segment_hausdorff([[[0, 0], [1, 0]]], [[[0.4, 0.3], [1.4, 0.3]]], tol=1e-6)
    >>> round(d, 6)
    0.5
    """
    A = np.asarray(A, dtype=float).reshape(-1, 2, 2)
    B = np.asarray(B, dtype=float).reshape(-1, 2, 2)
    if len(A) == 0 or len(B) == 0:
        raise ParameterError("segment_hausdorff needs two non-empty sets of segments")
    if not (tol > 0):
        raise ParameterError(f"tol must be positive, got {tol}")
    dab, eab, _, _ = _directed_sup(A, _NearestSegment(B), tol)
    dba, eba, _, _ = _directed_sup(B, _NearestSegment(A), tol)
    if dab >= dba:
        return dab, max(eab, dba + eba - dab, 0.0)
    return dba, max(eba, dab + eab - dba, 0.0)


# ---------------------------------------------------------------------------
# the two sets and the window


def window_cells(mosaic: Mosaic) -> tuple[np.ndarray, str]:
    """The cells of the d_H window: the core cells, or the interior cells if there is no core cell.

    A core cell is an interior cell all of whose neighbours (every cell that
    shares a node with it) are interior too.

    Returns
    -------
    cells : (F,) bool
    kind : {'core', 'interior'}

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> cells, kind = window_cells(square_lattice(5, 5))
    >>> int(cells.sum()), kind      # the centre 3 x 3 are interior, only the middle one is core
    (1, 'core')
    """
    inner = np.asarray(mosaic.interior)
    border = ~inner[mosaic.corner_cell]
    node_touches_border = np.bincount(mosaic.cell_nodes, weights=border, minlength=mosaic.n_nodes) > 0
    node_touches_border |= np.asarray(mosaic.node_on_boundary)
    bad = np.add.reduceat(node_touches_border[mosaic.cell_nodes].astype(np.int64), mosaic.cell_offsets[:-1]) > 0
    core = inner & ~bad
    if core.any():
        return core, "core"
    return inner.copy(), "interior"


def _voronoi_segments(c: np.ndarray, domain, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Voronoi edges of the points c, clipped to the domain: (S, 2, 2) segments and the (S, 2) point pairs.

    From the Delaunay triangulation: an inner Delaunay edge gives the segment
    between its two triangles' circumcentres, a hull edge the ray from its
    triangle's circumcentre along its outward normal (cut at `reach`). A triangle
    whose circumcentre lies farther than `reach` from the origin is flat (nearly
    collinear points on the hull) and counts as outside. Zero-length edges (four
    or more cocircular points) are dropped.
    """
    try:
        tri = Delaunay(c)
    except (QhullError, ValueError) as exc:
        raise MosaicError(f"d_H needs at least three cell centroids not all on one line ({exc.__class__.__name__})")
    s = tri.simplices
    A, B, C = c[s[:, 0]], c[s[:, 1]], c[s[:, 2]]
    b, d = B - A, C - A
    den = 2.0 * (b[:, 0] * d[:, 1] - b[:, 1] * d[:, 0])
    bb, dd = (b * b).sum(1), (d * d).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cc = A + np.column_stack([(d[:, 1] * bb - b[:, 1] * dd) / den, (b[:, 0] * dd - d[:, 0] * bb) / den])
    # A flat triangle (nearly collinear centroids on the hull) has its circumcentre far out, on a side
    # that rounding decides: its vertex is treated as at infinity, so its edges with other triangles
    # become rays, as hull edges do.
    flat = ~(np.hypot(*(cc - A).T) <= reach)
    own = np.arange(len(s))
    segs, pairs = [], []
    for k in range(3):
        nb = tri.neighbors[:, k]  # the triangle across the edge opposite vertex k
        i, j = s[:, (k + 1) % 3], s[:, (k + 2) % 3]
        outside = (nb < 0) | flat[nb]
        inner = ~outside & (nb > own) & ~flat
        segs.append(np.stack([cc[own[inner]], cc[nb[inner]]], axis=1))
        pairs.append(np.column_stack([i[inner], j[inner]]))
        hull = outside & ~flat
        if hull.any():
            e = c[j[hull]] - c[i[hull]]
            normal = np.column_stack([e[:, 1], -e[:, 0]])
            away = ((c[i[hull]] - c[s[hull, k]]) * normal).sum(1) < 0  # point away from the third vertex
            normal[away] *= -1
            normal /= np.hypot(*normal.T)[:, None]
            start = cc[hull]
            segs.append(np.stack([start, start + normal * (reach + np.hypot(*start.T))[:, None]], axis=1))
            pairs.append(np.column_stack([i[hull], j[hull]]))
    segs, pairs = np.concatenate(segs), np.concatenate(pairs)
    keep = np.isfinite(segs).all(axis=(1, 2)) & (np.hypot(*(segs[:, 1] - segs[:, 0]).T) > 1e-12)
    return _clip_segments(segs[keep], pairs[keep], domain, convex=None)


def _clip_segments(segs: np.ndarray, tags: np.ndarray, region, *, convex: bool | None):
    """Segments clipped to a polygon (boundary included), each piece with its segment's tag."""
    if len(segs) == 0:
        return segs, tags
    inside = shapely.intersects_xy(region, segs[:, :, 0].ravel(), segs[:, :, 1].ravel()).reshape(-1, 2)
    if convex is None:
        convex = region.convex_hull.area - region.area <= 1e-12 * region.area
    if convex:
        cut = ~inside.all(axis=1)
    else:
        lines = shapely.linestrings(segs)
        cut = ~shapely.covers(region, lines)
    keep_s, keep_t = [segs[~cut]], [tags[~cut]]
    if cut.any():
        parts, index = shapely.get_parts(shapely.intersection(shapely.linestrings(segs[cut]), region), return_index=True)
        lines = shapely.get_type_id(parts) == 1
        parts, index = parts[lines], index[lines]
        coords, which = shapely.get_coordinates(parts, return_index=True)
        same = which[1:] == which[:-1]
        pieces = np.stack([coords[:-1][same], coords[1:][same]], axis=1)
        keep_s.append(pieces)
        keep_t.append(tags[cut][index[which[:-1][same]]])
    segs, tags = np.concatenate(keep_s), np.concatenate(keep_t)
    ok = np.hypot(*(segs[:, 1] - segs[:, 0]).T) > 1e-12
    return segs[ok], tags[ok]


def _clip_to_cells(segs: np.ndarray, polygons: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The parts of segments inside the union of the given cell polygons (boundary included)."""
    try:
        region = shapely.coverage_union_all(polygons[cells])
    except shapely.errors.GEOSException:  # chord polygons of a photo may overlap a little: not a coverage
        region = shapely.union_all(polygons[cells])
    if len(segs) == 0 or region.is_empty:
        return segs[:0]
    region = shapely.make_valid(region) if not region.is_valid else region
    shapely.prepare(region)
    inside = shapely.intersects_xy(region, segs[:, :, 0].ravel(), segs[:, :, 1].ravel()).reshape(-1, 2)
    rings = shapely.get_coordinates(region.boundary, return_index=True)
    coords, which = rings
    same = which[1:] == which[:-1]
    boundary = shapely.linestrings(np.stack([coords[:-1][same], coords[1:][same]], axis=1))
    lines = shapely.linestrings(segs)
    hit = np.unique(shapely.STRtree(boundary).query(lines, predicate="intersects")[0])
    whole = inside.all(axis=1)
    whole[hit] = False
    parts = [segs[whole]]
    if len(hit):
        cut, _ = _clip_segments(segs[hit], np.zeros(len(hit), dtype=np.int64), region, convex=False)
        parts.append(cut)
    return np.concatenate(parts)


class _CellLocator:
    """Which cell holds each point: the cells of its two nearest centroids, their neighbours, then an R-tree.

    A point of the Voronoi diagram lies between its two nearest centroids, so
    in a mosaic near its Voronoi diagram one of their cells nearly always holds it.
    """

    def __init__(self, x: np.ndarray, cell_nodes: np.ndarray, offsets: np.ndarray, ring_next: np.ndarray,
                 tree: cKDTree, adjacency: sparse.csr_matrix, polygons: np.ndarray):
        self.offsets = offsets
        a, b = x[cell_nodes], x[cell_nodes[ring_next]]
        self.ring = (a[:, 0].copy(), a[:, 1].copy(), b[:, 0].copy(), b[:, 1].copy())
        self.tree, self.adjacency, self.polygons = tree, adjacency, polygons

    @cached_property
    def _rtree(self) -> shapely.STRtree:
        return shapely.STRtree(self.polygons)

    def _inside(self, pts: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Whether each point lies inside its paired cell (crossing number; a point on an edge may go either way)."""
        inside = np.zeros(len(pts), dtype=bool)
        size = self.offsets[cells + 1] - self.offsets[cells]
        ax, ay, bx, by = self.ring
        for c, rows in _by_count(size):
            flat = self.offsets[cells[rows]][:, None] + np.arange(c)
            px, py = pts[rows, 0][:, None], pts[rows, 1][:, None]
            y0, y1 = ay[flat], by[flat]
            straddle = (y0 > py) != (y1 > py)
            x0 = ax[flat]
            with np.errstate(divide="ignore", invalid="ignore"):
                xcross = x0 + (py - y0) * (bx[flat] - x0) / (y1 - y0)
            inside[rows] = np.count_nonzero(straddle & (px < xcross), axis=1) % 2 == 1
        return inside

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        cell = np.full(len(pts), -1, dtype=np.int64)
        k = min(2, self.tree.n)
        _, guess = self.tree.query(pts, k=k, workers=-1 if len(pts) > 20000 else 1)
        guess = guess.reshape(len(pts), k)
        todo = np.arange(len(pts))
        for g in guess.T:
            ok = self._inside(pts[todo], g[todo])
            cell[todo[ok]] = g[todo][ok]
            todo = todo[~ok]
            if not len(todo):
                return cell
        adj = self.adjacency
        first = guess[todo, 0]
        cnt = np.diff(adj.indptr)[first]
        row = np.repeat(todo, cnt)
        local = np.arange(len(row)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        cand = adj.indices[np.repeat(adj.indptr[first], cnt) + local]
        hit = self._inside(pts[row], cand)
        cell[row[hit]] = cand[hit]
        todo = todo[cell[todo] < 0]
        if len(todo):
            pt, poly = self._rtree.query(shapely.points(pts[todo]), predicate="intersects")
            first = np.unique(pt, return_index=True)[1]
            cell[todo[pt[first]]] = poly[first]
        return cell


@dataclass(frozen=True)
class HausdorffResult:
    """d_H and d_M between the crack network and the centroidal Voronoi diagram, over the window.

    Attributes
    ----------
    d_H : float
        In mosaic units (a lower bound within `error_bound` of the exact value).
    d_H_rel : float
        d_H / sqrt(mean interior-cell area).
    d_M : float
        The length-weighted mean of the same distances, in mosaic units.
    d_M_rel : float
        d_M / sqrt(mean interior-cell area).
    d_M_se : float
        Standard error of d_M from sampling segments (0 when every segment is integrated).
    error_bound : float
        The true d_H lies in [d_H, d_H + error_bound]; at most delta / 2.
    delta : float
        The requested accuracy of d_H (mosaic units).
    mean_spacing : float
        The longest quadrature piece of d_M (mosaic units).
    mean_segments : int
        The most segments of a set integrated for d_M before sampling.
    window : str
        ``'core'`` or ``'interior'`` (no core cell: the interior cells).
    window_cells : int
        Number of cells in the window.
    crack_segments : (S, 2, 2) float
        A ∩ W: the crack edges in the window.
    voronoi_segments : (R, 2, 2) float
        B ∩ W: the Voronoi edges clipped to the window.
    location : (2, 2) float
        The two points where d_H is attained, one the nearest point to the other: row 0 on the
        crack network, row 1 on the Voronoi diagram.
    """

    d_H: float
    d_H_rel: float
    d_M: float
    d_M_rel: float
    d_M_se: float
    error_bound: float
    delta: float
    mean_spacing: float
    mean_segments: int
    window: str
    window_cells: int
    crack_segments: np.ndarray
    voronoi_segments: np.ndarray
    location: np.ndarray


def hausdorff_to_voronoi(mosaic: Mosaic, *, delta: float | None = None,
                         mean_spacing: float | None = None,
                         mean_segments: int = DEFAULT_MEAN_SEGMENTS) -> HausdorffResult:
    """d_H and d_M between the mosaic's cracks and the Voronoi diagram of its cell centroids, in the window.

    Parameters
    ----------
    mosaic : Mosaic
    delta : float, optional
        Accuracy of d_H in mosaic units (default 0.005 · sqrt(mean interior-cell
        area)): the result is within δ/2 of the exact supremum, as for a
        subdivision of both sets at spacing δ.
    mean_spacing : float, optional
        Longest quadrature piece of d_M in mosaic units (default 0.1 ·
        sqrt(mean interior-cell area); ``docs/performance.md`` gives its error).
    mean_segments : int
        A set (cracks or Voronoi edges in the window) of more segments than this
        has d_M's integral estimated from a random sample of this many (default
        20,000; its standard error is ``d_M_se``).

    Raises
    ------
    NoInteriorCellsError
        If there is no interior cell.
    MosaicError
        If the window holds no crack edge or no Voronoi edge (too few cells).

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> r = hausdorff_to_voronoi(hexagon_lattice(8, 8))
    >>> r.d_H <= r.delta / 2, r.window
    (True, 'core')
    """
    inner = np.asarray(mosaic.interior)
    if not inner.any():
        raise NoInteriorCellsError("the mosaic has no interior cell (every cell touches the domain boundary)")
    origin = mosaic.cell_centroids[inner].mean(axis=0)
    scale = float(np.sqrt(mosaic.cell_areas[inner].mean()))
    if not scale > 0:
        raise MosaicError("the interior cells have zero total area")
    if delta is None:
        delta = DEFAULT_DELTA_REL * scale
    if mean_spacing is None:
        mean_spacing = DEFAULT_MEAN_SPACING_REL * scale
    for name, value in (("delta", delta), ("mean_spacing", mean_spacing)):
        if not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be a positive length, got {value}")
    if not (float(mean_segments) == int(mean_segments) and int(mean_segments) >= 2):
        raise ParameterError(f"mean_segments must be an integer of at least 2, got {mean_segments}")
    # everything in coordinates centred on the interior and scaled to the cell size
    x = (np.asarray(mosaic.nodes) - origin) / scale
    c = (np.asarray(mosaic.cell_centroids) - origin) / scale
    domain = shapely.transform(mosaic.domain, lambda p: (p - origin) / scale)
    convex = domain.convex_hull.area - domain.area <= 1e-12 * domain.area
    win, kind = window_cells(mosaic)

    ec, e = mosaic.edge_cells, mosaic.edges
    crack = (ec >= 0).all(axis=1)
    A_all = x[e[crack]]
    ecc = ec[crack]
    in_win = win[ecc].any(axis=1)
    A_win, A_win_nodes = A_all[in_win], e[crack][in_win]
    reach = 2.0 * float(np.hypot(*np.ptp(shapely.get_coordinates(domain), axis=0)))
    B_all, B_pairs = _voronoi_segments(c, domain, reach)
    ring_of = np.repeat(np.arange(mosaic.n_cells), np.diff(mosaic.cell_offsets))
    polygons = shapely.polygons(shapely.linearrings(x[mosaic.cell_nodes], indices=ring_of))
    B_win = _clip_to_cells(B_all, polygons, win)
    if len(A_win) == 0 or len(B_win) == 0:
        raise MosaicError(
            "d_H needs a window of interior cells with crack and Voronoi edges in it; use a larger region"
        )

    if convex:
        tree = cKDTree(c)
        # d(x, B): the Voronoi edges of the region of x's nearest centroid
        ptr_b, seg_b = _csr_lists(B_pairs.ravel(), np.repeat(np.arange(len(B_all)), 2), mosaic.n_cells)
        to_B = _NearestByRegion(B_all, lambda p: tree.query(p, workers=-1 if len(p) > 20000 else 1)[1],
                                ptr_b, seg_b)
        # d(x, A): the crack edges of the cell that holds x
        crack_id = np.full(mosaic.n_edges, -1, dtype=np.int64)
        crack_id[crack] = np.arange(int(crack.sum()))
        ring_edge = crack_id[mosaic.corner_edge]
        has = ring_edge >= 0
        ptr_a, seg_a = _csr_lists(ring_of[has], ring_edge[has], mosaic.n_cells)
        locate = _CellLocator(x, np.asarray(mosaic.cell_nodes), np.asarray(mosaic.cell_offsets),
                              np.asarray(mosaic._ring_next), tree, mosaic.cell_adjacency, polygons)
        to_A = _NearestByRegion(A_all, locate, ptr_a, seg_a)
    else:
        to_B, to_A = _NearestSegment(B_all), _NearestSegment(A_all)

    tol = 0.5 * delta / scale
    dab, eab, pa, qa = _directed_sup(A_win, to_B, tol, ends=(x, A_win_nodes))
    dba, eba, pb, qb = _directed_sup(B_win, to_A, tol)
    if dab >= dba:
        d, err, loc = dab, max(eab, dba + eba - dab, 0.0), np.stack([pa, qa])
    else:
        d, err, loc = dba, max(eba, dab + eab - dba, 0.0), np.stack([qb, pb])
    d_m, d_m_se = _mean_distance(((A_win, to_B), (B_win, to_A)), mean_spacing / scale, int(mean_segments))
    return HausdorffResult(
        d_H=d * scale,
        d_H_rel=d,
        d_M=d_m * scale,
        d_M_rel=d_m,
        d_M_se=d_m_se * scale,
        error_bound=err * scale,
        delta=float(delta),
        mean_spacing=float(mean_spacing),
        mean_segments=int(mean_segments),
        window=kind,
        window_cells=int(win.sum()),
        crack_segments=A_win * scale + origin,
        voronoi_segments=B_win * scale + origin,
        location=loc * scale + origin,
    )
