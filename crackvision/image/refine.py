"""Sub-pixel refinement: each node moves to where the crack centre lines near it meet.

Near each end of each edge, a straight line is fitted to the medial-axis points
(the mid-points of the pixel sides between the two labels) between 0.75 w + 1 and
half the edge from the node (4 w farther at most where the crack curves: its points
stray from the line by over 0.5 px RMS); each interior node moves to the
least-squares intersection of its lines. At the tip of an acute wedge (two cracks
meeting at a small angle, as at most T-junctions of young mud cracks) the node
moves instead to the intersection of the wedge's two sides, since the third edge's
centre line runs between the two cracks there. Nodes move one by one; what that
breaks is mended by :mod:`crackvision.image.repair`.

The walls of a packing (comb, foam) are straight from junction to junction and
light or dark against fills of any shade: given the photo as `wall_photo`, each
straight wall gets one line, fitted over the whole wall to its centre points
found by fitting a wall profile (:func:`wall_centres`), and both its nodes take it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .junctions import Rings, label_sides

__all__ = ["refine_nodes", "wall_centres", "EdgeFitCache", "STRAIGHT_TURN", "WEDGE_ANGLE", "CURVED_PX", "FIT_WIDTHS",
           "WALL_SHIFT", "WALL_AT_SHIFT"]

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
# A packing wall's centre is looked for at most this many wall widths from the cells' boundary
# (the boundary lies within the wall: it is a watershed line on the wall's ridge) ...
WALL_SHIFT = 0.5
# ... and a wall whose centre points stop at that bound for more than this share of them (the
# profile shows no wall there), or stray from their line by over CURVED_PX RMS, keeps the lines
# of its boundary.
WALL_AT_SHIFT = 0.2
# A wall's line is fitted from this many wall widths from each node: where the wall leaves the
# junction (the junction's own half-width; its profile is a wall's beyond it).
WALL_START = 0.5
# The wall profiles' width (in wall widths w) and edge blur (pixels, beyond the smoothing at w/4)
# are the scene's: the pair of these that fits its profiles best.
WALL_WIDTHS = (0.6, 0.8, 1.0, 1.25, 1.6)
WALL_BLURS = (1.0 / np.sqrt(12.0), 0.5, 0.7, 1.0, 1.4)
# The nodes' localisation error is told only from at least this many nodes placed by three lines or more.
MIN_OVERDETERMINED = 10


@dataclass(frozen=True, eq=False)
class _Edges:
    """The interior edges of the rings, each once, with their centre-line points.

    ``ea``, ``eb`` (E,) end nodes; ``elen`` (E,) chord lengths in pixels; ``points``
    (P, 2) the mid-points of the pixel sides between the edge's two labels and
    ``point_edge`` (P,) the edge of each.
    """

    ea: np.ndarray
    eb: np.ndarray
    elen: np.ndarray
    point_edge: np.ndarray
    points: np.ndarray


class EdgeFitCache:
    """The lines fitted at edge ends, kept for the next refinement of a similar label image.

    The pipeline builds a photo's mosaic more than once (after removing texture edges,
    for the primary network): most edges are the same from one build to the next. An
    edge whose centre-line points and end positions are exactly those of an edge
    fitted before (with the same crack width and photo) takes that edge's two end
    lines instead of fitting them again: the result is the same as fitting them. The
    photo smoothed for the profiles is kept as well.

    Examples
    --------
    >>> from crackvision.image.junctions import label_graph
    >>> lab = np.ones((40, 40), np.int32); lab[:, 20:] = 2; lab[20:, :] = 3
    >>> g = label_graph(lab)
    >>> cache = EdgeFitCache()
    >>> a, _, _ = refine_nodes(g.pos, g.rings, g.node_sets, g.labels, crack_width=2.0, movable=g.node_kind == 0,
    ...                        cache=cache)
    >>> b, _, _ = refine_nodes(g.pos, g.rings, g.node_sets, g.labels, crack_width=2.0, movable=g.node_kind == 0,
    ...                        cache=cache)
    >>> bool((a == b).all()), cache.hits, cache.misses
    (True, 3, 3)
    """

    def __init__(self):
        self._key = None        # (crack width, id of the photo) the fits hold for
        self._grey = None       # the photo (kept alive, so that its id stays its own)
        self._blurred = None
        self._fits: dict[bytes, np.ndarray] = {}
        self.hits = 0
        self.misses = 0

    def _use(self, w: float, grey) -> None:
        """Forget everything when the crack width or the photo is not the one the fits were made for."""
        key = (w, None if grey is None else id(grey))
        if key != self._key:
            self._key, self._grey, self._blurred, self._fits = key, grey, None, {}

    def blurred(self, grey, w: float):
        """`grey` smoothed at a quarter crack width (float32), computed once."""
        self._use(w, grey)
        if self._blurred is None:
            self._blurred = _profile_image(grey, w)
        return self._blurred


def _profile_image(grey, w: float) -> np.ndarray:
    """The photo smoothed at a quarter crack width: the image the crack profiles are read from."""
    return cv2.GaussianBlur(np.asarray(grey, np.float32), (0, 0), max(0.5, w / 4.0))


@dataclass(frozen=True, eq=False)
class _Fits:
    """The lines fitted at the edge ends, with the edges and node positions they were fitted for.

    ``lines`` holds, for the ends at ``ea`` and then at ``eb``, a tuple (node (L,), edge
    (L,), unit normal (L, 2), centre (L, 2)); ``d0`` is the start of the fit window
    from the node and ``w`` the crack width, pixels.
    """

    pos: np.ndarray
    edges: _Edges
    lines: list
    d0: float
    w: float


class _NormalEquations:
    """The least-squares intersection of each node's lines: Σ n nᵀ x = Σ n (n · c).

    ``A`` (V, 2, 2) and ``b`` (V, 2) sum over each node's lines (unit normal n through
    the point c); ``cc`` (V,) sums (n · c)², so that the squared distances of a point
    from a node's lines sum to xᵀAx − 2bᵀx + cc; ``count`` (V,) is how many lines a node has.
    """

    def __init__(self, n_nodes: int):
        self.A = np.zeros((n_nodes, 2, 2))
        self.b = np.zeros((n_nodes, 2))
        self.cc = np.zeros(n_nodes)
        self.count = np.zeros(n_nodes, np.int64)

    def add(self, u, nn, c) -> None:
        """Add the lines (unit normals `nn`, points `c`) to nodes `u`."""
        nc = (nn * c).sum(axis=1)
        np.add.at(self.A, u, nn[:, :, None] * nn[:, None, :])
        np.add.at(self.b, u, nn * nc[:, None])
        np.add.at(self.cc, u, nc * nc)
        np.add.at(self.count, u, 1)

    def swap(self, changes) -> None:
        """Apply (node, old line or None, normal, centre) changes: the old line out (or one line more), the new in."""
        for x, old, n, c in changes:
            if old is not None:
                nc = float(np.dot(old[0], old[1]))
                self.A[x] -= np.outer(old[0], old[0])
                self.b[x] -= old[0] * nc
                self.cc[x] -= nc * nc
            else:
                self.count[x] += 1
            nc = float(np.dot(n, c))
            self.A[x] += np.outer(n, n)
            self.b[x] += n * nc
            self.cc[x] += nc * nc

    def unplaced(self) -> np.ndarray:
        """(V,) nodes their lines cannot place: fewer than two, or (nearly) parallel ones only."""
        return (self.count < 2) | _parallel(self.A)

    def solve(self, movable) -> tuple[np.ndarray, np.ndarray]:
        """The movable nodes that two non-parallel lines place, and their intersection points."""
        cand = np.flatnonzero((self.count >= 2) & movable)
        cand = cand[~_parallel(self.A[cand])]
        M, b = self.A[cand], self.b[cand]
        det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
        q = np.column_stack([M[:, 1, 1] * b[:, 0] - M[:, 0, 1] * b[:, 1],
                             M[:, 0, 0] * b[:, 1] - M[:, 1, 0] * b[:, 0]]) / det[:, None]
        return cand, q

    def localisation(self, nodes: np.ndarray, q: np.ndarray) -> float:
        """The nodes' localisation error per axis (pixels) from how far their lines miss them; NaN if untold.

        A node placed by k ≥ 3 lines has k − 2 degrees of freedom left: the squared
        distances of its lines from it, pooled over all such `nodes` (placed at `q`),
        give the variance s² of a line's offset, and a node's covariance is
        s² (Σ n nᵀ)⁻¹. The error per axis is √(s² tr((Σ n nᵀ)⁻¹) / 2) at the median
        node. NaN when fewer than MIN_OVERDETERMINED nodes have three lines or more.
        """
        k = self.count[nodes]
        over = k >= 3
        if over.sum() < MIN_OVERDETERMINED:
            return float("nan")
        A, b, cc = self.A[nodes[over]], self.b[nodes[over]], self.cc[nodes[over]]
        x = q[over]
        miss = np.einsum("ni,nij,nj->n", x, A, x) - 2.0 * (b * x).sum(axis=1) + cc
        s2 = float(np.maximum(miss, 0.0).sum() / (k[over] - 2).sum())
        det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
        tr_inv = (A[:, 0, 0] + A[:, 1, 1]) / det
        return float(np.sqrt(s2 * np.median(tr_inv) / 2.0))


def refine_nodes(pos: np.ndarray, rings: Rings, node_sets, labels: np.ndarray, *, crack_width: float,
                 movable: np.ndarray, grey: np.ndarray | None = None,
                 cache: EdgeFitCache | None = None, sides: tuple | None = None,
                 wall_photo: np.ndarray | None = None) -> tuple[np.ndarray, int, float]:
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

    Parameters
    ----------
    pos : (V, 2) float
        Node positions (x, y), pixels.
    rings : Rings
    node_sets : list of frozenset
        The labels around each node.
    labels : (H, W) int
    crack_width : float
        w, pixels.
    movable : (V,) bool
        The nodes that may move (not on the frame or the ROI edge).
    grey : (H, W) float, optional
        The photo with cracks dark.
    cache : EdgeFitCache, optional
        Lines fitted in an earlier call (same `crack_width` and `grey`) for edges that
        are unchanged are taken from it, and this call's lines are added to it.
    sides : tuple, optional
        ``label_sides(labels)`` (:func:`~crackvision.image.junctions.label_sides`), when the caller has it.
    wall_photo : (H, W) float, optional
        The photo of a packing of walled cells (walls light or dark), instead of
        `grey`: each straight wall (its boundary points within CURVED_PX RMS of a
        line) gets one line for both its ends, fitted over the whole wall (from
        w/2 of each node) to its centre points (:func:`wall_centres`, at most w/2
        from the boundary, the profile's width and blur those that fit the
        scene's walls best: :func:`_wall_profile_shape`); a wall where the profile shows none (more
        than a fifth of its points at that bound) or whose centre points stray
        from their line by over CURVED_PX RMS, and every curved wall, keeps the
        lines of its boundary points near each end. `cache` is not used.

    Returns
    -------
    pos : (V, 2) float
        The refined positions (a new array).
    n_moved : int
    sigma : float
        The moved nodes' localisation error per axis, pixels
        (:meth:`_NormalEquations.localisation`: from how far each node's lines miss
        it); NaN when too few nodes have three lines or more.

    Examples
    --------
    A straight vertical crack from the top of the frame to a T on a horizontal one:
    the junction at the pixel corner (20, 20) stays where the centre lines meet.

    >>> from crackvision.image.junctions import label_graph
    >>> lab = np.ones((40, 40), np.int32); lab[:, 20:] = 2; lab[20:, :] = 3
    >>> g = label_graph(lab)
    >>> movable = g.node_kind == 0
    >>> new, n, sigma = refine_nodes(g.pos, g.rings, g.node_sets, g.labels, crack_width=2.0, movable=movable)
    >>> new[movable].tolist()
    [[20.0, 20.0]]
    """
    w = float(crack_width)
    if cache is not None:
        cache._use(w, grey)
    if grey is not None:  # profiles are read from the image smoothed at a quarter crack width
        grey = _profile_image(grey, w) if cache is None else cache.blurred(grey, w)
    edges = _interior_edges(pos, rings, node_sets, labels, sides)
    if edges is None:
        return pos, 0, float("nan")
    if wall_photo is not None:
        lines = _wall_lines(pos, edges, w, _profile_image(wall_photo, w))
    elif cache is None:
        lines = _fit_end_lines(pos, edges, w, grey)
    else:
        lines = _cached_end_lines(pos, edges, w, grey, cache)
    fits = _Fits(pos, edges, lines, _fit_start(w), w)
    eqs = _NormalEquations(len(pos))
    for u, _, nn, c in fits.lines:
        eqs.add(u, nn, c)
    # a node its own lines cannot place (fewer than two, or parallel: the two halves of the
    # crack a T sits on) borrows lines for its edges too short to fit
    unplaced = eqs.unplaced()
    borrowed = _continuation_lines(pos, edges.ea, edges.eb, fits.lines, unplaced)
    if len(borrowed[0]):
        eqs.add(borrowed[0], borrowed[1], borrowed[2])
    # a T between two close junctions on a straight crack takes the crack's line
    eqs.swap(_straight_t(fits, unplaced))
    reach, reach_tip, bis = _reach(fits)
    cand, q = eqs.solve(movable)
    step = q - pos[cand]
    dist = np.hypot(*step.T)
    # a wedge-tip node moves farther only towards the tip: back along its wedge's bisector
    ahead = -(step * bis[cand]).sum(axis=1) >= 0.8 * dist
    near = (dist <= reach[cand]) | ((dist <= reach_tip[cand]) & ahead)
    new = pos.copy()
    new[cand[near]] = q[near]
    # wedge tips: where two cracks meet at an acute angle the ground between them
    # ends well before they do, and the third edge's centre line runs between the
    # two cracks there; the tip is where the two wedge sides meet
    tip, tq = _wedge_tips(fits, movable)
    new[tip] = tq
    return new, int(len(np.union1d(cand[near], tip))), eqs.localisation(cand[near], q[near])


