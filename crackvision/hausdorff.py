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
nearest to one of that cell's crack edges, when the cells tile the domain
without overlapping (:class:`_NearestInRegions`). The
region that holds a point is looked for first among a few likely ones (the
regions at the ends of the interval the point was cut from, the two cells a
segment separates), each tested by one pass over the region's sides, and only
then by a k-d tree. Otherwise (a domain that is not convex) a k-d tree over
pieces of the other set gives the exact nearest segment (:class:`_NearestSegment`).

B ∩ W is cut from B along the window's boundary, the mosaic edges between a
window cell and another cell (:func:`_clip_to_window`). qhull and most of numpy
release the GIL, so two threads share the work: B's triangulation runs while A
is prepared, and then the distances from A to B while B ∩ W and the distances
from B to A are worked out.

The supremum along each segment is bounded adaptively (:func:`_directed_sup`),
so d_H is within δ/2 of the exact value, as for a subdivision at spacing δ, at
a fraction of the cost. d_M is integrated by Simpson's rule on pieces at most
``mean_spacing`` long, over every segment of a set of at most ``mean_segments``
segments, else over a random sample of that many (its standard error reported).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from scipy.spatial import Delaunay, QhullError, cKDTree

from .errors import MosaicError, ParameterError
from .mosaic import Mosaic, interior_frame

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


def _workers(n: int) -> int:
    """k-d tree threads: they pay off only for large queries (and the machine may be shared)."""
    return -1 if n > 20000 else 1


# ---------------------------------------------------------------------------
# distances from points to segments


