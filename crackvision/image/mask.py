"""The crack mask: polarity, background flattening, thresholding, speck removal.

All lengths used here follow from the scene: the crack width is measured on a
first mask (from its distance transform) and every later kernel (top-hat, denoise,
speck size) is a multiple of it. Stages a scene does not need are skipped, and the
decisions are returned in :attr:`CrackMask.stages`.
"""

from __future__ import annotations

import itertools

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import InputFileError, ParameterError
from .ridge import ridge_mask

__all__ = ["CrackMask", "crack_mask", "detect_polarity", "crack_width", "bridge_gaps", "lone_crack_ends", "remove_small"]

# Thresholds of the stage decisions (dimensionless, not lengths).
FLAT_TOL = 0.08          # background variation (relative) below which flattening is skipped
OTSU_CLEAN = 0.80        # Otsu effectiveness above which the scene is clean enough without a top-hat
NOISE_TOL = 0.12         # noise / crack contrast above which the image is smoothed
MIN_CONTRAST = 0.02      # below this the image is uniform


@dataclass
class CrackMask:
    """Result of :func:`crack_mask`.

    Attributes
    ----------
    mask : (H, W) bool
        True on crack pixels.
    polarity : str
        ``"dark"`` (dark cracks on light ground) or ``"light"``.
    crack_width : float
        Measured mean crack width, pixels.
    stages : dict
        Stage name -> what was done (``"run ..."`` or ``"skipped: reason"``).
    dark : (H, W) float32
        The flattened (and smoothed) image with the cracks dark, for sub-pixel work.
    """

    mask: np.ndarray
    polarity: str
    crack_width: float
    stages: dict = field(default_factory=dict)
    dark: np.ndarray | None = None