def _fit_start(w: float) -> float:
    """Start of the fit window from the node, pixels: clear of the junction's own blob."""
    return 0.75 * w + 1.0


def _interior_edges(pos, rings: Rings, node_sets, labels, sides=None) -> _Edges | None:
    """The edges between two cells (a, b, and the neighbour across) each once, with their centre-line points."""
    pts, _, _, lo, hi = label_sides(labels) if sides is None else sides
    key = lo * np.int64(2**31) + hi
    o = np.argsort(key, kind="stable")
    key_s, pts_s = key[o], pts[o]
    # edges (a, b, neighbour) from consecutive ring nodes
    cells = np.repeat(rings.cell, rings.sizes)
    ea, eb = rings.nodes, rings.nodes[rings.next_entry]
    nb = np.full(len(ea), -1, np.int64)
    for k in range(len(ea)):
        common = (node_sets[ea[k]] & node_sets[eb[k]]) - {int(cells[k])}
        if len(common) == 1:
            nb[k] = next(iter(common))
    ok = (nb > 0) & (cells < nb)  # each interior edge once
    ea, eb, ekey = ea[ok], eb[ok], cells[ok] * np.int64(2**31) + nb[ok]
    if len(ea) == 0:
        return None
    s0 = np.searchsorted(key_s, ekey, "left")
    s1 = np.searchsorted(key_s, ekey, "right")
    cnt = s1 - s0
    edge_id = np.repeat(np.arange(len(ea)), cnt)
    idx = np.repeat(s0 - np.concatenate([[0], np.cumsum(cnt)])[:-1], cnt) + np.arange(cnt.sum())
    return _Edges(ea, eb, np.hypot(*(pos[eb] - pos[ea]).T), edge_id, pts_s[idx])