def point_segment_distance(p: np.ndarray, ab: np.ndarray) -> np.ndarray:
    """Distances from the points p (M, 2) to the segments ab (M, 4: x0, y0, x1, y1).

    Examples
    --------
    >>> point_segment_distance(np.array([[0.5, 1.0], [3.0, 0.0]]), np.array([[0, 0, 1, 0], [0, 0, 1, 0.]])).tolist()
    [1.0, 2.0]
    """
    abx, aby = ab[:, 2] - ab[:, 0], ab[:, 3] - ab[:, 1]
    ux, uy = p[:, 0] - ab[:, 0], p[:, 1] - ab[:, 1]
    L2 = abx * abx + aby * aby
    t = np.where(L2 > 0, (ux * abx + uy * aby) / np.where(L2 > 0, L2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(ux - t * abx, uy - t * aby)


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
        return seg, np.hstack([a, b]), half, cKDTree(0.5 * (a + b))

    @staticmethod
    def hints(r0, r1, cells) -> None:
        """No hints: regions are not used."""

    def __call__(self, x: np.ndarray, hints=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest segment index and exact distance for each point of x (M, 2); regions -1 (`hints` unused)."""
        piece_seg, pab, half, tree = self._pieces
        best_q = np.empty(len(x), dtype=np.int64)
        best_d = np.empty(len(x))
        todo = np.arange(len(x))
        k = min(6, len(pab))
        while len(todo):
            r, j = tree.query(x[todo], k=k, workers=_workers(len(todo)))
            r, j = r.reshape(len(todo), -1), j.reshape(len(todo), -1)
            pts = np.repeat(x[todo], j.shape[1], axis=0)
            d = point_segment_distance(pts, pab[j.ravel()]).reshape(j.shape)
            arg = d.argmin(axis=1)
            rows = np.arange(len(todo))
            u = d[rows, arg]
            exact = (r[:, -1] - half >= u) | (k >= len(pab))
            best_q[todo[exact]] = piece_seg[j[rows, arg][exact]]
            best_d[todo[exact]] = u[exact]
            todo = todo[~exact]
            k = min(4 * k, len(pab))
        return best_q, best_d, np.full(len(x), -1, dtype=np.int64)


def _stable_order(key: np.ndarray) -> np.ndarray:
    """np.argsort(key, kind="stable") for non-negative integer keys, by a faster unstable sort of unique keys."""
    return np.argsort(key.astype(np.int64) * len(key) + np.arange(len(key)))


def _groups(key: np.ndarray):
    """Rows grouped by a non-negative integer key: yields (key, rows) for every key > 0 that occurs."""
    if len(key) and key.max() < 2**15:
        key = key.astype(np.int16)  # a radix sort
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    for rows in np.split(order, bounds):
        if len(rows) and key[rows[0]] > 0:
            yield int(key[rows[0]]), rows


class _RegionTable:
    """The sides of planar regions, for the nearest side of the region that holds a point.

    Region r has the sides ``ptr[r]:ptr[r + 1]``. Each side is a segment `ab`
    (x0, y0, x1, y1) on the line n · x = o (n a unit normal, the region on the side n · x ≥ o),
    and has the index of that segment in the set Q (-1 for a side that is not
    part of Q, such as the domain's boundary).

    A `fast` region is convex and bounded by segments of Q alone. From a point
    inside it, the nearest point of its boundary is the foot on the nearest side's
    line, so the distance is min(n · x − o), and the point is inside exactly when
    that is ≥ 0: one product per side. Other regions take the distance to each
    segment, and are tested by their half-planes (`crossing` False: the regions are
    convex) or by crossing number (a point on a side may go either way).
    """

    def __init__(self, ptr: np.ndarray, seg: np.ndarray, ab: np.ndarray, normal: np.ndarray, offset: np.ndarray,
                 fast: np.ndarray, *, crossing: bool):
        self.ptr, self.fast, self.crossing = ptr, fast.astype(np.int64), crossing
        self.count = np.diff(ptr)
        # one more side past the end, a blank that pads rows of regions with fewer sides: it is
        # never nearest (infinite distance and half-plane value), never crossed, always "inside"
        pad = lambda a, v: np.append(np.asarray(a, dtype=float), v)  # noqa: E731
        self.blank = len(seg)
        self.seg = np.append(seg, -1)
        self.nx, self.ny, self.o = pad(normal[:, 0], 0.0), pad(normal[:, 1], 0.0), pad(offset, -np.inf)
        self.ax, self.ay, self.bx, self.by = (pad(ab[:, j], 0.0) for j in range(4))
        self.dx, self.dy = self.bx - self.ax, self.by - self.ay
        L2 = self.dx * self.dx + self.dy * self.dy
        self.inv_L2 = np.where(L2 > 0, 1.0 / np.where(L2 > 0, L2, 1.0), 0.0)
        self.penalty = np.where(self.seg >= 0, 0.0, np.inf)  # a side that is not part of Q is never nearest

    def scan(self, x: np.ndarray, region: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points x (M, 2) and their regions (-1: none): whether each region holds its point, the nearest
        segment of Q among its sides (-1: none) and the distance to it."""
        inside = np.zeros(len(x), dtype=bool)
        seg = np.full(len(x), -1, dtype=np.int64)
        dist = np.full(len(x), np.inf)
        r = np.maximum(region, 0)
        count = np.where(region >= 0, self.count[r], 0)
        # rows grouped by fast and by their side count rounded up to a power of two: a few
        # vectorised passes whatever the mix of counts, padded with the blank side (at most 2x the work)
        width = np.where(count > 0, 1 << np.ceil(np.log2(np.maximum(count, 1))).astype(np.int64), 0)
        for key, rows in _groups(2 * width + self.fast[r]):
            c, fast = key >> 1, key & 1
            if c == 0:
                continue
            k = np.arange(c)
            flat = np.where(k < count[rows][:, None], self.ptr[r[rows]][:, None] + k, self.blank)
            px, py = x[rows, 0][:, None], x[rows, 1][:, None]
            pick = np.arange(len(rows))
            h = px * self.nx[flat] + py * self.ny[flat] - self.o[flat]
            if fast:
                k = h.argmin(axis=1)
                hk = h[pick, k]
                inside[rows] = hk >= 0
                dist[rows] = np.maximum(hk, 0.0)
            else:
                ax, ay, dx, dy = self.ax[flat], self.ay[flat], self.dx[flat], self.dy[flat]
                ux, uy = px - ax, py - ay
                t = np.clip((ux * dx + uy * dy) * self.inv_L2[flat], 0.0, 1.0)
                ux -= t * dx
                uy -= t * dy
                d2 = ux * ux + uy * uy + self.penalty[flat]
                k = d2.argmin(axis=1)
                dist[rows] = np.sqrt(d2[pick, k])
                if self.crossing:
                    by = self.by[flat]
                    straddle = (ay > py) != (by > py)
                    with np.errstate(divide="ignore", invalid="ignore"):
                        xcross = ax + (py - ay) * dx / dy
                    inside[rows] = np.count_nonzero(straddle & (px < xcross), axis=1) % 2 == 1
                else:
                    inside[rows] = (h >= 0).all(axis=1)
            seg[rows] = self.seg[flat[pick, k]]
        return inside, seg, dist


class _NearestInRegions:
    """Exact nearest segment of Q, from the sides of the region that holds each point.

    Correct when every segment from a point of a region to Q leaves the region
    through one of its sides that is part of Q (a convex domain). A point's
    region is looked for among its hints, (M, k) region indices (-1: none), in
    order: a hint holds the point when the scan of its sides says so, which costs
    about what the distances cost. With `sites` (Voronoi regions: region i holds
    the points nearest to site i) only the hint with the nearest site is tried,
    for it is the region holding the point if any hint is. Points that no hint
    holds are placed by ``locate(points, hints)`` (which may skip the hints tried),
    and points whose region has no segment of Q fall back to :class:`_NearestSegment`.
    """

    def __init__(self, Q: np.ndarray, table: _RegionTable, locate, sites: np.ndarray | None = None):
        self.Q, self.table, self._locate = Q, table, locate
        self.sites = None if sites is None else (sites[:, 0].copy(), sites[:, 1].copy())

    @cached_property
    def _global(self) -> _NearestSegment:
        return _NearestSegment(self.Q)

    def hints(self, r0: np.ndarray, r1: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """(M, 2, k) hints for points of intervals, near end 0 and near end 1, from the regions found at the ends
        and the two cells (or centroids) the interval's segment separates.

        With sites, the order does not matter. Otherwise: first the region of
        both ends when it is the same (a convex region then holds the whole
        interval), then the two cells, then the regions at the nearer and at the
        farther end, each only once.
        """
        if self.sites is not None:
            h = np.column_stack([r0, r1, cells])
            return np.stack([h, h], axis=1)
        same = np.where(r0 == r1, r0, -1)
        return np.stack([_distinct(same, cells[:, 0], cells[:, 1], near, far) for near, far in ((r0, r1), (r1, r0))],
                        axis=1)

    def __call__(self, x: np.ndarray, hints: np.ndarray | None = None):
        """Nearest segment index, exact distance and region (-1: none found) of each point of x (M, 2)."""
        seg = np.full(len(x), -1, dtype=np.int64)
        dist = np.full(len(x), np.inf)
        region = np.full(len(x), -1, dtype=np.int64)
        todo = np.arange(len(x))
        if hints is not None and self.sites is not None:
            h = np.maximum(hints, 0)
            d2 = (self.sites[0][h] - x[:, 0, None]) ** 2 + (self.sites[1][h] - x[:, 1, None]) ** 2
            d2[hints < 0] = np.inf
            hints = hints[np.arange(len(x)), d2.argmin(axis=1)][:, None]
        for h in () if hints is None else hints.T:
            sel = todo[h[todo] >= 0]
            if len(sel):
                inside, s, d = self.table.scan(x[sel], h[sel])
                hit = sel[inside]
                seg[hit], dist[hit], region[hit] = s[inside], d[inside], h[hit]
                todo = todo[region[todo] < 0]
            if not len(todo):
                break
        if len(todo):
            r = self._locate(x[todo], None if hints is None else hints[todo])
            _, seg[todo], dist[todo] = self.table.scan(x[todo], r)
            region[todo] = r
        lost = seg < 0
        if lost.any():
            seg[lost], dist[lost], _ = self._global(x[lost])
        return seg, dist, region


class _CellLocator:
    """Which cell holds each point: the cells of its nearest centroids, the first one's neighbours, then an R-tree.

    In a mosaic near the Voronoi diagram of its centroids, the cell of one of a
    point's few nearest centroids nearly always holds it.
    """

    def __init__(self, table: _RegionTable, tree: cKDTree, mosaic: Mosaic, x: np.ndarray):
        self.table, self.tree, self.mosaic, self.x = table, tree, mosaic, x

    @cached_property
    def _rtree(self) -> shapely.STRtree:
        m = self.mosaic
        ring_of = np.repeat(np.arange(m.n_cells), np.diff(m.cell_offsets))
        return shapely.STRtree(shapely.polygons(shapely.linearrings(self.x[m.cell_nodes], indices=ring_of)))

    def _first_holding(self, pts: np.ndarray, cand: np.ndarray) -> np.ndarray:
        """The first of the candidate cells (M, k) that holds each point, or -1."""
        row = np.repeat(np.arange(len(pts)), cand.shape[1])
        hit = self.table.scan(pts[row], cand.ravel())[0].reshape(cand.shape)
        return np.where(hit.any(axis=1), cand[np.arange(len(pts)), hit.argmax(axis=1)], -1)

    def __call__(self, pts: np.ndarray, tried: np.ndarray | None = None) -> np.ndarray:
        """The cell that holds each point (-1: none); cells in `tried` (M, k), already found not to, are skipped."""
        cell = np.full(len(pts), -1, dtype=np.int64)
        k = min(8, self.tree.n)
        _, guess = self.tree.query(pts, k=k, workers=_workers(len(pts)))
        guess = guess.reshape(len(pts), k)
        todo = np.arange(len(pts))
        if tried is None:
            tried = np.full((len(pts), 0), -1)
        for g in guess.T:
            test = todo[(tried[todo] != g[todo, None]).all(axis=1)]
            ok = self.table.scan(pts[test], g[test])[0]
            cell[test[ok]] = g[test][ok]
            todo = todo[cell[todo] < 0]
            if not len(todo):
                return cell
        # the neighbours of the nearest centroid's cell, the cells of the next nearest centroids
        adj = self.mosaic.cell_adjacency
        first = guess[todo, 0]
        cnt = np.diff(adj.indptr)[first]
        row = np.repeat(todo, cnt)
        local = np.arange(len(row)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        cand = adj.indices[np.repeat(adj.indptr[first], cnt) + local]
        hit = self.table.scan(pts[row], cand)[0]
        cell[row[hit]] = cand[hit]
        todo = todo[cell[todo] < 0]
        if len(todo) and self.tree.n > k:
            _, more = self.tree.query(pts[todo], k=min(64, self.tree.n))
            cell[todo] = self._first_holding(pts[todo], more[:, k:])
            todo = todo[cell[todo] < 0]
        if len(todo):
            pt, poly = self._rtree.query(shapely.points(pts[todo]), predicate="intersects")
            first = np.unique(pt, return_index=True)[1]
            cell[todo[pt[first]]] = poly[first]
        return cell


# ---------------------------------------------------------------------------
# supremum and mean of the distance along segments


@dataclass(frozen=True)
class _Net:
    """Segments that share end points: ``segs == points[ends]``.

    `cells` (S, 2) are the two cells (or centroids) each segment separates, and
    `point_cells` (P, 3) cells likely to hold each point (-1: none): hints for the
    region searches.
    """

    segs: np.ndarray
    cells: np.ndarray
    ends: np.ndarray
    points: np.ndarray
    point_cells: np.ndarray


def _at_ends(net: _Net, nearest, known=None):
    """The nearest segment, distance and region at each distinct end point of the net, queried once each.

    `known`, optional, is ``(ids, seg, dist, region)`` already computed for some points.
    Returns ``(points, seg, dist, region, index)``, the first four for the distinct
    end points in the order of their ids, `index` (S, 2) mapping each segment end to them.
    """
    used = np.zeros(len(net.points), dtype=bool)
    used[net.ends] = True
    seg = np.full(len(net.points), -1, dtype=np.int64)
    dist = np.full(len(net.points), np.nan)
    region = np.full(len(net.points), -1, dtype=np.int64)
    todo = used.copy()
    if known is not None:
        ids, seg[ids], dist[ids], region[ids] = known
        todo[ids] = False
    todo = np.flatnonzero(todo)
    seg[todo], dist[todo], region[todo] = nearest(net.points[todo], net.point_cells[todo])
    ids = np.flatnonzero(used)
    return net.points[ids], seg[ids], dist[ids], region[ids], (np.cumsum(used) - 1)[net.ends]


def _ends_by_coordinates(P: np.ndarray, nearest):
    """:func:`_at_ends` for plain segments: ends with equal coordinates are queried once."""
    points, inverse = _unique_rows(P.reshape(-1, 2))
    seg, dist, region = nearest(points)
    return points, seg, dist, region, inverse.reshape(-1, 2)


def _distinct(*columns: np.ndarray) -> np.ndarray:
    """Hints (M, k) from columns of region indices, each repeat of an earlier column in its row set to -1."""
    columns = [np.array(c, dtype=np.int64) for c in columns]
    for j in range(1, len(columns)):
        for i in range(j):
            columns[j][columns[i] == columns[j]] = -1
    return np.column_stack(columns)


def _directed_sup(P: np.ndarray, nearest, tol: float, ends, cells: np.ndarray | None = None):
    """sup over the segments P of the distance to the segments ``nearest.Q``, within `tol`.

    Distances from points to Q are exact. The sup along each segment of P is
    bounded from above on every interval of it: by the 1-Lipschitz bound
    (f0 + f1 + h) / 2, and by the distance to either end's nearest segment of
    Q, which is convex along the interval so its maximum is at an end.
    Intervals whose bound exceeds the best value found plus `tol` are cut into
    four until none does.

    `ends` is :func:`_at_ends` of the segments: their end points, queried once each.
    `cells` (S, 2), optional, are the cells each segment separates: with the
    regions found at an interval's ends, the hints for the points cut from it.

    Returns (value, error_bound, point_on_P, nearest_point_on_Q).
    """
    Q = nearest.Q
    Q4 = Q.reshape(-1, 4)  # x0, y0, x1, y1: one gather per bound
    points, qe, fe, re, index = ends
    p0, p1 = P[:, 0], P[:, 1]
    q0, f0, r0 = qe[index[:, 0]], fe[index[:, 0]], re[index[:, 0]]
    q1, f1, r1 = qe[index[:, 1]], fe[index[:, 1]], re[index[:, 1]]
    si = np.arange(len(P))
    if cells is None:
        cells = np.full((len(P), 2), -1)
    k = int(np.argmax(fe))
    best, best_point = float(fe[k]), points[k]
    final_bound = best
    split = np.array([0.25, 0.5, 0.75])  # each refinement cuts an interval in four: fewer rounds
    for _ in range(64):
        h = np.hypot(*(p1 - p0).T)
        lip = 0.5 * (f0 + f1 + h)
        via0 = np.maximum(f0, point_segment_distance(p1, Q4[q0]))
        via1 = np.maximum(f1, point_segment_distance(p0, Q4[q1]))
        upper = np.minimum(lip, np.minimum(via0, via1))
        active = upper > best + tol
        if (~active).any():
            final_bound = max(final_bound, float(upper[~active].max()))
        if not active.any():
            break
        p0, p1, q0, q1, f0, f1, r0, r1, si = (v[active] for v in (p0, p1, q0, q1, f0, f1, r0, r1, si))
        n = len(p0)
        pm = (p0[:, None, :] + split[None, :, None] * (p1 - p0)[:, None, :]).reshape(-1, 2)
        hints = nearest.hints(r0, r1, cells[si])
        if hints is not None:
            hints = hints[:, [0, 0, 1]].reshape(3 * n, -1)  # the middle point takes end 0's order
        qm, fm, rm = nearest(pm, hints)
        if fm.max() > best:
            k = int(np.argmax(fm))
            best, best_point = float(fm[k]), pm[k]
        pts = np.concatenate([p0[:, None], pm.reshape(n, 3, 2), p1[:, None]], axis=1)  # (n, 5, 2)
        qs = np.column_stack([q0, qm.reshape(n, 3), q1])
        fs = np.column_stack([f0, fm.reshape(n, 3), f1])
        rs = np.column_stack([r0, rm.reshape(n, 3), r1])
        p0, p1 = pts[:, :-1].reshape(-1, 2), pts[:, 1:].reshape(-1, 2)
        q0, q1 = qs[:, :-1].ravel(), qs[:, 1:].ravel()
        f0, f1 = fs[:, :-1].ravel(), fs[:, 1:].ravel()
        r0, r1 = rs[:, :-1].ravel(), rs[:, 1:].ravel()
        si = np.repeat(si, 4)
    qb, _, _ = nearest(np.asarray(best_point, dtype=float)[None, :])
    a, b = Q[qb[0], 0], Q[qb[0], 1]
    ab = b - a
    t = np.clip(np.dot(best_point - a, ab) / max(np.dot(ab, ab), 1e-300), 0, 1)
    return float(best), float(max(final_bound - best, 0.0)), best_point, a + t * ab


def _segment_integrals(P: np.ndarray, nearest, spacing: float, f_ends: np.ndarray, r_ends: np.ndarray,
                       cells: np.ndarray) -> np.ndarray:
    """(S,) ∫ d(x, Q) dx along each segment of P: Simpson's rule on pieces at most `spacing` long.

    `f_ends` and `r_ends` (S, 2) are the distances and regions at the segments'
    ends, `cells` (S, 2) the cells each segment separates (for the hints).
    """
    hints = nearest.hints(r_ends[:, 0], r_ends[:, 1], cells)
    length = np.hypot(*(P[:, 1] - P[:, 0]).T)
    n = np.maximum(1, np.ceil(length / spacing).astype(np.int64))
    seg = np.repeat(np.arange(len(P)), n)
    k = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
    step = (P[seg, 1] - P[seg, 0]) / n[seg, None]
    a = P[seg, 0] + k[:, None] * step
    last = k + 1 == n[seg]
    b = np.where(last[:, None], P[seg, 1], a + step)
    first_half = (2 * k + 1 < n[seg]).astype(np.int64)  # the piece's midpoint is nearer the segment's first end
    inner = k > 0  # a piece starts where the previous one ends: query each such point once
    fa = f_ends[seg, 0].copy()
    fa[inner] = nearest(a[inner], None if hints is None else hints[seg[inner], 1 - first_half[inner]])[1]
    fb = np.where(last, f_ends[seg, 1], np.roll(fa, -1))
    fm = nearest(0.5 * (a + b), None if hints is None else hints[seg, 1 - first_half])[1]
    simpson = (length[seg] / n[seg]) * (fa + 4.0 * fm + fb) / 6.0
    return np.bincount(seg, weights=simpson, minlength=len(P))


def _sample(n: int, max_segments: int, rng: np.random.Generator) -> np.ndarray | None:
    """A uniform random sample of `max_segments` of `n` segments, or None (all of them) if n ≤ max_segments."""
    return None if n <= max_segments else rng.choice(n, size=max_segments, replace=False)


def _set_integral(P: np.ndarray, nearest, spacing: float, f_ends: np.ndarray, r_ends: np.ndarray, cells: np.ndarray,
                  pick: np.ndarray | None) -> tuple[float, float, float]:
    """∫ d(x, Q) dx over the segments P, the variance of that estimate, and P's total length.

    With `pick` (:func:`_sample`), the integral is estimated from those segments
    and scaled to the whole set, with the variance of that sampling; otherwise
    every segment is integrated (variance 0). The length is always exact.
    `f_ends`, `r_ends` and `cells` are as in :func:`_segment_integrals`.
    """
    N = len(P)
    length = float(np.hypot(*(P[:, 1] - P[:, 0]).T).sum())
    if pick is None:
        return float(_segment_integrals(P, nearest, spacing, f_ends, r_ends, cells).sum()), 0.0, length
    k = len(pick)
    I = _segment_integrals(P[pick], nearest, spacing, f_ends[pick], r_ends[pick], cells[pick])
    return N * float(I.mean()), N**2 * (1 - k / N) * float(I.var(ddof=1)) / k, length


def _one_way(net: _Net, nearest, ends, tol: float, spacing: float, pick: np.ndarray | None):
    """The sup (:func:`_directed_sup`) and the integral (:func:`_set_integral`) of d(·, nearest.Q) over the net."""
    sup = _directed_sup(net.segs, nearest, tol, ends, net.cells)
    return sup, _set_integral(net.segs, nearest, spacing, ends[2][ends[4]], ends[3][ends[4]], net.cells, pick)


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
    to_B, to_A = _NearestSegment(B), _NearestSegment(A)
    dab, eab, _, _ = _directed_sup(A, to_B, tol, _ends_by_coordinates(A, to_B))
    dba, eba, _, _ = _directed_sup(B, to_A, tol, _ends_by_coordinates(B, to_A))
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


def _voronoi_segments(c: np.ndarray, domain, reach: float, convex: bool) -> tuple[_Net, np.ndarray, np.ndarray]:
    """Voronoi edges of the points c, clipped to the domain, and which regions lie inside the domain.

    From the Delaunay triangulation: an inner Delaunay edge gives the segment
    between its two triangles' circumcentres, a hull edge the ray from its
    triangle's circumcentre along its outward normal (cut at `reach`). A triangle
    whose circumcentre lies farther than `reach` from the origin is flat (nearly
    collinear points on the hull) and counts as outside. Zero-length edges (four
    or more cocircular points) are dropped.

    Returns the edges as a net (`cells`: the two points each separates; the
    points: the circumcentres, hinted with their triangle's three points, then
    the new end points), `closed` (N,): whether region i has edges and none
    of them is a ray or was cut by the domain's boundary, and which points were
    made by that cut (they lie on the domain's boundary).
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
    ends, pairs, ray_ends = [], [], []
    n_points = len(cc)
    for k in range(3):
        nb = tri.neighbors[:, k]  # the triangle across the edge opposite vertex k
        i, j = s[:, (k + 1) % 3], s[:, (k + 2) % 3]
        outside = (nb < 0) | flat[nb]
        inner = ~outside & (nb > own) & ~flat
        ends.append(np.column_stack([own[inner], nb[inner]]))
        pairs.append(np.column_stack([i[inner], j[inner]]))
        hull = outside & ~flat
        if hull.any():
            e = c[j[hull]] - c[i[hull]]
            normal = np.column_stack([e[:, 1], -e[:, 0]])
            away = ((c[i[hull]] - c[s[hull, k]]) * normal).sum(1) < 0  # point away from the third vertex
            normal[away] *= -1
            normal /= np.hypot(*normal.T)[:, None]
            start = cc[hull]
            ray_ends.append(start + normal * (reach + np.hypot(*start.T))[:, None])
            ends.append(np.column_stack([own[hull], n_points + np.arange(len(start))]))
            pairs.append(np.column_stack([i[hull], j[hull]]))
            n_points += len(start)
    ends, pairs = np.concatenate(ends), np.concatenate(pairs)
    points = np.concatenate([cc, *ray_ends])
    ray = ends[:, 1] >= len(cc)
    point_cells = np.concatenate([s, np.column_stack([pairs[ray], np.full(int(ray.sum()), -1)])])  # rays in order
    segs = points[ends]
    finite = np.isfinite(segs).all(axis=(1, 2))
    keep = finite & (np.hypot(*(segs[:, 1] - segs[:, 0]).T) > 1e-12)
    net, cut_cells = _clip_to_domain(_Net(segs[keep], pairs[keep], ends[keep], points, point_cells), domain, convex)
    closed = np.bincount(net.cells.ravel(), minlength=len(c)) > 0
    closed[pairs[~finite | ray].ravel()] = False
    closed[cut_cells.ravel()] = False
    return net, closed, np.arange(len(net.points)) >= len(points)


def _clip_to_domain(net: _Net, domain, convex: bool) -> tuple[_Net, np.ndarray]:
    """The segments of the net clipped to the domain (boundary included), and the cells of those that were cut.

    Segments inside are kept as they are, then come the pieces of the others,
    each with its segment's cells; the pieces' new end points are appended to the points.
    """
    segs, ends = net.segs, net.ends
    if convex:
        inside = shapely.intersects_xy(domain, net.points[:, 0], net.points[:, 1])
        cut = ~inside[ends].all(axis=1)
    else:
        cut = ~shapely.covers(domain, shapely.linestrings(segs))
    keep = [(segs[~cut], net.cells[~cut], ends[~cut])]
    points, point_cells = [net.points], [net.point_cells]
    if cut.any():
        parts, index = shapely.get_parts(shapely.intersection(shapely.linestrings(segs[cut]), domain),
                                         return_index=True)
        lines = shapely.get_type_id(parts) == 1
        parts, index = parts[lines], index[lines]
        coords, which = shapely.get_coordinates(parts, return_index=True)
        same = which[1:] == which[:-1]
        pieces = np.stack([coords[:-1][same], coords[1:][same]], axis=1)
        of = np.flatnonzero(cut)[index[which[:-1][same]]]
        keep.append(_with_new_points(pieces, of, net, len(net.points), points, point_cells)[:3])
    segs, cells, ends = (np.concatenate(v) for v in zip(*keep))
    ok = np.hypot(*(segs[:, 1] - segs[:, 0]).T) > 1e-12
    return _Net(segs[ok], cells[ok], ends[ok], np.concatenate(points), np.concatenate(point_cells)), net.cells[cut]


def _with_new_points(pieces: np.ndarray, of: np.ndarray, net: _Net, first_id: int, points: list, point_cells: list):
    """Pieces of the net's segments `of`, as (segs, cells, ends, new): an end that is its segment's own end keeps
    its point, any other becomes a new point (appended to `points`, hinted with the segment's two cells); `new`
    is (piece, end) of the new points, in order."""
    ends = np.empty((len(pieces), 2), dtype=np.int64)
    new = np.ones((len(pieces), 2), dtype=bool)
    for side in (0, 1):
        for orig in (0, 1):
            same = (pieces[:, side] == net.segs[of, orig]).all(axis=1) & new[:, side]
            ends[same, side] = net.ends[of[same], orig]
            new[same, side] = False
    rows, side = np.nonzero(new)
    ends[rows, side] = first_id + np.arange(len(rows))
    points.append(pieces[rows, side])
    point_cells.append(np.column_stack([net.cells[of[rows]], np.full(len(rows), -1)]))
    return pieces, net.cells[of], ends, (rows, side)


def _may_meet(P: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Whether each segment of P may meet one of the segments E: False only where it cannot (a test on a grid).

    E is cut into pieces at most half a grid step long, each marking the bins its
    bounding box overlaps (widened by a hair against rounding). A segment of P whose
    ends lie in the same or adjacent bins can meet E only in one of the (up to four)
    bins of its ends; one whose ends lie farther apart may always.
    """
    lo, hi = E.min(axis=(0, 1)), E.max(axis=(0, 1))
    length = np.hypot(*(P[:, 1] - P[:, 0]).T)
    # bins about twice a typical segment of P, at most about four per segment
    g = max(2.0 * float(np.median(length)), float(np.sqrt(np.prod(hi - lo) / (4 * len(P) + 16))),
            1e-9 * float(np.max(hi - lo)), 1e-300)
    origin = lo - g
    shape = np.floor((hi - origin) / g).astype(np.int64) + 2
    grid = np.zeros(shape, dtype=bool)
    n = np.maximum(1, np.ceil(2 * np.hypot(*(E[:, 1] - E[:, 0]).T) / g).astype(np.int64))
    seg = np.repeat(np.arange(len(E)), n)
    k = (np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n))[:, None]
    a = E[seg, 0] + (k / n[seg, None]) * (E[seg, 1] - E[seg, 0])
    b = E[seg, 0] + ((k + 1) / n[seg, None]) * (E[seg, 1] - E[seg, 0])
    first = np.floor((np.minimum(a, b) - origin) / g - 1e-6).astype(np.int64)
    last = np.floor((np.maximum(a, b) - origin) / g + 1e-6).astype(np.int64)
    for di in range(3):
        for dj in range(3):
            i, j = first[:, 0] + di, first[:, 1] + dj
            ok = (i <= last[:, 0]) & (j <= last[:, 1])
            grid[i[ok], j[ok]] = True
    bins = np.floor((P - origin) / g)  # (S, 2 ends, 2 axes)
    far = (np.abs(bins[:, 1] - bins[:, 0]) > 1).any(axis=1)
    bins = np.clip(bins, 0, shape - 1).astype(np.int64)
    (i0, j0), (i1, j1) = bins[:, 0].T, bins[:, 1].T
    return far | grid[i0, j0] | grid[i0, j1] | grid[i1, j0] | grid[i1, j1]


def _clip_to_window(net: _Net, point_in: np.ndarray, boundary: np.ndarray, in_window) -> tuple[_Net, np.ndarray]:
    """The parts of the net's segments inside the window (boundary included).

    `point_in` (P,) tells whether each point of the net lies in the window,
    `boundary` (M, 2, 2) are the window's boundary edges and ``in_window(points,
    hints)`` tells whether points lie in it. A segment that does not meet the
    boundary lies inside or outside whole, as its ends do. One that does is cut
    at its crossings with the boundary edges it meets, and its pieces between them
    are kept where they run along a boundary edge or their midpoint is inside.
    The order is that of shapely's clipping: segments kept whole, then those that
    meet the boundary without leaving the window, then the pieces of the others,
    by segment and along each. Also returns, for each new point (a piece's end
    that is not its segment's), the boundary edge it lies on.
    """
    segs = net.segs
    hit = np.zeros(len(segs), dtype=bool)
    s = e = np.zeros(0, dtype=np.int64)
    cand = np.flatnonzero(_may_meet(segs, boundary)) if len(boundary) else s
    if len(cand):
        j, e = shapely.STRtree(shapely.linestrings(boundary)).query(shapely.linestrings(segs[cand]),
                                                                     predicate="intersects")
        s = cand[j]
        hit[s] = True
    whole = point_in[net.ends].all(axis=1) & ~hit
    # where each boundary edge met crosses the segment, or the stretch of it that the edge runs along
    p0, d = segs[s, 0], segs[s, 1] - segs[s, 0]
    L2 = (d * d).sum(axis=1)
    u0, u1 = boundary[e, 0] - p0, boundary[e, 1] - p0
    t0, t1 = (u0 * d).sum(axis=1) / L2, (u1 * d).sum(axis=1) / L2  # the edge's ends projected on the segment
    h0 = (d[:, 0] * u0[:, 1] - d[:, 1] * u0[:, 0]) / np.sqrt(L2)  # and their signed distances from its line
    h1 = (d[:, 0] * u1[:, 1] - d[:, 1] * u1[:, 0]) / np.sqrt(L2)
    along = (np.abs(h0) <= 1e-9) & (np.abs(h1) <= 1e-9)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(h0 != h1, t0 + (t1 - t0) * h0 / (h0 - h1), t0)
    # events along each segment met: its ends, the crossings, and where it starts (+1) and stops (-1) running
    # along an edge; the pieces between consecutive events
    met = np.flatnonzero(hit)
    ev_s = np.concatenate([met, met, s[~along], s[along], s[along]])
    ev_t = np.clip(np.concatenate([np.zeros(len(met)), np.ones(len(met)), t[~along],
                                   np.minimum(t0, t1)[along], np.maximum(t0, t1)[along]]), 0.0, 1.0)
    ev_w = np.concatenate([np.zeros(len(met) * 2 + int((~along).sum()), dtype=np.int64),
                           np.ones(int(along.sum()), dtype=np.int64), -np.ones(int(along.sum()), dtype=np.int64)])
    ev_e = np.concatenate([np.full(2 * len(met), -1), e[~along], e[along], e[along]])
    order = np.lexsort((ev_t, ev_s))
    ev_s, ev_t, ev_e, depth = ev_s[order], ev_t[order], ev_e[order], np.cumsum(ev_w[order])
    i = np.flatnonzero((ev_s[1:] == ev_s[:-1]) & (ev_t[1:] > ev_t[:-1]))
    ps, ta, tb = ev_s[i], ev_t[i], ev_t[i + 1]
    keep = depth[i] > 0
    test = np.flatnonzero(~keep)
    mid = segs[ps[test], 0] + (0.5 * (ta[test] + tb[test]))[:, None] * (segs[ps[test], 1] - segs[ps[test], 0])
    keep[test] = in_window(mid, net.cells[ps[test]])
    # runs of kept pieces: a run from end to end keeps its segment whole
    cont = (ps[1:] == ps[:-1]) & keep[1:] & keep[:-1]
    start, stop = keep & ~np.r_[False, cont], keep & ~np.r_[cont, False]
    rs, ra, rb = ps[start], ta[start], tb[stop]
    edge = np.column_stack([ev_e[i[start]], ev_e[i[stop] + 1]])  # the boundary edges where runs start and stop
    full = (ra == 0) & (rb == 1)
    of = rs[~full]
    p0, d = segs[of, 0], segs[of, 1] - segs[of, 0]
    pieces = np.stack([np.where((ra[~full] == 0)[:, None], p0, p0 + ra[~full, None] * d),
                       np.where((rb[~full] == 1)[:, None], segs[of, 1], p0 + rb[~full, None] * d)], axis=1)
    points, point_cells = [net.points], [net.point_cells]
    *cut, (rows, side) = _with_new_points(pieces, of, net, len(net.points), points, point_cells)
    kept = [(segs[whole], net.cells[whole], net.ends[whole]), (segs[rs[full]], net.cells[rs[full]], net.ends[rs[full]])]
    ok = np.hypot(*(cut[0][:, 1] - cut[0][:, 0]).T) > 1e-12
    kept.append(tuple(v[ok] for v in cut))
    segs, cells, ends = (np.concatenate(v) for v in zip(*kept))
    return _Net(segs, cells, ends, np.concatenate(points), np.concatenate(point_cells)), edge[~full][rows, side]


def _voronoi_table(B: _Net, c: np.ndarray, closed: np.ndarray) -> _RegionTable:
    """The Voronoi regions' sides: each edge of B bounds the regions of both centroids it separates.

    A region is on its side of the bisector, n · x ≥ o with n the unit vector from
    the other centroid; a closed region (inside the domain) is fast.
    """
    region, other = B.cells.ravel(), B.cells[:, ::-1].ravel()
    order = _stable_order(region)
    region, other, seg = region[order], other[order], np.repeat(np.arange(len(B.segs)), 2)[order]
    ptr = np.concatenate([[0], np.cumsum(np.bincount(region, minlength=len(c)))])
    ci, ck = c[region], c[other]
    n = ci - ck
    with np.errstate(divide="ignore", invalid="ignore"):
        n /= np.hypot(n[:, 0], n[:, 1])[:, None]
    offset = 0.5 * (n[:, 0] * (ci[:, 0] + ck[:, 0]) + n[:, 1] * (ci[:, 1] + ck[:, 1]))
    bad = np.bincount(region[~np.isfinite(n).all(axis=1)], minlength=len(c)) > 0  # coincident centroids
    return _RegionTable(ptr, seg, B.segs.reshape(-1, 4)[seg], n, offset, closed & ~bad, crossing=False)


def _cell_table(x: np.ndarray, mosaic: Mosaic, crack_id: np.ndarray) -> _RegionTable:
    """The mosaic cells' sides: their ring edges (counter-clockwise), the crack edges among them segments of A.

    A convex cell all of whose sides are crack edges is fast.
    """
    nodes, nxt, offsets = np.asarray(mosaic.cell_nodes), np.asarray(mosaic.ring_next), np.asarray(mosaic.cell_offsets)
    a = x[nodes]
    b = a[nxt]
    seg = crack_id[mosaic.corner_edge]
    e = b - a
    length = np.hypot(*e.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        normal = np.column_stack([-e[:, 1], e[:, 0]]) / length[:, None]  # to the left: inwards
    offset = normal[:, 0] * a[:, 0] + normal[:, 1] * a[:, 1]
    turn = e[:, 0] * e[nxt, 1] - e[:, 1] * e[nxt, 0]  # ≥ 0 at every corner of a convex ring
    fast = np.logical_and.reduceat((turn >= 0) & (seg >= 0) & (length > 0), offsets[:-1])
    return _RegionTable(offsets, seg, np.hstack([a, b]), normal, offset, fast, crossing=True)


def _node_cells(mosaic: Mosaic, k: int = 3) -> np.ndarray:
    """(V, k) up to k cells that hold each node (-1: none)."""
    order, offsets = mosaic.node_corner_order
    count = np.diff(offsets)
    out = np.full((mosaic.n_nodes, k), -1, dtype=np.int64)
    corner_cell = np.asarray(mosaic.corner_cell)
    for j in range(k):
        has = count > j
        out[has, j] = corner_cell[order[offsets[:-1][has] + j]]
    return out
@dataclass(frozen=True)
class _Cracks:
    """A and what the window needs of the mosaic (:func:`_cracks`)."""

    A: _Net  # A ∩ W, with the cells of each crack edge and the cells of each node
    Q: np.ndarray  # (E, 2, 2) every crack edge
    tree: cKDTree  # of the centroids
    cells: _NearestInRegions  # the cell holding a point, and its nearest crack edge
    boundary: np.ndarray  # (M, 2, 2) the window's boundary edges (cracks all)
    boundary_crack: np.ndarray  # (M,) their index in Q
    boundary_cell: np.ndarray  # (M,) their window cell


def _cracks(mosaic: Mosaic, x: np.ndarray, c: np.ndarray, win: np.ndarray) -> _Cracks:
    """A (every crack edge), A ∩ W (those of a window cell), the cells as regions and the window's boundary."""
    ec, e = mosaic.edge_cells, mosaic.edges
    crack = (ec >= 0).all(axis=1)
    Q = x[e[crack]]
    in_win = win[ec[crack]].any(axis=1)
    crack_id = np.full(mosaic.n_edges, -1, dtype=np.int64)
    crack_id[crack] = np.arange(int(crack.sum()))
    tree = cKDTree(c)
    table = _cell_table(x, mosaic, crack_id)
    side = np.where(ec >= 0, win[np.maximum(ec, 0)], False)
    on_boundary = np.flatnonzero(side[:, 0] != side[:, 1])
    return _Cracks(
        A=_Net(Q[in_win], ec[crack][in_win], e[crack][in_win], x, _node_cells(mosaic)),
        Q=Q,
        tree=tree,
        cells=_NearestInRegions(Q, table, _CellLocator(table, tree, mosaic, x)),
        boundary=x[e[on_boundary]],
        boundary_crack=crack_id[on_boundary],
        boundary_cell=ec[on_boundary, np.argmax(side[on_boundary], axis=1)],
    )


def _voronoi_in_window(B_all: _Net, cracks: _Cracks, win: np.ndarray, on_domain_boundary: np.ndarray | None):
    """B ∩ W, and ``(ids, seg, dist, region)``: the crack edge nearest to its points found on the way.

    The cell holding each Voronoi vertex tells whether it is in the window; the
    pieces' new end points lie on the window's boundary edges, at distance 0 from
    A. `on_domain_boundary`, for a convex domain, marks the points on its
    boundary: window cells have no node there, so they do not reach it.
    """
    used = np.zeros(len(B_all.points), dtype=bool)
    used[B_all.ends] = True
    if on_domain_boundary is not None:
        used &= ~on_domain_boundary
    used = np.flatnonzero(used)
    seg, dist, cell = cracks.cells(B_all.points[used], B_all.point_cells[used])
    point_in = np.zeros(len(B_all.points), dtype=bool)
    point_in[used] = (cell >= 0) & win[np.maximum(cell, 0)]

    def in_window(p, hints):
        r = cracks.cells(p, hints)[2]
        return (r >= 0) & win[np.maximum(r, 0)]

    B, edge = _clip_to_window(B_all, point_in, cracks.boundary, in_window)
    new = np.arange(len(B_all.points), len(B.points))
    known = (np.concatenate([used, new]), np.concatenate([seg, cracks.boundary_crack[edge]]),
             np.concatenate([dist, np.zeros(len(new))]), np.concatenate([cell, cracks.boundary_cell[edge]]))
    return B, known


def _cracks_to_voronoi(A: _Net, B_all: _Net, c: np.ndarray, closed: np.ndarray, tree: cKDTree, convex: bool,
                       tol: float, spacing: float, pick: np.ndarray | None):
    """From A ∩ W to B: :func:`_one_way` with d(x, B) from the Voronoi edges of the region of x's nearest centroid
    (a convex domain), else from a k-d tree."""
    if convex:
        to_B = _NearestInRegions(B_all.segs, _voronoi_table(B_all, c, closed),
                                 lambda p, tried: tree.query(p, workers=_workers(len(p)))[1], sites=c)
    else:
        to_B = _NearestSegment(B_all.segs)
    return _one_way(A, to_B, _at_ends(A, to_B), tol, spacing, pick)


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
    origin, scale = interior_frame(mosaic)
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

    reach = 2.0 * float(np.hypot(*np.ptp(shapely.get_coordinates(domain), axis=0)))
    tol, spacing = 0.5 * delta / scale, mean_spacing / scale
    rng = np.random.default_rng(0)  # d_M's samples: A's first, then B's
    # qhull and much of numpy release the GIL: B's triangulation runs on a second thread while A is prepared,
    # then the distances from A to B while B ∩ W and the distances from B to A are worked out on this one
    with ThreadPoolExecutor(max_workers=1) as pool:
        voronoi = pool.submit(_voronoi_segments, c, domain, reach, convex)
        cracks = _cracks(mosaic, x, c, win)
        A = cracks.A
        B_all, closed, on_domain_boundary = voronoi.result()
        if len(A.segs):
            a_to_b = pool.submit(_cracks_to_voronoi, A, B_all, c, closed, cracks.tree, convex,
                                 tol, spacing, _sample(len(A.segs), int(mean_segments), rng))
        B, at_B = _voronoi_in_window(B_all, cracks, win, on_domain_boundary if convex else None)
        if len(A.segs) == 0 or len(B.segs) == 0:
            raise MosaicError(
                "d_H needs a window of interior cells with crack and Voronoi edges in it; use a larger region"
            )
        # d(x, A): the cracks of the cell that holds x, unless the cells overlap (a photo's chord polygons may,
        # a little): a crack edge may then pass inside a cell
        if convex and abs(float(mosaic.cell_areas.sum()) - mosaic.domain.area) <= 1e-9 * mosaic.domain.area:
            to_A = cracks.cells
            B_ends = _at_ends(B, to_A, known=at_B)
        else:
            to_A = _NearestSegment(cracks.Q)
            B_ends = _at_ends(B, to_A)
        (dba, eba, pb, qb), (total_b, var_b, length_b) = _one_way(
            B, to_A, B_ends, tol, spacing, _sample(len(B.segs), int(mean_segments), rng))
        (dab, eab, pa, qa), (total_a, var_a, length_a) = a_to_b.result()
    if dab >= dba:
        d, err, loc = dab, max(eab, dba + eba - dab, 0.0), np.stack([pa, qa])
    else:
        d, err, loc = dba, max(eba, dab + eab - dba, 0.0), np.stack([qb, pb])
    d_m = (total_a + total_b) / (length_a + length_b)
    d_m_se = float(np.sqrt(var_a + var_b)) / (length_a + length_b)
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
        crack_segments=A.segs * scale + origin,
        voronoi_segments=B.segs * scale + origin,
        location=loc * scale + origin,
    )
