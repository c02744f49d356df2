"""Cell packings: scenes whose cells are objects with walls (honeycomb, foams).

A crack network is read as thin lines on a ground (:mod:`~crackvision.image.mask`,
:mod:`~crackvision.image.skeleton`). A packing of walled cells is not: in a bee
comb the cells are dark holes, light domes (capped brood) or coloured (pollen),
and the wax walls are thin light lines between them, faint or lost between two
light cells. Thresholding such a scene joins cells of the same fill into large
blobs. This module segments it as a packing instead:

- :func:`packing_evidence` measures the cell spacing and how regular the scene
  is from its power spectrum (the Bragg spots of a lattice, or the ring of an
  amorphous packing of equal cells), and decides whether the scene is a packing;
- :func:`packing_partition` puts one marker in each cell (where the cell's fill
  contrasts most and the wall evidence is farthest) and floods a wall-ridge
  landscape from them with a watershed, so the labels tile the image and meet
  on the walls.

Every length is a multiple of the measured cell spacing ``d`` (centre to centre
of neighbouring cells); the constants below say which multiple.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import NoInteriorCellsError, ParameterError
from .skeleton import CellPartition

__all__ = ["PackingEvidence", "PackingPartition", "packing_evidence", "packing_partition", "lattice_cells"]

# --- packing_evidence ---------------------------------------------------------
# The spectrum is taken on a copy of at most this many pixels (cells still >= 4 px apart).
EVIDENCE_PIXELS = 2**19
# A packing shows at least this many cells across the short side of the image ...
MIN_CELLS_ACROSS = 6
# ... and its cells are at least this many pixels apart at the evidence scale (spectral period).
MIN_PERIOD = 4.0
# A peak is compared with the spectrum between these factors of its radius on either side.
SIDE_NEAR, SIDE_FAR = 1.15, 1.5
# Regularity (peak height over its surroundings, dimensionless) from which a scene is a packing.
# Crack photos stay below 2.5 (speckle of the spectrum), combs and foams lie far above.
REGULARITY_PACKING = 4.0
SQ3 = np.sqrt(3.0)

# --- packing_partition (lengths in units of the cell spacing d) ----------------
WALL_SIGMA = 1.0 / 16     # Hessian scale of the walls: about half a wall's thickness (walls ~ d/8)
WALL_WIDTH = 1.0 / 8      # the wall thickness the filters are tuned to; returned as the crack width
#                           for mosaic_from_labels (its junction merge radius)
BLOB_SIGMA = 0.3          # LoG scale of a cell's fill: a disc 0.85 d across responds most at ~0.3 d
WALL_BLUR = 0.15          # smoothing of the wall evidence before its minima are taken (cell interiors)
WALL_WEIGHT = 6.0         # weight of "near a wall" against "fill contrast" in the marker map (both
#                           divided by their 90th percentiles, so dimensionless)
MARKER_SPACING = 0.3      # markers at least this far apart along each axis (neighbours are 1 d apart)
COMPACTNESS = 1.0         # watershed compactness: 1 d of travel costs the 95th percentile of the walls
DARK_WEIGHT = 0.5         # weight of dark grooves (walls between two light cells) against light ridges
WORK_SPACING = 32.0       # pixels: scenes with cells farther apart are segmented on a reduced copy
SPLIT_AREA = 1.6          # a cell of this many median areas, elongated, is two cells whose wall was missed
SPLIT_ELONGATION = 1.5    # ... elongated: major / minor axis of its inertia ellipse at least this
MERGE_AREA = 0.3          # a cell below this many median areas is a fragment of its neighbour

# --- lattice_cells -----------------------------------------------------------------
LATTICE_TOLERANCE = 0.15  # neighbours whose centroids are the typical distance apart within this (relative) ...
LATTICE_SPREAD = 3.0      # ... or within this many robust standard deviations of the scene's, when wider
LATTICE_NEIGHBOURS = 3    # a cell on the lattice has at least this many such neighbours on it (the 3-core)


@dataclass
class PackingEvidence:
    """Result of :func:`packing_evidence`.

    Attributes
    ----------
    spacing : float
        Centre-to-centre distance of neighbouring cells, pixels (of the image
        given), from the first strong peak of the power spectrum: the lattice
        period across rows times 2/√3, exact for a hexagonal packing. NaN when
        the image is too small to tell.
    regularity : float
        Height of that spectral peak over the spectrum around it (dimensionless):
        for the Bragg spots of a lattice, the ring's maximum over its lower
        quartile compared with the same ratio at nearby radii; for the ring of an
        amorphous packing, the ring's lower quartile over the nearby rings'; of
        the spectrum of the image or of its gradient magnitude (see
        :func:`packing_evidence`). Crack networks stay near 1.5-2.5; regular
        packings lie far above.
    is_packing : bool
        ``regularity >= REGULARITY_PACKING`` (4).
    reason : str
    """

    spacing: float
    regularity: float
    is_packing: bool
    reason: str


@dataclass
class PackingPartition(CellPartition):
    """A :class:`~crackvision.image.skeleton.CellPartition` of a packing.

    Attributes
    ----------
    spacing : float
        Cell spacing d used, pixels.
    wall_width : float
        The wall scale the filters were tuned to (d/8), pixels: the crack width
        to give :func:`~crackvision.image.graph.mosaic_from_labels`.
    """

    spacing: float = float("nan")
    wall_width: float = float("nan")


def _grey(grey) -> np.ndarray:
    g = np.asarray(grey)
    if g.ndim != 2:
        raise ParameterError(f"expected a grey (H, W) image, got an array of shape {g.shape}")
    if g.dtype == np.uint8:
        return g.astype(np.float32) / np.float32(255)
    if g.dtype == np.uint16:
        return g.astype(np.float32) / np.float32(65535)
    g = g.astype(np.float32)
    if not np.isfinite(g).all():
        raise ParameterError("the image has NaN or infinite values")
    return g


def _roi(roi, shape) -> np.ndarray | None:
    if roi is None:
        return None
    r = np.asarray(roi, dtype=bool)
    if r.shape != tuple(shape):
        raise ParameterError(f"the ROI is {r.shape}, the image {tuple(shape)}")
    if not r.any():
        raise ParameterError("the region of interest is empty")
    return None if r.all() else r


def _ring_stats(P: np.ndarray, ring: np.ndarray, n_rings: int):
    """Mean, lower quartile and maximum of P over each ring 0..n_rings-1 (rings past the end ignored).

    The lower quartile is the ring's background: on the low rings of a coarse lattice
    its Bragg spots cover half the ring, and would raise a median.
    """
    sel = ring < n_rings
    p, r = P[sel], ring[sel]
    # np.lexsort((p, r)) as two stable sorts, the rings' a radix sort of 16-bit integers
    by_value = np.argsort(p, kind="stable")
    r16 = r[by_value].astype(np.uint16) if n_rings <= 65536 else r[by_value]
    order = by_value[np.argsort(r16, kind="stable")]
    p, r = p[order], r[order]
    cnt = np.bincount(r, minlength=n_rings)
    end = np.cumsum(cnt)
    start = end - cnt
    has = cnt > 0
    mean = np.zeros(n_rings)
    mean[has] = np.bincount(r, p, minlength=n_rings)[has] / cnt[has]
    low = np.zeros(n_rings)
    mx = np.zeros(n_rings)
    low[has] = p[(start + cnt // 4)[has]]
    mx[has] = p[end[has] - 1]
    return mean, low, mx


def _side_level(v: np.ndarray, k: np.ndarray) -> np.ndarray:
    """The higher of the medians of v just below and just above each radius k (inf where either side is empty)."""
    k = np.asarray(k)
    lo_a = np.array([max(1, int(kk / SIDE_FAR)) for kk in k.tolist()], np.int64)
    lo_b = np.array([int(np.ceil(kk / SIDE_NEAR)) for kk in k.tolist()], np.int64)
    hi_a = np.array([int(kk * SIDE_NEAR) + 1 for kk in k.tolist()], np.int64)
    hi_b = np.array([int(kk * SIDE_FAR) + 2 for kk in k.tolist()], np.int64)
    lo, n_lo = _window_medians(v, lo_a, lo_b)
    hi, n_hi = _window_medians(v, hi_a, hi_b)
    return np.where((n_lo > 0) & (n_hi > 0), np.where(hi > lo, hi, lo), np.inf)   # max(lo, hi), as Python's max


def _window_medians(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.median of each slice ``v[a[i]:b[i]]`` (NaN for an empty one) and the slices' lengths, all at once.

    The middle one of an odd count, the mean (a + b) / 2 of the two middle ones of an even count,
    NaN for a slice holding NaN, as np.median gives them.
    """
    v = np.asarray(v, np.float64)
    a, b = np.clip(a, 0, len(v)), np.clip(b, 0, len(v))
    n = np.maximum(b - a, 0)
    m = int(n.max()) if len(n) else 0
    if m == 0:
        return np.full(len(a), np.nan), n
    j = np.arange(m)
    rows = np.sort(np.where(j < n[:, None], v[np.minimum(a[:, None] + j, len(v) - 1)], np.inf), axis=1)
    i = np.arange(len(a))
    lo, hi = rows[i, np.maximum((n - 1) // 2, 0)], rows[i, np.minimum(n // 2, m - 1)]
    med = np.where(n % 2 == 1, lo, (lo + hi) / 2.0)
    nans = np.concatenate([[0], np.cumsum(np.isnan(v))])
    med[nans[b] - nans[a] > 0] = np.nan   # np.median of a slice holding NaN
    return np.where(n > 0, med, np.nan), n


def _spots(P: np.ndarray, smooth: np.ndarray, background: float, fy: np.ndarray, fx: np.ndarray,
           band: np.ndarray) -> tuple[float, bool]:
    """The Bragg spots in a band of the spectrum: their mean frequency, and whether they are 2-D.

    The frequency: the local maxima of the raw spectrum P in the band within a
    factor 3 of the strongest (at most 6: a hexagonal lattice has 3 in a half
    plane, two grains of it 6), each located to a fraction of a frequency bin by a
    parabola through log P; their power-weighted mean (cycles/px). 2-D: the local
    maxima of the smoothed spectrum standing REGULARITY_PACKING times above the
    ring's background, and at least a tenth of the strongest (the window's
    leakage from one spot stays below that), point in two directions at least 30
    degrees apart (spots along one direction are stripes).
    """
    ins = np.where(band, smooth, 0.0)
    level = max(REGULARITY_PACKING * background, 0.1 * float(ins.max()))   # and a tenth of the strongest
    top = (ins == _max3(ins)) & band & (ins >= level)
    ry, rx = np.nonzero(top)
    theta = np.degrees(np.arctan2(fy[ry, 0], fx[0, rx])) % 180.0
    apart = np.abs(theta[:, None] - theta[None, :]) % 180.0
    two_d = bool((np.minimum(apart, 180.0 - apart) >= 30.0).any())
    inb = np.where(band, P, 0.0)
    peak = (inb == _max3(inb)) & band & (inb >= inb.max() / 3.0)
    rows, cols = np.nonzero(peak)
    order = np.argsort(inb[rows, cols])[::-1][:6]
    rows, cols = rows[order], cols[order]
    h, w = P.shape
    logp = np.log(np.maximum(P, 1e-30))
    dfy, dfx = fy[1, 0] - fy[0, 0], fx[0, 1] - fx[0, 0]
    f, wt = [], []
    for r, c in zip(rows.tolist(), cols.tolist()):
        y, x = float(fy[r, 0]), float(fx[0, c])
        if 0 < r < h - 1:
            a, b, e = logp[r - 1, c], logp[r, c], logp[r + 1, c]
            if a - 2 * b + e < 0:
                y += dfy * float(np.clip(0.5 * (a - e) / (a - 2 * b + e), -0.5, 0.5))
        if 0 < c < w - 1:
            a, b, e = logp[r, c - 1], logp[r, c], logp[r, c + 1]
            if a - 2 * b + e < 0:
                x += dfx * float(np.clip(0.5 * (a - e) / (a - 2 * b + e), -0.5, 0.5))
        f.append(np.hypot(y, x))
        wt.append(P[r, c])
    if not f:
        return float("nan"), False
    return float(np.average(f, weights=wt)), two_d


def _max3(a: np.ndarray) -> np.ndarray:
    """The maximum over each 3 x 3 neighbourhood, the border repeated (scipy maximum_filter, mode "nearest")."""
    return cv2.dilate(np.ascontiguousarray(a), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)


def _first_peak(reg: np.ndarray) -> int:
    """The lowest radius whose regularity is a local maximum above the packing level, else the highest.

    The higher orders of a lattice lie at sqrt(3), 2, sqrt(7) ... times its first ring.
    """
    strong = np.flatnonzero(reg >= REGULARITY_PACKING)
    if not len(strong):
        return int(np.argmax(reg))
    i = int(strong[0])
    while i + 1 < len(reg) and reg[i + 1] > reg[i]:
        i += 1
    return i


def _spectral_peak(g: np.ndarray, roi: np.ndarray | None):
    """(spacing px, regularity, "spots" or "ring") of the first strong peak of g's power spectrum."""
    h, w = g.shape
    n = min(h, w)
    k_lo = MIN_CELLS_ACROSS
    k_hi = int(n / MIN_PERIOD)
    if k_hi <= int(np.ceil(k_lo * SIDE_FAR)) + 1:
        return float("nan"), 0.0, "the image is too small to show a packing"
    win = np.outer(np.hanning(h), np.hanning(w)).astype(np.float32)
    if roi is not None and roi.any():
        win *= roi
        g = g - np.float32(g[roi].mean())
    else:
        g = g - np.float32(g.mean())
    raw = np.abs(np.fft.rfft2(g * win)) ** 2
    raw = np.fft.fftshift(raw, axes=0).astype(np.float32)
    floor = 1e-12 * float(raw.max())   # relative: round-off of an exactly periodic image
    if not floor > 0:
        return float("nan"), 0.0, "the image is uniform"
    P = cv2.blur(raw, (3, 3), borderType=cv2.BORDER_REFLECT)   # tames the speckle of a periodogram
    fy = np.fft.fftshift(np.fft.fftfreq(h))[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    radius = np.hypot(fy, fx) * n
    ring = np.rint(radius).astype(np.int64)
    n_rings = min(n // 2, int(k_hi * SIDE_FAR) + 3)
    _, low, mx = _ring_stats(P, ring, n_rings)
    k = np.arange(k_lo, k_hi + 1)
    # the spectrum is read above a noise floor 60 dB under its strongest ring (about that of an
    # 8-bit photo), not down to the window's leakage in a noise-free synthetic image
    low = np.maximum(low, 1e-6 * float(mx[k].max()))
    contrast = mx / low                                    # Bragg spots: a ring's maximum over its background
    spot = contrast[k] / np.maximum(_side_level(contrast, k), 1e-30)
    ring_peak = low[k] / _side_level(low, k)               # a whole ring raised: an amorphous packing
    reg = np.maximum(spot, ring_peak)
    i = _first_peak(reg)
    # the 3 x 3 smoothing spreads a spot over the next ring out: look one ring further in
    j = int(k[i])
    f, two_d = _spots(raw, P, float(low[j]), fy, fx, (ring >= j - 1) & (ring <= j + 1))
    kk = float("nan")
    if two_d:
        kk = n * f   # the spots locate the peak best, also on a ring raised around them
    elif spot[i] >= ring_peak[i]:   # spots in one direction are stripes: only a raised ring counts
        reg = ring_peak
        i = _first_peak(reg)
    how = "spots" if np.isfinite(kk) else "ring"
    if not np.isfinite(kk):
        j = int(k[i])
        kk = float(j)
        a, b, c = low[j - 1], low[j], low[j + 1]
        if a - 2 * b + c < 0:   # parabola through the ring's peak and its two neighbours
            kk += float(np.clip(0.5 * (a - c) / (a - 2 * b + c), -0.5, 0.5))
        # then the centroid of the ring's power above its background, 1.5 rings either side
        near = np.abs(radius - kk) <= 1.5
        wt = np.maximum(raw[near] - low[j], 0.0)
        if wt.sum() > 0:
            kk = float(np.average(radius[near], weights=wt))
    period = n / kk     # pixels, across the rows of cells
    return float(2.0 / SQ3 * period), float(reg[i]), how


def _evidence(g: np.ndarray, roi: np.ndarray | None):
    """The spectral peak of the image or of its gradient magnitude: (spacing, regularity, how, which).

    The image's own spectrum is read first: it carries a comb's Bragg spots well
    when the cells have fine texture (which the gradient stresses), and it has
    none of the gradient's harmonics. When it shows no packing, the gradient's
    spectrum is read and kept if its peak is higher: it carries the spots best
    when a few large cells of random fill dominate the image's spectrum (the
    edges of the fills lie on the walls, so they are periodic too).
    """
    H, W = g.shape
    s = min(1.0, float(np.sqrt(EVIDENCE_PIXELS / (H * W))))
    if s < 1.0:   # one reduced copy for both spectra
        size = (max(8, int(round(W * s))), max(8, int(round(H * s))))
        g = cv2.resize(g, size, interpolation=cv2.INTER_AREA)
        if roi is not None:
            roi = cv2.resize(roi.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
        s = g.shape[1] / W
    gs = cv2.GaussianBlur(g, (0, 0), 1.0)
    grad = cv2.magnitude(cv2.Sobel(gs, cv2.CV_32F, 1, 0), cv2.Sobel(gs, cv2.CV_32F, 0, 1))
    spacing, reg, how = _spectral_peak(g, roi)
    if reg >= REGULARITY_PACKING:   # the image's own spectrum first (the gradient's has harmonics)
        return spacing / s, reg, how, "image"
    spacing2, reg2, how2 = _spectral_peak(grad, roi)
    if reg2 > reg:
        return spacing2 / s, reg2, how2, "gradient"
    return spacing / s, reg, how, "image"


def packing_evidence(grey, *, roi=None) -> PackingEvidence:
    """Decide whether a scene is a packing of walled cells, and measure its spacing.

    The power spectrum of the image (on a copy of at most 0.5 MP, Hann-windowed,
    smoothed over 3 x 3 frequencies, read above a floor 60 dB under its
    strongest ring) is summarised ring by ring (radius = spatial frequency). A
    lattice of cells (a comb) puts sharp Bragg spots on one ring, far above the
    ring's background (lower quartile), in at least two directions (spots along
    one direction are stripes); an amorphous packing of nearly equal cells (a
    foam) raises the whole ring's background above its neighbours'. Crack
    networks, whose cells vary in size and shape, do neither. The regularity is
    the larger of the two peak heights, each relative to the same statistic at
    radii 1.15-1.5 times smaller and larger, at the lowest-frequency peak above
    :data:`REGULARITY_PACKING` (or the highest peak when there is none). The
    spacing comes from that peak, located to a fraction of a frequency bin on
    the spots of the unsmoothed spectrum. When the image's spectrum shows no
    packing, that of its gradient magnitude is read the same way, and kept if its
    peak is higher (a few large cells of random fill show best there).
    About 0.15 s at one megapixel.

    Parameters
    ----------
    grey : (H, W) array
        Grey image (uint8, uint16, or float in [0, 1]).
    roi : (H, W) bool, optional

    Returns
    -------
    PackingEvidence

    Examples
    --------
    >>> yy, xx = np.mgrid[0:128, 0:128]
    >>> a = 2 * np.pi / 16.0                # hexagonal lattice, rows 16 px apart
    >>> img = sum(np.cos(a * (xx * np.cos(t) + yy * np.sin(t))) for t in (0, np.pi / 3, 2 * np.pi / 3))
    >>> ev = packing_evidence(img)
    >>> ev.is_packing, round(ev.spacing * 3 ** 0.5 / 2, 1)   # rows 16 px apart: spacing 16 * 2/√3
    (True, 16.0)
    >>> packing_evidence(np.random.default_rng(0).random((128, 128))).is_packing
    False
    """
    g = _grey(grey)
    r = _roi(roi, g.shape)
    spacing, reg, how, which = _evidence(g, r)
    if not np.isfinite(spacing):
        return PackingEvidence(float(spacing), 0.0, False, how)
    ok = reg >= REGULARITY_PACKING
    what = "Bragg spots of a lattice" if how == "spots" else "a ring of equal cells"
    reason = (f"{'a packing' if ok else 'not a packing'}: the {which}'s spectral peak is {reg:.1f} times its "
              f"surroundings ({what}; a packing needs {REGULARITY_PACKING:g}), at a cell spacing of "
              f"{spacing:.1f} px")
    return PackingEvidence(float(spacing), float(reg), bool(ok), reason)


def _hessian_walls(g: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Light-ridge and dark-groove strength at scale sigma (σ-normalised Hessian eigenvalues)."""
    from skimage.feature import hessian_matrix, hessian_matrix_eigvals

    # mirrored at the frame: a cell cut by it is no wall there
    Hm = hessian_matrix(g, sigma=sigma, mode="reflect", order="rc", use_gaussian_derivatives=False)
    l1, l2 = hessian_matrix_eigvals(Hm)   # l1 >= l2
    light = np.maximum(-l2, 0.0) * sigma**2
    dark = np.maximum(l1, 0.0) * sigma**2
    return light.astype(np.float32), dark.astype(np.float32)


def _ellipse_axes(labels: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Major and minor axis lengths (2 sd) of each label 1..n's pixel cloud."""
    flat = labels.ravel()
    yy, xx = np.divmod(np.arange(flat.size), labels.shape[1])
    c = np.bincount(flat, minlength=n + 1).astype(float)
    c[c == 0] = 1
    my, mx = np.bincount(flat, yy, n + 1) / c, np.bincount(flat, xx, n + 1) / c
    syy = np.bincount(flat, yy * yy.astype(float), n + 1) / c - my**2
    sxx = np.bincount(flat, xx * xx.astype(float), n + 1) / c - mx**2
    sxy = np.bincount(flat, yy * xx.astype(float), n + 1) / c - my * mx
    tr, det = sxx + syy, sxx * syy - sxy**2
    disc = np.sqrt(np.maximum(tr**2 / 4 - det, 0))
    return 2 * np.sqrt(np.maximum(tr / 2 + disc, 0)), 2 * np.sqrt(np.maximum(tr / 2 - disc, 0))


def _marker_map(g: np.ndarray, light: np.ndarray, dark: np.ndarray, d: float, roi: np.ndarray | None):
    """Cell-interior evidence: blob contrast at the cell scale, minus nearness to the walls."""
    sb = BLOB_SIGMA * d
    # σ²-normalised Laplacian of Gaussian: strong at the centre of a dark hole or a light dome alike
    blob = np.abs(cv2.Laplacian(cv2.GaussianBlur(g, (0, 0), sb), cv2.CV_32F)) * np.float32(sb * sb)
    near = cv2.GaussianBlur(np.maximum(light, dark), (0, 0), WALL_BLUR * d)

    def unit(a):
        top = float(np.percentile(a if roi is None else a[roi], 90))
        return a / np.float32(top) if top > 0 else a

    return unit(blob) - np.float32(WALL_WEIGHT) * unit(near)


def _relabel(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Labels renumbered 1..n in order (0 stays 0), and the n cell areas."""
    count = np.bincount(labels.ravel())
    count[0] = 0
    keep = np.flatnonzero(count > 0)
    remap = np.zeros(len(count), np.int32)
    remap[keep] = np.arange(1, len(keep) + 1, dtype=np.int32)
    return remap[labels], count[keep].astype(np.float64)


def packing_partition(grey, *, roi=None, cell_size: float | None = None) -> PackingPartition:
    """Segment a packing of walled cells (comb, foam) into cells that tile the image.

    1. The cell spacing d is measured from the power spectrum
       (:func:`packing_evidence`), unless `cell_size` gives it.
    2. Walls: light ridges and dark grooves at the wall scale (Hessian
       eigenvalues at σ = d/16). Comb walls are light lines between dark open
       cells and faint grooves between two light capped ones.
    3. Markers, one per cell: the maxima, at least 0.3 d apart, of the
       cell-interior evidence: the contrast of the cell's fill at the cell
       scale (|LoG| at 0.3 d: dark holes and light domes alike) minus six times
       the wall evidence smoothed over 0.15 d (each over its 90th percentile).
    4. A compact watershed floods the wall landscape (light ridges plus half
       the grooves) from the markers: every pixel gets a cell and the cells meet
       on the walls, or near the bisector of two markers where no wall shows.
    5. Cells of at least 1.6 median areas that are elongated (axes ratio >= 1.5:
       two cells whose wall was missed) are split in two, and cells below 0.3
       median areas are merged into the neighbour across their weakest wall.

    Scenes whose cells are more than 32 px apart are segmented on a reduced
    copy (cells 32 px apart) and the labels enlarged back. A cell cut by the
    frame (or the ROI edge) to a sliver less than about 0.2 d wide gets no
    marker: its pixels go to the whole cell beside it, which then touches the
    frame and is not interior. About 2.3 s for a 1.7 MP comb of 3000 cells
    (most of it the watershed).

    Parameters
    ----------
    grey : (H, W) array
        Grey image (uint8, uint16 or float in [0, 1]).
    roi : (H, W) bool, optional
        Pixels outside it are label 0.
    cell_size : float, optional
        Square root of the cell area, pixels (as :attr:`CellPartition.cell_size`);
        the spacing is then that of a hexagonal packing of such cells,
        ``cell_size * sqrt(2 / sqrt(3))``. Default: measured.

    Returns
    -------
    PackingPartition
        A :class:`~crackvision.image.skeleton.CellPartition` (labels 1..n tiling
        the ROI, ``cell_size`` = sqrt of the median cell area, ``stages``,
        ``ground_areas`` = the cell areas, the walls being shared out) with the
        spacing and the wall width used (the ``crack_width`` to give
        :func:`~crackvision.image.graph.mosaic_from_labels`).

    Raises
    ------
    ParameterError
        Bad input, or no cell spacing could be measured.
    NoInteriorCellsError
        If no cell centre was found.

    Examples
    --------
    >>> from scipy.spatial import cKDTree
    >>> i, j = np.mgrid[-6:10, -1:11].reshape(2, -1)
    >>> centres = np.column_stack([20 * i + 10 * j, 10 * np.sqrt(3) * j])   # hexagonal, 20 px apart
    >>> yy, xx = np.mgrid[0:160, 0:160]
    >>> dist, _ = cKDTree(centres).query(np.column_stack([xx.ravel(), yy.ravel()]) + 0.5, k=2)
    >>> img = np.where(dist[:, 1] - dist[:, 0] < 2, 0.9, 0.3).reshape(160, 160)   # light walls 2 px thick
    >>> p = packing_partition(img)
    >>> round(p.spacing), bool((p.labels > 0).all())
    (20, True)
    >>> from crackvision.image.graph import mosaic_from_labels
    >>> m, _ = mosaic_from_labels(p.labels, crack_width=p.wall_width)
    >>> int(m.interior.sum()), sorted(set(m.cell_sizes[m.interior].tolist()))   # 52 whole hexagons
    (52, [6])
    """
    from skimage.feature import peak_local_max
    from skimage.segmentation import watershed

    g0 = _grey(grey)
    r0 = _roi(roi, g0.shape)
    stages: dict[str, str] = {}
    H, W = g0.shape
    d0, how = _cell_spacing(g0, r0, cell_size)
    stages["cell_spacing"] = f"run ({d0:.1f} px {how})"
    if d0 < 4.0:
        raise ParameterError(f"cells {d0:.1f} px apart are too small to segment")
    s = min(1.0, WORK_SPACING / d0)
    if s < 1.0:
        dsize = (max(8, int(round(W * s))), max(8, int(round(H * s))))
        g = cv2.resize(g0, dsize, interpolation=cv2.INTER_AREA)
        r = None
        if r0 is not None:
            cover = cv2.resize(r0.astype(np.float32), dsize, interpolation=cv2.INTER_AREA)
            r = cover >= 0.5 if (cover >= 0.5).any() else cover > 0
        s = g.shape[1] / W
        stages["working_scale"] = f"run ({s:.3f}: cells {d0 * s:.0f} px apart)"
    else:
        g, r = g0, r0
        stages["working_scale"] = "skipped: full resolution"
    d = d0 * s
    if r is not None:   # no false walls along the ROI edge
        g = g.copy()
        g[~r] = np.float32(np.median(g[r]))
    sigma = max(0.7, WALL_SIGMA * d)
    light, dark = _hessian_walls(g, sigma)
    stages["walls"] = f"run (light ridges and dark grooves: Hessian eigenvalues at σ = {sigma:.2f} px = d/16)"
    evidence = _marker_map(g, light, dark, d, r)
    min_dist = max(1, int(round(MARKER_SPACING * d)))
    peaks = peak_local_max(evidence, min_distance=min_dist, exclude_border=False,
                           labels=None if r is None else r.astype(np.uint8))
    if len(peaks) == 0:
        raise NoInteriorCellsError("no cell centre was found in the packing")
    markers = np.zeros(g.shape, np.int32)
    markers[peaks[:, 0], peaks[:, 1]] = np.arange(1, len(peaks) + 1, dtype=np.int32)
    stages["markers"] = (f"run ({len(peaks)} markers: fill contrast at {BLOB_SIGMA * d:.1f} px minus the "
                         f"wall evidence smoothed over {WALL_BLUR * d:.1f} px, maxima {min_dist} px apart)")
    land = cv2.GaussianBlur(light + np.float32(DARK_WEIGHT) * dark, (0, 0), sigma / 2)
    top = float(np.percentile(land if r is None else land[r], 95))
    land = land / np.float32(top if top > 0 else 1.0)
    labels = watershed(land, markers, mask=r, compactness=COMPACTNESS / d)
    stages["watershed"] = (f"run (compact watershed on the wall ridge response, compactness "
                           f"{COMPACTNESS:g}/d)")
    labels, n_split, n_merged = _split_and_merge(labels, land, d)
    stages["split_merge"] = (f"run (split {n_split} elongated cells of {SPLIT_AREA:g} median areas or more; "
                             f"merged {n_merged} fragments below {MERGE_AREA:g})" if n_split or n_merged
                             else "skipped: no elongated oversized cell and no fragment")
    if s < 1.0:
        labels = cv2.resize(labels.astype(np.int32), (W, H), interpolation=cv2.INTER_NEAREST)
        if r0 is not None:
            labels[~r0] = 0
            hole = r0 & (labels == 0)   # ROI pixels the reduced ROI missed: the nearest cell's
            if hole.any():
                from scipy import ndimage as ndi

                idx = ndi.distance_transform_edt(labels == 0, return_distances=False, return_indices=True)
                labels[hole] = labels[idx[0][hole], idx[1][hole]]
    labels, areas = _relabel(labels)
    if len(areas) == 0:
        raise NoInteriorCellsError("no cell was found in the packing")
    stages["packing"] = (f"run (cell spacing {d0:.1f} px; {len(peaks)} markers; {len(areas)} cells; "
                         "watershed on the wall ridge response)")
    return PackingPartition(labels.astype(np.int32, copy=False), len(areas), float(np.sqrt(np.median(areas))),
                            stages, areas, spacing=float(d0), wall_width=float(WALL_WIDTH * d0))


def lattice_cells(mosaic, spacing: float) -> tuple[np.ndarray, float]:
    """Which cells of a packing's mosaic sit on its lattice, and the tolerance used.

    Neighbouring cells of a packing have their centres one spacing apart: in a
    comb, six neighbours each. Where the segmentation found no walls (a band of
    capped honey whose caps hide them), followed texture, or cut an object lying
    on the packing (a bee, the wooden frame), the cells are irregular, and their
    neighbours' centres are not that far apart. Two cells sharing an edge are
    lattice neighbours when the distance of their centroids is within the
    tolerance of the typical one: the middle of the shortest half of the log
    distances over all neighbouring pairs (the shorth, where the lattice's pairs
    concentrate however many others follow texture). The tolerance is
    :data:`LATTICE_TOLERANCE` (15 %), or :data:`LATTICE_SPREAD` (3) standard
    deviations read from the shorth's width (0.6745 σ each side for a normal spread)
    when those spread wider (an amorphous packing such as a foam). The lattice is the 3-core of the graph of
    lattice neighbours: cells with fewer than three lattice neighbours on the lattice
    are peeled off, repeatedly. (A perfect hexagonal patch is its own 3-core, down to
    its corners; a higher core would unravel it from the corners.)

    Parameters
    ----------
    mosaic : Mosaic
        The packing's mosaic.
    spacing : float
        The cell spacing (centre to centre), in the mosaic's units: distances are
        read relative to it (a scale only; the typical distance is measured).

    Returns
    -------
    on : (F,) bool
        True for cells on the lattice.
    tolerance : float
        The relative tolerance used (0.15 or more).

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> m = hexagon_lattice(8, 8, side=10.0)
    >>> on, tol = lattice_cells(m, 10.0 * 3 ** 0.5)
    >>> bool(on[m.interior].all()), tol
    (True, 0.15)
    """
    F = mosaic.n_cells
    ec = np.asarray(mosaic.edge_cells, np.int64)
    ec = ec[(ec >= 0).all(axis=1) & (ec[:, 0] != ec[:, 1])]
    ec = np.unique(np.sort(ec, axis=1), axis=0)   # one pair per two neighbouring cells
    if len(ec) == 0:
        return np.zeros(F, bool), LATTICE_TOLERANCE
    c = np.asarray(mosaic.cell_centroids, np.float64)
    r = np.log(np.maximum(np.hypot(*(c[ec[:, 0]] - c[ec[:, 1]]).T), 1e-12) / float(spacing))
    # the shortest half of the log distances (the shorth): where the lattice's pairs concentrate, however
    # many of the others follow texture; its half-width is 0.6745 standard deviations of a normal spread
    r_sorted = np.sort(r)
    h = (len(r) + 1) // 2
    widths = r_sorted[h - 1:] - r_sorted[:len(r) - h + 1]
    k = int(np.argmin(widths))
    centre = float(0.5 * (r_sorted[k] + r_sorted[k + h - 1]))
    spread = float(widths[k]) / 2 / 0.6745
    tol = max(float(np.log1p(LATTICE_TOLERANCE)), LATTICE_SPREAD * spread)
    a, b = ec[np.abs(r - centre) <= tol].T
    on = np.ones(F, bool)
    while True:   # peel: every pass removes at least one cell, or stops
        both = on[a] & on[b]
        degree = np.bincount(a[both], minlength=F) + np.bincount(b[both], minlength=F)
        peeled = on & (degree < LATTICE_NEIGHBOURS)
        if not peeled.any():
            break
        on &= ~peeled
    return on, float(np.expm1(tol))


def _cell_spacing(g0, r0, cell_size) -> tuple[float, str]:
    """The centre spacing d of the packing, pixels (measured, or from the cell size given), and how it was found."""
    if cell_size is None:
        ev = packing_evidence(g0, roi=r0)
        if not np.isfinite(ev.spacing):
            raise ParameterError(f"cannot measure a cell spacing: {ev.reason}")
        how = f"from the power spectrum ({ev.regularity:.1f} times its surroundings"
        how += ")" if ev.is_packing else ": the scene looks like no packing)"
        return ev.spacing, how
    try:
        size = float(cell_size)
    except (TypeError, ValueError):
        size = float("nan")
    if not (np.isfinite(size) and size > 0):
        raise ParameterError(f"cell_size must be a positive number of pixels, got {cell_size!r}")
    return size * float(np.sqrt(2.0 / SQ3)), f"from the cell size given ({size:.1f} px)"


def _split_and_merge(labels: np.ndarray, land: np.ndarray, d: float) -> tuple[np.ndarray, int, int]:
    """Split oversized elongated cells in two; merge small fragments into a neighbour."""
    from skimage.segmentation import watershed

    labels = labels.copy()
    n = int(labels.max())
    area = np.bincount(labels.ravel(), minlength=n + 1).astype(np.float64)
    med = float(np.median(area[1:][area[1:] > 0]))
    major, minor = _ellipse_axes(labels, n)
    big = np.flatnonzero((area >= SPLIT_AREA * med) & (major >= SPLIT_ELONGATION * np.maximum(minor, 1e-9)))
    big = big[big > 0]
    n_split = 0
    if len(big):
        from scipy import ndimage as ndi

        objs = ndi.find_objects(labels)
        nxt = n + 1
        for f in big:
            sl = objs[f - 1]
            m = labels[sl] == f
            pts = np.argwhere(m).astype(np.float64)
            c = pts.mean(axis=0)
            axis = np.linalg.eigh(np.cov(pts.T))[1][:, -1]
            side = (pts - c) @ axis >= 0
            mk = np.zeros(m.shape, np.int32)
            for lab_id, half in ((1, pts[~side]), (2, pts[side])):
                # the pixel of each half nearest to that half's centroid
                q = half[np.argmin(np.hypot(*(half - half.mean(axis=0)).T))].astype(int)
                mk[q[0], q[1]] = lab_id
            sub = watershed(land[sl], mk, mask=m, compactness=COMPACTNESS / d)
            view = labels[sl]
            view[sub == 2] = nxt
            nxt += 1
            n_split += 1
        n = int(labels.max())
        area = np.bincount(labels.ravel(), minlength=n + 1).astype(np.float64)
    small = (area > 0) & (area < MERGE_AREA * med)
    small[0] = False
    n_merged = 0
    if small.any():
        # each fragment joins the (not small) neighbour across the weakest wall: the lowest mean
        # landscape along their shared boundary
        la, lb, lv = [], [], []
        for a, b, va, vb in ((labels[:, :-1], labels[:, 1:], land[:, :-1], land[:, 1:]),
                             (labels[:-1, :], labels[1:, :], land[:-1, :], land[1:, :])):
            cut = (a != b) & (a > 0) & (b > 0)
            x, y, v = a[cut], b[cut], 0.5 * (va[cut] + vb[cut])
            la += [x, y]
            lb += [y, x]
            lv += [v, v]
        la, lb, lv = np.concatenate(la), np.concatenate(lb), np.concatenate(lv)
        sel = small[la] & ~small[lb]
        if sel.any():
            key = la[sel].astype(np.int64) * (n + 1) + lb[sel]
            uk, inv = np.unique(key, return_inverse=True)
            wall = np.bincount(inv, lv[sel]) / np.bincount(inv)
            ua, ub = uk // (n + 1), uk % (n + 1)
            order = np.lexsort((wall, ua))
            ua, ub = ua[order], ub[order]
            first = np.concatenate([[True], ua[1:] != ua[:-1]])
            remap = np.arange(n + 1)
            remap[ua[first]] = ub[first]
            n_merged = int(first.sum())
            labels = remap[labels]
    return labels, n_split, n_merged