def _fit_end_lines(pos, edges: _Edges, w: float, grey) -> list:
    """The line fitted near each end of each edge: per end (``ea``'s, then ``eb``'s), (node, edge, unit normal, centre)."""
    p, edge_id, elen, m = edges.points, edges.point_edge, edges.elen, len(edges.ea)
    half = w + 2.0                # crack profile half-length: the crack and w/2 + 2 px of ground each side
    d0 = _fit_start(w)
    d1 = np.maximum(d0 + 3.0, np.minimum(0.5 * elen, elen - d0))
    # on a curved crack, only 4 w beyond the start: the crack's tangent near the node (a
    # line fitted farther along it meets the others off the junction)
    d1_curved = np.maximum(d0 + 3.0, np.minimum(d1, d0 + FIT_WIDTHS * w))
    lines = []
    for end in (edges.ea, edges.eb):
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
        nn = np.column_stack([-np.sin(theta[e_ok]), np.cos(theta[e_ok])])
        lines.append((end[e_ok], e_ok, nn, np.column_stack([mx[e_ok], my[e_ok]])))
    return lines


def _wall_lines(pos, edges: _Edges, w: float, photo: np.ndarray) -> list:
    """The lines at the edge ends of a packing: one per straight wall, fitted to its centre points, for both ends.

    Walls that are curved, show no wall profile or whose centre points do not lie
    on a line keep :func:`_fit_end_lines`' lines of their boundary points.
    """
    p, edge_id, m = edges.points, edges.point_edge, len(edges.ea)
    d0 = WALL_START * w
    da = np.hypot(*(p - pos[edges.ea[edge_id]]).T)
    db = np.hypot(*(p - pos[edges.eb[edge_id]]).T)
    sel = (da >= d0) & (db >= d0)                  # the whole wall, from where it leaves each junction
    gid, q0 = edge_id[sel], p[sel]
    if len(q0) == 0:
        return _fit_end_lines(pos, edges, w, None)
    _, _, theta, good, spread = _fit_lines(gid, q0, m, spread=True)
    straight = good & (np.sqrt(np.nan_to_num(spread, nan=np.inf)) <= CURVED_PX)
    shape = None
    for _ in range(2):                             # the second time across the first fit's line
        normal = np.column_stack([-np.sin(theta), np.cos(theta)])[gid]
        if shape is None:
            shape = _wall_profile_shape(photo, q0, normal, w)
        shift = wall_centres(photo, q0, normal, wall_width=w, blur=shape[1], profile_width=shape[0])
        at_bound = np.abs(shift) >= WALL_SHIFT * w - 1e-6
        q = q0 + normal * shift[:, None]
        mx, my, theta, good = _fit_lines(gid, q, m)
    nn = np.column_stack([-np.sin(theta), np.cos(theta)])
    off = ((q - np.column_stack([mx, my])[gid]) * nn[gid]).sum(axis=1)
    count = np.maximum(np.bincount(gid, minlength=m), 1)
    rms = np.sqrt(np.bincount(gid, off * off, m) / count)
    bound_share = np.bincount(gid, at_bound.astype(np.float64), m) / count
    wall = straight & good & (rms <= CURVED_PX) & (bound_share <= WALL_AT_SHIFT)
    k = np.flatnonzero(wall)
    lines = []
    for end, (u, e, n_own, c_own) in zip((edges.ea, edges.eb), _fit_end_lines(pos, edges, w, None)):
        own = ~wall[e]
        e_all = np.r_[e[own], k]
        o = np.argsort(e_all, kind="stable")
        lines.append((end[e_all][o], e_all[o], np.r_[n_own[own], nn[k]][o],
                      np.r_[c_own[own], np.column_stack([mx[k], my[k]])][o]))
    return lines


