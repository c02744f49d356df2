"""Gaps closed as a person would close them: along the cheapest path of crack evidence.

A crack that stops short of the network (a faint stretch the threshold missed, or a
short break) leaves a dead end on the mask's skeleton, and the two cells it should
separate merge. :func:`join_dead_ends` follows each dead end that points at the
network along the minimum-cost path through the ridge response
(:mod:`crackvision.image.ridge`, via :class:`skimage.graph.MCP_Geometric`), and
joins it when that path is supported by crack evidence. The rules, with every
length derived from the scene:

- **Which ends.** End points of the skeleton that are lone crack ends (not hairs of
  a wide crack or a junction: at most 2.6 w skeleton pixels within 2 w), with the
  direction their branch points (:func:`~crackvision.image.mask.bridge_gaps` uses
  the same test).
- **Where to.** Skeleton pixels within `reach` (half the cell size, at least 3.5 w
  and at most 15 w)
  inside a 70° cone around that direction, which a join would bring much closer:
  their distance along the skeleton from the end is more than twice the straight
  distance plus 2 w, or they are not connected to it within the window at all. So
  the end's own branch is never a target, and a join always closes a loop.
- **Which path.** The cheapest of those targets for the cost 1 / (R + 0.1) per
  pixel (R the ridge strength, clipped to [0, 1]): about 0.9 per pixel along a
  typical crack and 10 across bare ground, so the path follows faint cracks and
  bends with them.
- **Only with support.** The path is kept when its pixels whose strength is below
  the scene's texture level (``support``: the 95th percentile of R on ground more
  than w from any crack, at least 0.15) add up to at most 2.5 w — a break as short as those the
  closing and straight bridging close — and its mean strength is above that level.
  A true dead end (a crack that stops in the middle of a cell) finds no supported
  path and stays open.

Joined paths are drawn into the mask w/2 wide.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .mask import lone_crack_ends

__all__ = ["GapJoins", "join_dead_ends", "texture_level", "ground_pixels"]

CONE_DEGREES = 70.0
SUPPORT_QUANTILE = 95.0
MAX_BREAK_WIDTHS = 1.5
COST_FLOOR = 0.1
# The texture level is at least this share of a typical crack's ridge strength: on a clean
# scene the texture reads nothing, and the blur beside every crack would pass for support.
MIN_SUPPORT = 0.15
# The reach is at most this many crack widths (a join crosses at most 1.5 w without evidence).
MAX_REACH_WIDTHS = 15.0


@dataclass(frozen=True)
class GapJoins:
    """Result of :func:`join_dead_ends`.

    Attributes
    ----------
    mask : (H, W) bool
        The crack mask with the joins drawn in.
    paths : list of (k, 2) int arrays
        Each join's pixels (row, column), from the dead end to the network.
    n_ends : int
        Lone dead ends examined.
    reach : float
        The longest join considered, pixels.
    support : float
        The ridge strength above which a pixel counts as crack evidence.
    """

    mask: np.ndarray
    paths: list
    n_ends: int
    reach: float
    support: float


def ground_pixels(mask: np.ndarray, crack_width: float, roi: np.ndarray | None = None) -> np.ndarray:
    """(H, W) bool: the pixels (of `roi`) farther than `crack_width` from every pixel of `mask`.

    Examples
    --------
    >>> m = np.zeros((5, 9), bool); m[:, 4] = True
    >>> ground_pixels(m, 2.0)[0].astype(int).tolist()
    [1, 1, 0, 0, 0, 0, 0, 1, 1]
    """
    far = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 3) > float(crack_width)
    if roi is not None:
        far &= roi
    return far


def texture_level(strength: np.ndarray, mask: np.ndarray, crack_width: float,
                  roi: np.ndarray | None = None) -> float:
    """The ridge strength that texture reaches: its 95th percentile on ground far from cracks.

    Ground more than `crack_width` from every mask pixel holds the grain, shading and
    specks of the scene and few cracks; 95 % of its pixels read less than this. At
    least 0.15 of a typical crack's strength, for clean scenes.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> s = rng.uniform(0, 0.6, (50, 50)).astype(np.float32); m = np.zeros((50, 50), bool); m[:, 25] = True
    >>> 0.55 < texture_level(s, m, 2.0) < 0.6, texture_level(s * 0.1, m, 2.0)
    (True, 0.15)
    """
    far = ground_pixels(mask, crack_width, roi)
    vals = strength[far]
    if vals.size < 100:
        vals = strength[~mask] if (~mask).any() else strength.ravel()
    step = max(1, vals.size // 400_000)
    return max(float(np.percentile(vals[::step], SUPPORT_QUANTILE)), MIN_SUPPORT)


def _path_cost(strength: np.ndarray, roi: np.ndarray | None, ys: slice, xs: slice) -> np.ndarray:
    """The path cost 1 / (R + floor) on a window (R the strength clipped to [0, 1]; infinite outside the ROI)."""
    c = 1.0 / (np.clip(strength[ys, xs], 0.0, 1.0).astype(np.float64) + COST_FLOOR)
    if roi is not None:
        c[~roi[ys, xs]] = np.inf
    return c


def join_dead_ends(mask: np.ndarray, strength: np.ndarray, crack_width: float, *, cell_size: float,
                   roi: np.ndarray | None = None, support: float | None = None) -> GapJoins:
    """Join dead-end cracks to the network along supported minimum-cost paths.

    Parameters
    ----------
    mask : (H, W) bool
        Crack pixels.
    strength : (H, W) float
        Ridge strength (:attr:`~crackvision.image.ridge.RidgeResponse.strength`).
    crack_width : float
        Measured crack width w, pixels.
    cell_size : float
        Typical cell size, pixels: the reach is half of it (at least 3.5 w).
    roi : (H, W) bool, optional
    support : float, optional
        The strength above which a pixel is crack evidence; default
        :func:`texture_level` of `strength`.

    Returns
    -------
    GapJoins

    Examples
    --------
    A crack broken over 10 px of faint evidence is joined; the same crack with no
    evidence across the break is not:

    >>> m = np.zeros((60, 100), bool); m[29:32, :40] = True; m[29:32, 50:] = True; m[:, 98:] = True
    >>> s = np.zeros((60, 100), np.float32); s[29:32] = 0.05; s[30, :] = 1.0
    >>> j = join_dead_ends(m, s, 3.0, cell_size=60.0)
    >>> len(j.paths), bool(j.mask[30, 45])
    (1, True)
    >>> s[:, 41:49] = 0.0
    >>> len(join_dead_ends(m, s, 3.0, cell_size=60.0).paths)
    0
    """
    from scipy.spatial import cKDTree
    from skimage.graph import MCP, MCP_Geometric
    from skimage.morphology import skeletonize

    strength = np.asarray(strength)
    w = float(crack_width)
    reach = max(3.5 * w, min(0.5 * float(cell_size), MAX_REACH_WIDTHS * w))
    if support is None:
        support = texture_level(strength, mask, w, roi)
    sk = skeletonize(mask)
    ends, d = lone_crack_ends(sk, w)
    if len(ends) == 0:
        return GapJoins(mask.copy(), [], 0, reach, support)
    out = mask.astype(np.uint8)   # the joins are drawn into it
    H, W = mask.shape
    cos_cone = np.cos(np.deg2rad(CONE_DEGREES))
    rad = int(np.ceil(reach))
    thick = max(1, int(round(w / 2)))
    paths = []
    sk_pts = np.argwhere(sk)
    tree = cKDTree(sk_pts)
    half = rad // 2 + 2
    for (r0, c0), u in zip(ends.tolist(), d):
        # skeleton pixels ahead within reach: none, nothing to join
        near = tree.query_ball_point((r0, c0), reach)
        if len(near) == 0:
            continue
        rel = sk_pts[near] - (r0, c0)
        dn = np.hypot(rel[:, 0], rel[:, 1])
        if not np.any((dn >= w) & (rel @ u >= cos_cone * dn)):
            continue
        # the window ahead of the end: a square of side reach + margin, centred half a reach ahead
        cy, cx = int(round(r0 + u[0] * rad / 2)), int(round(c0 + u[1] * rad / 2))
        y0, y1 = max(0, min(r0, cy - half)), min(H, max(r0 + 1, cy + half + 1))
        x0, x1 = max(0, min(c0, cx - half)), min(W, max(c0 + 1, cx + half + 1))
        sk_win = sk[y0:y1, x0:x1]
        rr, cc = np.nonzero(sk_win)
        dy, dx = rr + y0 - r0, cc + x0 - c0
        dist = np.hypot(dy, dx)
        ahead = (dist >= w) & (dist <= reach) & (dy * u[0] + dx * u[1] >= cos_cone * dist)
        if not ahead.any():
            continue
        # distance along the skeleton from the end, inside the window
        along = np.where(sk_win, 1.0, -1.0)
        geo = MCP(along, fully_connected=True)
        g_cum, _ = geo.find_costs([(r0 - y0, c0 - x0)])
        g = g_cum[rr, cc]
        far_along = ~np.isfinite(g) | (g > 2.0 * dist + 2.0 * w)
        cand = np.flatnonzero(ahead & far_along)
        if len(cand) == 0:
            continue
        mcp = MCP_Geometric(_path_cost(strength, roi, slice(y0, y1), slice(x0, x1)), fully_connected=True)
        cum, _ = mcp.find_costs([(r0 - y0, c0 - x0)])
        cc_cost = cum[rr[cand], cc[cand]]
        if not np.isfinite(cc_cost).any():
            continue
        best = cand[int(np.argmin(cc_cost))]
        path = np.asarray(mcp.traceback((rr[best], cc[best])), np.int64)
        r_path = np.clip(strength[path[:, 0] + y0, path[:, 1] + x0], 0.0, 1.0).astype(np.float64)
        steps = np.hypot(*np.diff(path, axis=0).T) if len(path) > 1 else np.zeros(0)
        length = float(steps.sum())
        if length > reach * 1.5:
            continue
        weak = r_path[1:] <= support
        if float(steps[weak].sum()) > MAX_BREAK_WIDTHS * w or float(r_path.mean()) <= support:
            continue
        path = path + (y0, x0)
        paths.append(path)
        # later ends see this join: the crack across the gap is now near along the skeleton
        sk[path[:, 0], path[:, 1]] = True
        cv2.polylines(out, [path[:, ::-1].reshape(-1, 1, 2).astype(np.int32)], False, 1, thick)
    return GapJoins(out.astype(bool), paths, int(len(ends)), reach, support)