def _to_u8(g: np.ndarray) -> np.ndarray:
    lo, hi = np.percentile(g[:: max(1, g.shape[0] // 256), :: max(1, g.shape[1] // 256)], (0.5, 99.5))
    if hi - lo <= 0:
        lo, hi = float(g.min()), float(g.max())
    if hi - lo <= 0:
        return np.zeros(g.shape, np.uint8)
    return cv2.convertScaleAbs(g, alpha=255.0 / (hi - lo), beta=-255.0 * lo / (hi - lo))


def _hist_median(hist: np.ndarray) -> float:
    """Median of the values a histogram of integers counts (as ``np.median`` of those values)."""
    c = np.cumsum(hist)
    n = int(c[-1])
    return 0.5 * float(np.searchsorted(c, (n - 1) // 2, side="right") + np.searchsorted(c, n // 2, side="right"))


def _grey_hist(u8: np.ndarray, roi: np.ndarray | None) -> np.ndarray:
    """256-bin histogram of an 8-bit image (of its pixels in `roi`)."""
    return np.bincount((u8[roi] if roi is not None else u8).ravel(), minlength=256)


def _otsu(u8: np.ndarray, roi: np.ndarray | None) -> tuple[float, float]:
    """Otsu threshold of an 8-bit image and its effectiveness η = σ_between² / σ_total²."""
    return _otsu_hist(_grey_hist(u8, roi))


def _otsu_hist(hist: np.ndarray) -> tuple[float, float]:
    """Otsu threshold and effectiveness from a 256-bin histogram (:func:`_otsu`)."""
    hist = hist.astype(np.float64)
    p = hist / max(hist.sum(), 1.0)
    levels = np.arange(256, dtype=np.float64)
    w0 = np.cumsum(p)
    mu = np.cumsum(p * levels)
    mt = mu[-1]
    var_t = float((p * (levels - mt) ** 2).sum())
    with np.errstate(divide="ignore", invalid="ignore"):
        sb = (mt * w0 - mu) ** 2 / (w0 * (1.0 - w0))
    sb[~np.isfinite(sb)] = 0.0
    t = int(np.argmax(sb))
    eta = float(sb[t] / var_t) if var_t > 0 else 0.0
    return t + 0.5, eta


def _mean_thickness(mask: np.ndarray) -> float:
    """Mean distance-transform value over a mask: a quarter of the width for strips."""
    m = mask.astype(np.uint8)
    if not m.any():
        return 0.0
    if m.all():  # no background at all: as thick as the image
        return float(min(mask.shape)) / 2.0
    dt = cv2.distanceTransform(m, cv2.DIST_L2, 3)
    return float(dt[mask].mean(dtype=np.float64))


def _despeckle(mask: np.ndarray) -> tuple[np.ndarray, float, int, float]:
    """The mask without components smaller than (2w)², its crack width, how many went, and (2w)².

    One distance transform serves both widths: removing a component does not change
    the distances inside the others (8-connected components touch no other one).
    """
    m = mask.astype(np.uint8)
    if not m.any() or m.all():
        w = crack_width(mask)
        return mask, w, 0, (2.0 * w) ** 2
    dt = cv2.distanceTransform(m, cv2.DIST_L2, 3)
    w = _strip_width(float(dt[mask].mean(dtype=np.float64)))
    floor = (2.0 * w) ** 2
    kept, n_specks = remove_small(mask, floor)
    if n_specks and kept.any():
        w = _strip_width(float(dt[kept].mean(dtype=np.float64)))
    return kept, w, n_specks, floor


def _strip_width(mean_thickness: float) -> float:
    """Strip width from the mean distance-transform value m over it: w ≈ 4 m − 2 (see crack_width)."""
    return max(1.0, 4.0 * mean_thickness - 2.0)


def crack_width(mask: np.ndarray) -> float:
    """Mean width (pixels) of the strips of a crack mask.

    A strip of width w has distance-transform values spread evenly over (0, w/2],
    whose discrete mean m gives ``w ≈ 4 m - 2`` (exact for integer widths).

    Examples
    --------
    >>> m = np.zeros((40, 40), bool); m[:, 18:23] = True
    >>> round(crack_width(m), 1)
    5.0
    """
    return _strip_width(_mean_thickness(mask))


def detect_polarity(grey: np.ndarray, roi: np.ndarray | None = None) -> str:
    """``"dark"`` if the dark phase is the thinner one (cracks), else ``"light"``.

    The cracks are the thin phase: the Otsu class whose distance-transform mean
    is smaller.

    Examples
    --------
    >>> g = np.ones((60, 60), np.float32); g[::15, :] = 0; g[:, ::15] = 0
    >>> detect_polarity(g), detect_polarity(1 - g)
    ('dark', 'light')
    """
    u8 = _to_u8(grey)
    t, _ = _otsu(u8, roi)
    dark = u8 < t
    if roi is not None:
        light = ~dark & roi
        dark = dark & roi
    else:
        light = ~dark
    td, tl = _mean_thickness(dark), _mean_thickness(light)
    return "dark" if td <= tl else "light"


def _background(g: np.ndarray, factor: int) -> np.ndarray:
    """Smooth large-scale background: block means on a coarse grid, blurred, upsampled."""
    h, w = g.shape
    small = cv2.resize(g, (max(2, w // factor), max(2, h // factor)), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), 1.0)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def bridge_gaps(mask: np.ndarray, crack_width: float, *, reach: float = 3.5) -> tuple[np.ndarray, int]:
    """Join crack ends to the crack they point at, if it is within `reach` crack widths.

    Skeleton ends lie about w/2 inside the crack ends, so the default reach of
    3.5 w joins gaps up to about 2.5 crack widths. The mask is skeletonised (at
    1/⌊w/3⌋ of its size when the cracks are wider than 6 px, so that they stay
    about 3 px wide there); end
    points with more than 2.6 w skeleton pixels within 2w are not lone crack ends
    (hairs of the skeleton in wide cracks and near junctions) and are skipped; at
    each other end point the direction of its branch is the way from the mean of
    the skeleton pixels within 2w to the end; the nearest skeleton pixel between w and ``reach · w`` away inside a
    35° cone around that direction is joined by a straight stroke w/2 wide. A
    dead end with no crack ahead (a spur) is left alone.

    Returns the new mask and the number of bridges.

    Examples
    --------
    >>> m = np.zeros((40, 60), bool); m[18:22, :25] = True; m[18:22, 31:] = True
    >>> out, k = bridge_gaps(m, 4.0)
    >>> k >= 1, bool(out[20, 28])
    (True, True)
    """
    from scipy.spatial import cKDTree
    from skimage.morphology import skeletonize

    w_full = float(crack_width)
    # wide cracks are skeletonised at a reduced scale where they are about 3 px wide
    f = max(1, int(w_full // 3))
    if f > 1:
        small = cv2.resize(mask.astype(np.uint8), (max(1, mask.shape[1] // f), max(1, mask.shape[0] // f)),
                           interpolation=cv2.INTER_AREA) > 0
    else:
        small = mask
    w = w_full / f
    sk = skeletonize(small)
    pts = np.argwhere(sk)
    lone_ends, d = lone_crack_ends(sk, w)
    if len(lone_ends) == 0 or len(pts) < 2:
        return mask, 0
    tree = cKDTree(pts)
    lone = np.arange(len(lone_ends))
    ahead = tree.query_ball_point(lone_ends, reach * w)
    sizes = np.fromiter((len(a) for a in ahead), np.int64, len(ahead))
    owner = np.repeat(np.arange(len(lone)), sizes)
    cand = pts[np.fromiter(itertools.chain.from_iterable(ahead), np.int64, int(sizes.sum()))] - lone_ends[owner]
    dist = np.hypot(cand[:, 0], cand[:, 1])
    cos_cone = np.cos(np.deg2rad(35.0))
    ok = (dist >= w) & ((cand * d[owner]).sum(axis=1) >= cos_cone * dist)
    order = np.flatnonzero(ok)
    # per end the nearest skeleton pixel in its cone (the first of equals)
    o = order[np.lexsort((order, dist[order], owner[order]))]
    first = o[np.concatenate([[True], owner[o][1:] != owner[o][:-1]])] if len(o) else o
    out = mask.astype(np.uint8).copy()
    thick = max(1, int(round(w_full / 2)))
    for k in first:
        e = lone_ends[owner[k]]
        t = (cand[k] + e) * f + f // 2
        e = e * f + f // 2
        cv2.line(out, (int(e[1]), int(e[0])), (int(t[1]), int(t[0])), 1, thick)
    bridges = len(first)
    return out.astype(bool), bridges


def lone_crack_ends(skeleton: np.ndarray, crack_width: float) -> tuple[np.ndarray, np.ndarray]:
    """The skeleton's end points that are lone crack ends, and the way each crack points.

    An end point (one skeleton neighbour) with more than 2.6 w skeleton pixels joined
    to it within 2 w is a hair of the skeleton in a wide crack or near a junction,
    not the end of a crack. The direction is from the mean of its branch's pixels
    within 2 w to the end: the way the crack would go on.

    Parameters
    ----------
    skeleton : (H, W) bool
        A one-pixel skeleton of the crack mask.
    crack_width : float
        w, pixels of `skeleton`.

    Returns
    -------
    ends : (K, 2) int64
        (row, column) of each lone end.
    directions : (K, 2) float
        Unit vectors (row, column).

    Examples
    --------
    >>> sk = np.zeros((20, 30), bool); sk[10, 5:25] = True
    >>> ends, dirs = lone_crack_ends(sk, 2.0)
    >>> ends.tolist(), np.round(dirs).tolist()
    ([[10, 5], [10, 24]], [[0.0, -1.0], [0.0, 1.0]])
    """
    sk = np.asarray(skeleton, bool)
    nb = cv2.filter2D(sk.astype(np.uint8), -1, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT)
    ends = np.argwhere(sk & (nb == 2))
    if len(ends) == 0:
        return ends.reshape(0, 2).astype(np.int64), np.zeros((0, 2))
    w = float(crack_width)
    count, mean = _branches(sk, ends, 2.0 * w)
    d = -mean
    nd = np.hypot(d[:, 0], d[:, 1])
    lone = np.flatnonzero((count <= 2.6 * w) & (nd >= 0.5))
    return ends[lone].astype(np.int64), d[lone] / nd[lone, None]


def _branches(sk: np.ndarray, ends: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """For each end, the skeleton pixels joined to it inside the disk of `radius` around it.

    Returns their number and their mean offset (row, col) from the end. The crack on
    the far side of a short gap is as close as the end's own branch, but not joined to
    it inside the disk, so it neither counts nor bends the branch's direction. All the
    disks are labelled at once, tiled into one image with empty borders.
    """
    r = int(np.ceil(radius))
    side = 2 * r + 1
    skp = np.pad(sk.astype(np.uint8), r)
    wins = np.lib.stride_tricks.sliding_window_view(skp, (side, side))[ends[:, 0], ends[:, 1]]
    off = np.arange(side) - r
    disk = (off[:, None] ** 2 + off[None, :] ** 2 <= radius * radius).astype(np.uint8)
    k = len(ends)
    g = int(np.ceil(np.sqrt(k)))
    tiles = np.zeros((g * g, side + 1, side + 1), np.uint8)
    tiles[:k, :side, :side] = wins * disk
    grid = tiles.reshape(g, g, side + 1, side + 1).transpose(0, 2, 1, 3).reshape(g * (side + 1), g * (side + 1))
    _, lab = cv2.connectedComponents(grid, connectivity=8)
    lab = lab.reshape(g, side + 1, g, side + 1).transpose(0, 2, 1, 3).reshape(g * g, side + 1, side + 1)[:k, :side, :side]
    own = lab == lab[:, r, r][:, None, None]
    count = own.sum(axis=(1, 2))
    mean = np.column_stack([(own * off[None, :, None]).sum(axis=(1, 2)),
                            (own * off[None, None, :]).sum(axis=(1, 2))]) / np.maximum(count, 1)[:, None]
    return count, mean


def _grey_range(g: np.ndarray, roi) -> tuple[float, float]:
    """The 1st and 99th percentiles of the grey values (in the ROI); InputFileError when they show no contrast."""
    vals = g[roi] if roi is not None else g
    if vals.size == 0:
        raise InputFileError("the region of interest is empty")
    lo, hi = np.percentile(vals[:: max(1, vals.size // 200_000)], (1, 99))
    if not (hi - lo > MIN_CONTRAST * max(abs(hi), abs(lo), 1e-6)) or hi - lo <= 1e-6:
        full_lo, full_hi = float(vals.min()), float(vals.max())
        if full_hi - full_lo > MIN_CONTRAST * max(abs(full_hi), abs(full_lo), 1e-6) and full_hi - full_lo > 1e-6:
            raise InputFileError("the image is uniform but for under 1 % of its pixels (a few lines or specks): "
                                 "they cannot close cells; use a photo whose cracks enclose several cells")
        raise InputFileError("the image is uniform (no contrast): there are no cracks to find")
    return lo, hi


def remove_small(mask: np.ndarray, min_area: float) -> tuple[np.ndarray, int]:
    """The mask without its 8-connected components smaller than `min_area` pixels, and how many went.

    Examples
    --------
    >>> m = np.zeros((6, 6), bool); m[0, 0] = True; m[2:5, 2:5] = True
    >>> kept, n = remove_small(m, 4)
    >>> int(kept.sum()), n
    (9, 1)
    """
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    small = stats[:, cv2.CC_STAT_AREA] < min_area
    small[0] = False
    k = int(small[1:].sum())
    if k:
        mask = mask & ~small[lab]
    return mask, k


def _tophat_mask(g: np.ndarray, w0: float, eta: float, roi) -> tuple[np.ndarray, str]:
    """The mask of the black top-hat 2w + 1 wide (hysteresis at 0.7 and 1 x its Otsu level, or the Otsu level
    alone where the weak level would grow the mask over 1.5x), and its stage note."""
    k = 2 * int(np.ceil(w0)) + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    closed = cv2.morphologyEx(g, cv2.MORPH_CLOSE, kernel)
    ridge = (closed - g) / np.maximum(closed, np.float32(1e-6))
    ru8 = _to_u8(ridge)
    t2, _ = _otsu(ru8, roi)
    strong = ru8 > t2
    mask = ridge_mask(ru8, low=0.7 * t2, high=t2)
    grown = float(mask.sum()) / max(float(strong.sum()), 1.0)
    if grown > 1.5:  # the weak level floods texture: keep the Otsu mask
        mask = strong
    return mask, (f"run (Otsu effectiveness {eta:.3f}; black top-hat {k} px = 2w + 1, "
                  + ("hysteresis threshold at 0.7 and 1 x Otsu)" if grown <= 1.5 else
                     f"Otsu threshold: hysteresis would grow the mask {grown:.1f}x)"))


def crack_mask(grey: np.ndarray, *, cracks: str = "auto", roi: np.ndarray | None = None,
               tophat: bool | None = None) -> CrackMask:
    """Segment the cracks of a grey photo.

    Steps, each reported in ``stages``: polarity (auto: the thinner phase);
    background flattening (divide by the block-mean background when it varies by
    more than 8 %); a first Otsu mask and its crack width w; smoothing by a
    Gaussian of σ = w/4 when the noise is above 12 % of the crack contrast; a
    black top-hat of size 2w + 1 and a second Otsu threshold when the first was
    not clean (Otsu effectiveness below 0.8); removal of specks smaller than
    (2w)² pixels.

    Parameters
    ----------
    grey : (H, W) float32
        Intensities (any range).
    cracks : {"auto", "dark", "light"}
    roi : (H, W) bool, optional
        Pixels to analyse.
    tophat : bool, optional
        Force the top-hat on or off (default: decided from the scene).

    Returns
    -------
    CrackMask

    Raises
    ------
    InputFileError
        If the image is uniform or has no contrast.

    Examples
    --------
    >>> g = np.ones((90, 90), np.float32); g[::30, :] = 0; g[:, ::30] = 0
    >>> g = cv2.dilate(1 - g, np.ones((3, 3), np.uint8)); g = 1 - g
    >>> res = crack_mask(g)
    >>> res.polarity, round(res.crack_width)
    ('dark', 3)
    """
    if cracks not in ("auto", "dark", "light"):
        raise ParameterError(f"cracks must be 'auto', 'dark' or 'light', got {cracks!r}")
    g = np.asarray(grey, dtype=np.float32)
    stages: dict[str, str] = {}
    lo, hi = _grey_range(g, roi)
    polarity = detect_polarity(g, roi) if cracks == "auto" else cracks
    stages["polarity"] = f"{polarity} ({'detected' if cracks == 'auto' else 'given'})"
    if polarity == "light":
        g = np.float32(hi + lo) - g
    # background flattening on a grid of ~24 blocks across the image
    g = g - np.float32(min(lo, hi + lo - hi)) + np.float32(0.05 * (hi - lo))
    g = np.maximum(g, np.float32(1e-6))
    factor = max(4, max(g.shape) // 24)
    bg = _background(g, factor)
    q5, q95 = np.percentile(bg[:: max(1, bg.shape[0] // 64), :: max(1, bg.shape[1] // 64)], (5, 95))
    variation = float((q95 - q5) / max(q95, 1e-6))
    if variation > FLAT_TOL:
        g = g / np.maximum(bg, np.float32(1e-6))
        stages["flatten"] = f"run (background varies by {100 * variation:.0f} %)"
    else:
        stages["flatten"] = f"skipped: background varies by {100 * variation:.0f} % only"
    u8 = _to_u8(g)
    hist_all = _grey_hist(u8, roi)
    t, eta = _otsu_hist(hist_all)
    m0 = u8 < t
    if roi is not None:
        m0 &= roi
    first = _despeckle(m0)
    m0, w0 = first[0], first[1]
    # noise relative to the crack contrast
    hist_in = np.bincount(u8[m0], minlength=256)
    hist_out = hist_all - hist_in
    if hist_in.sum() == 0 or hist_out.sum() == 0:
        raise InputFileError("no cracks found: the image has no thin dark or light lines (cracks about as "
                             "wide as the cells between them are not resolved either)")
    contrast = max(_hist_median(hist_out) - _hist_median(hist_in), 1.0)
    med = cv2.medianBlur(u8, 3)
    step = max(1, u8.size // 500_000)
    noise = 1.4826 * float(np.median(np.abs(u8.ravel()[::step].astype(np.int16) - med.ravel()[::step])))
    if noise > NOISE_TOL * contrast:
        sigma = max(0.6, w0 / 4.0)
        g = cv2.GaussianBlur(g, (0, 0), sigma)
        stages["denoise"] = f"run (noise {noise / contrast:.2f} of contrast; Gaussian σ = {sigma:.1f} px = w/4)"
    else:
        stages["denoise"] = f"skipped: noise {noise / contrast:.2f} of contrast"
    use_tophat = (eta < OTSU_CLEAN) if tophat is None else bool(tophat)
    if use_tophat:
        mask, stages["tophat"] = _tophat_mask(g, w0, eta, roi)
    else:
        if "run" in stages["denoise"]:
            u8 = _to_u8(g)
            t, eta = _otsu(u8, roi)
            mask = u8 < t
        else:
            mask = None   # the first Otsu mask, despeckled above
        stages["tophat"] = f"skipped: Otsu effectiveness {eta:.3f} (clean bimodal scene)"
    if mask is None:
        mask, w, n_specks, floor = first
    else:
        if roi is not None:
            mask &= roi
        mask, w, n_specks, floor = _despeckle(mask)
    stages["specks"] = f"run (removed {n_specks} specks < (2w)^2 = {floor:.0f} px)" if n_specks \
        else "skipped: no specks"
    if not mask.any():
        raise InputFileError("no cracks found after removing specks")
    return CrackMask(mask, polarity, float(w), stages, g)