def _profile_blur(w: float) -> float:
    """The blur (Gaussian σ, pixels) of a wall's edges in the smoothed photo: the smoothing and a pixel's own width."""
    return float(np.hypot(max(0.5, w / 4.0), 1.0 / np.sqrt(12.0)))


def wall_centres(photo: np.ndarray, q: np.ndarray, normal: np.ndarray, *, wall_width: float,
                 blur: float, profile_width: float | None = None, residual: bool = False):
    """How far along `normal` the centre of the wall through each point lies, from a fit of the wall's profile.

    The profile across the wall (samples every 0.5 px, up to w + 1.5 px each side)
    is fitted by least squares with three levels (the fill on either side and the
    wall between them, each free: walls light or dark, fills of any shade), the
    wall `profile_width` wide and its two edges blurred by `blur`; the centre is where
    that fit is best, among offsets up to w/2 (WALL_SHIFT w) every 0.1 px,
    interpolated by a parabola through the best three.

    Parameters
    ----------
    photo : (H, W) float
        The (smoothed) photo.
    q : (N, 2) float
        Points (x, y) near a wall's centre, pixels.
    normal : (N, 2) float
        Unit normals to the wall at each point.
    wall_width : float
        w, pixels.
    blur : float
        Gaussian σ of the wall's edges in `photo`, pixels.
    profile_width : float, optional
        The wall's width in the profile fitted, pixels; default `wall_width`.
    residual : bool
        Also return each profile's residual sum of squares at its best offset.

    Returns
    -------
    (N,) float
        Offsets along `normal`, pixels, at most WALL_SHIFT w in size.
    (N,) float
        With `residual`: the residual sums of squares.

    Examples
    --------
    A light wall 3 px wide, its centre at x = 20.3, between a dark and a mid-grey fill:

    >>> x = (np.arange(160) + 0.5) / 4
    >>> row = np.where(x < 18.8, 0.15, np.where(x < 21.8, 0.85, 0.6))
    >>> img = cv2.resize(np.tile(row, (40, 1)).astype(np.float32), (40, 40), interpolation=cv2.INTER_AREA)
    >>> shift = wall_centres(img, np.array([[20.0, 20.0]]), np.array([[1.0, 0.0]]), wall_width=3.0, blur=0.3)
    >>> round(20.0 + float(shift[0]), 1)
    20.3
    """
    from scipy.special import erf

    w = float(wall_width)
    wp = w if profile_width is None else float(profile_width)
    half = w + 1.5
    k = int(np.ceil(half * 2))
    t = np.linspace(-half, half, 2 * k + 1)
    shifts = np.arange(-WALL_SHIFT * w, WALL_SHIFT * w + 1e-9, 0.1)
    out, res = np.empty(len(q)), np.empty(len(q))
    root2 = np.sqrt(2.0) * blur
    # the projection onto each offset's three profile shapes (left fill, right fill, wall) is the same for every point
    bases = []
    for c in shifts:
        left = 0.5 * (1.0 - erf((t - c + wp / 2) / root2))
        right = 0.5 * (1.0 + erf((t - c - wp / 2) / root2))
        bases.append(np.linalg.qr(np.column_stack([left, right, 1.0 - left - right]))[0])
    basis = np.concatenate(bases, axis=1)          # (T, 3 S)
    for i in range(0, len(q), 4096):               # cv2.remap takes maps of fewer than 32767 rows
        qb, nb = q[i:i + 4096], normal[i:i + 4096]
        sx = (qb[:, 0:1] + nb[:, 0:1] * t - 0.5).astype(np.float32)   # pixel centres sit at +0.5
        sy = (qb[:, 1:2] + nb[:, 1:2] * t - 0.5).astype(np.float32)
        v = cv2.remap(np.asarray(photo, np.float32), sx, sy, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
        # residual of each offset's fit, up to the profile's own sum of squares (the same for all offsets)
        ssr = -((v @ basis) ** 2).reshape(len(qb), len(shifts), 3).sum(axis=2)
        j = np.argmin(ssr, axis=1)
        res[i:i + 4096] = (v * v).sum(axis=1) + ssr[np.arange(len(qb)), j]
        jj = np.clip(j, 1, len(shifts) - 2)
        r = np.arange(len(qb))
        y0, y1, y2 = ssr[r, jj - 1], ssr[r, jj], ssr[r, jj + 1]
        den = y0 - 2.0 * y1 + y2
        frac = np.where(den > 0, 0.5 * (y0 - y2) / np.maximum(den, 1e-300), 0.0)
        c = shifts[jj] + 0.1 * np.clip(frac, -1.0, 1.0)
        out[i:i + 4096] = np.clip(np.where((j == 0) | (j == len(shifts) - 1), shifts[j], c),
                                  -WALL_SHIFT * w, WALL_SHIFT * w)
    return (out, res) if residual else out


def _wall_profile_shape(photo, q, normal, w: float, n_sample: int = 2000) -> tuple[float, float]:
    """The wall width and edge blur (pixels) of the scene's wall profiles: those that fit them best.

    The profiles of up to `n_sample` of the wall points (evenly spaced along the list)
    are fitted (:func:`wall_centres`) with widths 0.6-1.6 w and edge blurs from the
    smoothing with a pixel's own width up to the smoothing with 1.4 px more; the pair
    with the least residual over them all is the scene's.
    """
    take = np.unique(np.linspace(0, len(q) - 1, min(len(q), n_sample)).astype(np.int64))
    smooth = max(0.5, w / 4.0)
    best, shape = np.inf, (w, _profile_blur(w))
    for width in w * np.array(WALL_WIDTHS):
        for extra in WALL_BLURS:
            blur = float(np.hypot(smooth, extra))
            _, res = wall_centres(photo, q[take], normal[take], wall_width=w, blur=blur, profile_width=width,
                                  residual=True)
            if res.sum() < best:
                best, shape = float(res.sum()), (float(width), blur)
    return shape


def _cached_end_lines(pos, edges: _Edges, w: float, grey, cache: EdgeFitCache) -> list:
    """:func:`_fit_end_lines`, taking the lines of edges fitted before from `cache` and adding the others.

    An edge is the same as one fitted before when its end positions and its centre-line
    points (in order) are: the fit of an edge depends on nothing else, so the lines are
    those :func:`_fit_end_lines` would give.
    """
    m = len(edges.ea)
    bounds = np.concatenate([[0], np.cumsum(np.bincount(edges.point_edge, minlength=m))]).tolist()
    ends = np.column_stack([pos[edges.ea], pos[edges.eb]])
    keys = [ends[k].tobytes() + edges.points[bounds[k]:bounds[k + 1]].tobytes() for k in range(m)]
    fits = cache._fits
    miss = np.array([k not in fits for k in keys], bool)
    cache.hits += int(m - miss.sum())
    cache.misses += int(miss.sum())
    if miss.any():
        sub = np.flatnonzero(miss)
        new_id = np.full(m, -1, np.int64)
        new_id[sub] = np.arange(len(sub))
        pid = new_id[edges.point_edge]
        keep = pid >= 0
        part = _Edges(edges.ea[sub], edges.eb[sub], edges.elen[sub], pid[keep], edges.points[keep])
        # per fitted edge: [ok, normal x, y, centre x, y] at ea, then the same at eb
        rows = np.zeros((len(sub), 10))
        for j, (_, e_ok, nn, c) in enumerate(_fit_end_lines(pos, part, w, grey)):
            rows[e_ok, 5 * j] = 1.0
            rows[e_ok, 5 * j + 1:5 * j + 3] = nn
            rows[e_ok, 5 * j + 3:5 * j + 5] = c
        for i, k in enumerate(sub.tolist()):
            fits[keys[k]] = rows[i]
    rows = np.array([fits[k] for k in keys]).reshape(m, 10)
    lines = []
    for j, end in enumerate((edges.ea, edges.eb)):
        e_ok = np.flatnonzero(rows[:, 5 * j] > 0)
        lines.append((end[e_ok], e_ok, rows[e_ok, 5 * j + 1:5 * j + 3], rows[e_ok, 5 * j + 3:5 * j + 5]))
    return lines


def _reach(fits: _Fits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How far each node may move: anywhere, and back along its wedge's bisector; and that bisector.

    A node may move up to its shortest edge (the tip of a thin wedge lies well beyond
    the last pixel of the wedge), at least one and at most 8 crack widths. At the tip
    of a wedge of angle phi the ground ends w / (2 sin(phi/2)) short of where the two
    cracks meet (farther when blurred): such a node may move twice that, even past its
    shortest edge (which often runs from it to the tip).
    """
    pos, w, e = fits.pos, fits.w, fits.edges
    reach = np.full(len(pos), np.inf)
    np.minimum.at(reach, e.ea, e.elen)
    np.minimum.at(reach, e.eb, e.elen)
    reach = np.clip(reach, max(1.0, w), max(1.0, 8.0 * w))
    phi, bis = _wedge_angles(pos, fits.lines)
    acute = phi < np.deg2rad(WEDGE_ANGLE)
    reach_tip = reach.copy()
    reach_tip[acute] = np.maximum(reach[acute], np.minimum(w / np.maximum(np.sin(phi[acute] / 2), 1e-9), 8.0 * w))
    return reach, reach_tip, bis


def _straight_t(fits: _Fits, borrowed: np.ndarray) -> list:
    """A T on a straight crack between two close junctions takes that crack's line.

    Both of the node's edges along the crack are short (their fit windows reach the
    next junction's blob), so their own fits rest on a few points and turn the T's
    straight angle into a corner. When each short edge continues straight beyond its
    far node into a fitted line and the two lines agree (within 5° and w/2), they
    replace the node's own short fits, or join its lines where an edge has no fit
    and the node did not borrow it already (`borrowed`).

    Returns
    -------
    list of (node, old, normal, centre)
        In order: the node's own fit `old` ((normal, centre), or None where the line
        joins the node's lines) is replaced by the line (`normal`, `centre`); for
        :meth:`_NormalEquations.swap`.
    """
    pos, e, lines, d0, w = fits.pos, fits.edges, fits.lines, fits.d0, fits.w
    short = e.elen < 2 * d0 + 3.0
    if not short.any():
        return []
    strong = [(u[~short[k]], k[~short[k]], nn[~short[k]], c[~short[k]]) for u, k, nn, c in lines]
    bu, bn, bc, bk = _continuation_lines(pos, e.ea, e.eb, strong, np.ones(len(pos), bool))
    keep = short[bk]
    bu, bn, bc, bk = bu[keep], bn[keep], bc[keep], bk[keep]
    order = np.argsort(bu, kind="stable")
    bu, bn, bc, bk = bu[order], bn[order], bc[order], bk[order]
    first = np.flatnonzero(np.r_[True, bu[1:] != bu[:-1]])
    count = np.diff(np.r_[first, len(bu)])
    own = _EndLines(e.ea, e.eb, lines)
    cos5 = np.cos(np.deg2rad(5.0))
    changes = []
    for i in first[count == 2]:
        x = int(bu[i])
        n1, n2, c1, c2 = bn[i], bn[i + 1], bc[i], bc[i + 1]
        if abs(float(np.dot(n1, n2))) < cos5 or abs(float(np.dot(n1, c2 - c1))) > w / 2:
            continue
        for j in (i, i + 1):
            fit = own.get(x, int(bk[j]))
            if fit is None and borrowed[x]:
                continue          # an unplaced node already took this line
            changes.append((x, fit, bn[j], bc[j]))
    return changes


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
    if len(q) == 0:
        return q, np.zeros(0)
    # in blocks of profiles that stay in the processor's cache (each profile is on its own)
    out, tot = np.empty_like(q, dtype=np.float64), np.empty(len(q))
    block = 4096   # cv2.remap takes maps of fewer than 32767 rows
    for i in range(0, len(q), block):
        out[i:i + block], tot[i:i + block] = _centre_block(grey, q[i:i + block], normal[i:i + block], t)
    return out, tot


def _centre_block(grey: np.ndarray, q: np.ndarray, normal: np.ndarray, t: np.ndarray):
    """:func:`_centre_points` on a block of points, with the profile's sample offsets `t` (computed in place)."""
    tmp = np.multiply(normal[:, 0:1], t[None, :])
    tmp += q[:, 0:1]
    tmp -= 0.5                                   # pixel centres sit at +0.5
    sx = tmp.astype(np.float32)
    np.multiply(normal[:, 1:2], t[None, :], out=tmp)
    tmp += q[:, 1:2]
    tmp -= 0.5
    sy = tmp.astype(np.float32)
    v = cv2.remap(grey, sx, sy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    # ground level: a straight line through the means of the outer quarters of
    # the profile, so that shading across the crack does not pull the centre
    q4 = max(1, len(t) // 4)
    left, right = v[:, :q4].mean(axis=1), v[:, -q4:].mean(axis=1)
    tl, tr = t[:q4].mean(), t[-q4:].mean()
    np.multiply((right - left)[:, None], (t[None, :] - tl) / (tr - tl), out=tmp)
    tmp += left[:, None]                         # the ground line under the profile
    np.subtract(tmp, v, out=tmp)
    wt = np.maximum(tmp, 0.0, out=tmp)           # the darkness below it
    tot = wt.sum(axis=1)
    off = np.where(tot > 0, np.multiply(wt, t[None, :], out=v).sum(axis=1) / np.maximum(tot, 1e-12), 0.0)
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


class _EndLines:
    """The fitted lines keyed by edge end: ``get(node, edge)`` -> (unit normal, centre), or None.

    Each of `lines` is (node (L,), edge (L,), normal (L, 2), centre (L, 2)), the node one
    end of its edge; a later line for the same end replaces an earlier one.
    """

    def __init__(self, ea: np.ndarray, eb: np.ndarray, lines):
        self.ea, self.eb = np.asarray(ea), np.asarray(eb)
        self.row = np.full((len(self.ea), 2), -1, np.int64)   # per edge: the line at ea, at eb (-1: none)
        off = 0
        for u, e, _, _ in lines:
            e = np.asarray(e, np.int64)
            side = (np.asarray(u) != self.ea[e]).astype(np.int64)
            self.row[e, side] = off + np.arange(len(e))
            off += len(e)
        self.nn = np.concatenate([np.reshape(x[2], (-1, 2)) for x in lines]) if lines else np.zeros((0, 2))
        self.c = np.concatenate([np.reshape(x[3], (-1, 2)) for x in lines]) if lines else np.zeros((0, 2))

    def index(self, x: int, k: int) -> int:
        """Row of the line at node `x` of edge `k` in ``nn`` and ``c``; -1 if none."""
        if self.ea[k] == x:
            return int(self.row[k, 0])
        return int(self.row[k, 1]) if self.eb[k] == x else -1

    def get(self, x: int, k: int):
        r = self.index(x, k)
        return None if r < 0 else (self.nn[r], self.c[r])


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
        Fitted lines per edge end, as built by :func:`refine_nodes` (ends at `ea`, then at `eb`).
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
    have = _EndLines(ea, eb, lines)
    # the edges at each node, in edge order
    ends = np.column_stack([ea, eb]).ravel()
    o = np.argsort(ends, kind="stable")
    inc_edge = (o // 2).tolist()
    inc_ptr = np.searchsorted(ends[o], np.arange(len(pos) + 1)).tolist()
    cos_max = -np.cos(np.deg2rad(max_turn))
    out_u, out_k, out_n, out_c = [], [], [], []
    # the ends without a line of their own whose node is unplaced, edge by edge (ea's end first)
    wants = (have.row < 0) & np.asarray(unplaced, bool)[np.column_stack([ea, eb])]
    for k, side in np.argwhere(wants).tolist():
        x, y = (int(ea[k]), int(eb[k])) if side == 0 else (int(eb[k]), int(ea[k]))
        if have.index(x, k) >= 0:   # the other end is the same node, and has a line
            continue
        d = pos[x] - pos[y]
        dn = np.hypot(*d)
        if dn == 0:
            continue
        best, line = cos_max, None
        for k2 in inc_edge[inc_ptr[y]:inc_ptr[y + 1]]:
            if k2 == k:
                continue
            r2 = have.index(y, k2)
            if r2 < 0:
                continue
            n2, c2 = have.nn[r2], have.c[r2]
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


def _wedge_tips(fits: _Fits, movable) -> tuple[np.ndarray, np.ndarray]:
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
    fits : _Fits
        The fitted lines per edge end, the edges (end nodes and lengths) and the start
        of the fit window.
    movable : (V,) bool

    Returns
    -------
    nodes : (T,) int
    tips : (T, 2) float
    """
    pos, lines, ea, eb, elen, d0 = fits.pos, fits.lines, fits.edges.ea, fits.edges.eb, fits.edges.elen, fits.d0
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
