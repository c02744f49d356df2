"""Crack evidence: a multi-scale ridge (valley) response that tells a crack from texture.

A crack is a line: across it the intensity has a narrow minimum (dark cracks), along
it almost none. The Hessian of the image smoothed at scale σ has then one large
positive eigenvalue λ₁ (across) and one near zero λ₂ (along); a dark speck or a
grain has two large positive ones, a shading gradient none. The response at σ is

    R_σ = σ² · λ₁ · exp(−(λ₂⁺ / λ₁)² / (2 β²)),   λ₁ > 0, β = 0.5

(λ₂⁺ = max(λ₂, 0): a saddle, as in a junction, is not penalised; the blob term is
Frangi's). σ² makes the responses of different scales comparable; the maximum over
σ ∈ [max(0.7, w/6), w] (w the measured crack width, four scales in geometric steps)
is kept. For a dark bar of depth c and width w the maximum lies at σ = w/2 and is
2 e^(−1/2) / √(2π) · c ≈ 0.484 c, so :func:`ridge_response` divides by 0.484 times
the crack contrast: a crack as dark as the typical crack and as wide as w reads 1,
a faint crack of half that contrast 0.5, texture and grain much less.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["RidgeResponse", "ridge_response", "ridge_scales", "crack_contrast", "ridge_mask", "line_evidence", "line_kernel", "evidence_mask", "CrackEvidence", "crack_evidence", "LINE_WIDTHS",
           "MIN_EVIDENCE", "TEXTURE_LINE_WIDTHS", "line_mass", "polarity_evidence", "PolarityEvidence",
           "evidence_support"]

BAR_PEAK = 2.0 * np.exp(-0.5) / np.sqrt(2.0 * np.pi)   # scale-normalised peak response of a unit bar
BLOB_BETA = 0.5


@dataclass(frozen=True)
class RidgeResponse:
    """Result of :func:`ridge_response`.

    Attributes
    ----------
    strength : (H, W) float32
        Ridge strength in units of the crack contrast (≈ 1 on a typical crack, 0
        off lines).
    scale : (H, W) float32
        The σ (pixels) at which each pixel's strength peaked.
    contrast : float
        The crack contrast used to normalise (intensity units of the input).
    scales : tuple of float
        The σ values tried.
    across_cos2, across_sin2 : (H, W) float32
        cos 2φ and sin 2φ of the direction φ across the line at each pixel's best scale
        (for :func:`line_evidence`).
    """

    strength: np.ndarray
    scale: np.ndarray
    contrast: float
    scales: tuple
    across_cos2: np.ndarray | None = None
    across_sin2: np.ndarray | None = None


def ridge_scales(crack_width: float) -> tuple[float, ...]:
    """The four σ (pixels) of the ridge response for cracks about `crack_width` wide.

    Examples
    --------
    >>> [round(s, 2) for s in ridge_scales(6.0)]
    [1.0, 1.82, 3.3, 6.0]
    """
    w = float(crack_width)
    lo, hi = max(0.7, w / 6.0), max(w, 1.0)
    return tuple(float(s) for s in np.geomspace(lo, max(hi, lo), 4))


def _hessian_line(g: np.ndarray, sigma: float, buf: list | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """σ²-normalised line measure of `g` (valleys positive) at one scale, and cos 2φ, sin 2φ of its direction.

    `buf`: eleven float32 arrays of `g`'s shape to compute in (the results are three of
    them), so that the scales of :func:`ridge_response` reuse their memory.
    """
    if buf is None:
        buf = [np.empty(g.shape, np.float32) for _ in range(11)]
    s, dxx, dyy, dxy, half, diff, root, l1, c2, s2, out = buf
    cv2.GaussianBlur(g, (0, 0), sigma, dst=s)
    # a 3x3 Sobel second derivative is [1, -2, 1] across times [1, 2, 1] along: 4 times d²/dx²
    cv2.Sobel(s, cv2.CV_32F, 2, 0, dst=dxx, ksize=3, scale=0.25)
    cv2.Sobel(s, cv2.CV_32F, 0, 2, dst=dyy, ksize=3, scale=0.25)
    cv2.Sobel(s, cv2.CV_32F, 1, 1, dst=dxy, ksize=3, scale=0.25)
    cv2.addWeighted(dxx, 0.5, dyy, 0.5, 0.0, dst=half)
    cv2.addWeighted(dxx, 0.5, dyy, -0.5, 0.0, dst=diff)
    cv2.magnitude(diff, dxy, magnitude=root)
    cv2.add(half, root, dst=l1)
    l2 = cv2.max(cv2.subtract(half, root, dst=dxx), 0.0, dst=dxx)
    # doubled angle of the direction across the line (the eigenvector of l1)
    inv_root = np.divide(1.0, cv2.max(root, 1e-12, dst=dyy), out=dyy)
    cv2.multiply(diff, inv_root, dst=c2)
    cv2.multiply(dxy, inv_root, dst=s2)
    pos = cv2.max(l1, 0.0, dst=l1)
    ratio = cv2.multiply(l2, np.divide(1.0, cv2.max(pos, 1e-12, dst=s), out=s), dst=l2)
    blob = cv2.exp(cv2.multiply(ratio, ratio, dst=ratio, scale=-0.5 / (BLOB_BETA * BLOB_BETA)), dst=ratio)
    return cv2.multiply(pos, blob, dst=out, scale=float(sigma * sigma)), c2, s2


def ridge_response(dark: np.ndarray, crack_width: float, *, contrast: float,
                   roi: np.ndarray | None = None) -> RidgeResponse:
    """Multi-scale valley response of an image whose cracks are dark.

    Parameters
    ----------
    dark : (H, W) float
        The photo with cracks dark (the flattened image of
        :func:`~crackvision.image.mask.crack_mask`).
    crack_width : float
        Measured crack width w, pixels: the scales run from max(0.7, w/6) to w.
    contrast : float
        Ground minus crack intensity of a typical crack (same units as `dark`).
    roi : (H, W) bool, optional
        Strength is 0 outside.

    Returns
    -------
    RidgeResponse

    Examples
    --------
    >>> g = np.ones((60, 60), np.float32); g[:, 28:32] = 0.0   # a dark crack 4 px wide
    >>> r = ridge_response(g, 4.0, contrast=1.0)
    >>> bool(r.strength[30, 29] > 0.8), bool(r.strength[30, 10] < 0.01)
    (True, True)
    >>> yy, xx = np.mgrid[:60, :60]
    >>> g2 = np.where(np.hypot(yy - 30, xx - 30) < 3, 0.0, 1.0).astype(np.float32)   # a round speck
    >>> float(ridge_response(g2, 4.0, contrast=1.0).strength.max()) < 0.5   # less than half a crack
    True
    """
    g = np.ascontiguousarray(dark, dtype=np.float32)
    scales = ridge_scales(crack_width)
    best = np.zeros(g.shape, np.float32)
    at = np.full(g.shape, scales[0], np.float32)
    cos2 = np.zeros(g.shape, np.float32)
    sin2 = np.zeros(g.shape, np.float32)
    buf = [np.empty(g.shape, np.float32) for _ in range(11)]   # one set of work arrays for every scale
    for s in scales:
        r, c2, s2 = _hessian_line(g, s, buf)
        better = cv2.compare(r, best, cv2.CMP_GT)   # 255 where this scale responds more
        cv2.copyTo(r, better, best)
        level = buf[4]   # a work array free until the next scale: σ where this scale responds more
        level.fill(s)
        cv2.copyTo(level, better, at)
        cv2.copyTo(c2, better, cos2)
        cv2.copyTo(s2, better, sin2)
    c = float(contrast) if contrast > 0 else 1.0
    best *= np.float32(1.0 / (BAR_PEAK * c))
    if roi is not None:
        best[~roi] = 0.0
    return RidgeResponse(best, at, c, scales, cos2, sin2)


def crack_contrast(dark: np.ndarray, mask: np.ndarray, roi: np.ndarray | None = None) -> float:
    """Median ground intensity minus median crack intensity (cracks dark).

    Examples
    --------
    >>> g = np.ones((40, 40), np.float32); m = np.zeros((40, 40), bool); m[:, 18:22] = True; g[m] = 0.25
    >>> crack_contrast(g, m)
    0.75
    """
    inside = mask if roi is None else (mask & roi)
    outside = ~mask if roi is None else (~mask & roi)
    if not inside.any() or not outside.any():
        return 0.0
    a, b = dark[outside], dark[inside]
    return float(np.median(a[:: max(1, a.size // 300_000)]) - np.median(b[:: max(1, b.size // 300_000)]))


def ridge_mask(strength: np.ndarray, *, low: float, high: float) -> np.ndarray:
    """Pixels whose ridge strength exceeds `low` and that connect (8-neighbours) to one above `high`.

    Examples
    --------
    >>> s = np.zeros((10, 10), np.float32); s[5, 1:9] = 0.3; s[5, 4] = 0.9; s[1, 1:4] = 0.3
    >>> int(ridge_mask(s, low=0.2, high=0.6).sum())   # the weak line touching a strong pixel, not the other
    8
    """
    weak = (strength > low).astype(np.uint8)
    n, lab = cv2.connectedComponents(weak, connectivity=8)
    strong = np.zeros(n, bool)
    strong[lab[strength > high]] = True
    strong[0] = False
    return strong[lab]


LINE_ORIENTATIONS = 12
# The line evidence averages the ridge strength over segments this many crack widths long;
# over texture (where the threshold read grain or lichen), twice as long: texture's ridges are short.
LINE_WIDTHS = 4.0
TEXTURE_LINE_WIDTHS = 8.0
# Hysteresis levels of the evidence mask, in robust standard deviations above the scene's median.
EVIDENCE_LOW, EVIDENCE_HIGH = 2.0, 3.0
# No level of evidence is below this share of a typical crack's (strength 1): on a clean
# scene the texture's spread is nil, and the blur around every crack would pass.
MIN_EVIDENCE = 0.25


def line_evidence(ridge: RidgeResponse, length: float) -> np.ndarray:
    """Ridge strength averaged along straight lines of `length` pixels, the best of 12 directions.

    Each pixel's strength is shared between the directions by how well its line
    points along them (cos² of the angle), then averaged over a segment of `length`
    in each direction; the maximum over directions is kept. Along a crack longer than
    `length` (straight or gently curved) this is about its ridge strength; texture,
    whose ridges are short and point every way, averages down to its mean.

    Parameters
    ----------
    ridge : RidgeResponse
    length : float
        Segment length, pixels.

    Returns
    -------
    (H, W) float32

    Examples
    --------
    >>> g = np.ones((80, 80), np.float32); g[:, 38:42] = 0.0
    >>> yy, xx = np.mgrid[:80, :80]; g[np.hypot(yy - 20, xx - 15) < 3] = 0.0   # a speck
    >>> r = ridge_response(g, 4.0, contrast=1.0); e = line_evidence(r, 24.0)
    >>> bool(e[40, 40] > 0.7), bool(e[20, 15] < 0.25)
    (True, True)
    """
    R = ridge.strength
    best = np.zeros(R.shape, np.float32)
    # share of each pixel's strength along direction th: cos² of (line direction - th) =
    # (1 - cos 2(across - th)) / 2; the line runs at 90° to the across direction
    half_r = cv2.multiply(R, 0.5)
    rc, rs = cv2.multiply(half_r, ridge.across_cos2), cv2.multiply(half_r, ridge.across_sin2)
    along, mean = np.empty(R.shape, np.float32), np.empty(R.shape, np.float32)   # reused by every direction
    for k in range(LINE_ORIENTATIONS):
        th = np.pi * k / LINE_ORIENTATIONS
        cv2.addWeighted(rc, float(np.cos(2 * th)), rs, float(np.sin(2 * th)), 0.0, dst=along)
        cv2.subtract(half_r, along, dst=along)
        cv2.max(best, cv2.filter2D(along, -1, line_kernel(length, th), dst=mean, borderType=cv2.BORDER_REFLECT),
                dst=best)
    return best


def line_kernel(length: float, theta: float) -> np.ndarray:
    """The averaging kernel along a straight segment `length` px long at angle `theta` (radians), antialiased.

    Examples
    --------
    >>> k = line_kernel(8.0, 0.0)
    >>> k.shape, float(k.sum()), bool(k[4].sum() > 0.99)   # one row: the segment along x
    ((9, 9), 1.0, True)
    """
    half = max(1, int(round(length / 2.0)))
    side = 2 * half + 1
    kernel = np.zeros((side, side), np.float32)
    cv2.line(kernel, (int(round(half - half * np.cos(theta))), int(round(half - half * np.sin(theta)))),
             (int(round(half + half * np.cos(theta))), int(round(half + half * np.sin(theta)))), 1.0, 1, cv2.LINE_AA)
    kernel /= kernel.sum()
    return kernel


def evidence_mask(evidence: np.ndarray, roi: np.ndarray | None = None, *,
                  ground: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
    """Pixels of strong line evidence: hysteresis at 2 and 3 robust σ above the ground's median.

    The levels are at least 0.25 and 0.5 (in units of a typical crack's strength).

    The ground's line evidence (:func:`line_evidence`) describes the texture; cracks
    stand out above it. Its median and the spread of its lower half (σ = (median −
    first quartile) / 0.6745, as for a normal distribution) are read on `ground` (the
    pixels away from the thresholded cracks) when it holds at least a tenth of the
    scene, else on the whole scene, most of which is then taken to be ground. Read on
    the whole scene, they rise with the share the cracks cover: where cracks and their
    flanks cover a third of it (cracks a sixth of the cell size wide, or blurred as
    wide) the levels rise above the cracks' own evidence. Returns the mask and its low
    and high levels.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> e = rng.normal(0.2, 0.05, (60, 60)).astype(np.float32); e[:, 30] = 1.0
    >>> m, lo, hi = evidence_mask(e)
    >>> bool(m[:, 30].all()), float(m[:, :25].mean()) < 0.05
    (True, True)
    """
    return _evidence_mask(evidence, roi, *_ground_level_spread(evidence, roi, ground))


def _evidence_mask(evidence: np.ndarray, roi, med: float, sigma: float) -> tuple[np.ndarray, float, float]:
    """:func:`evidence_mask` from the ground's median `med` and spread `sigma`."""
    low = max(med + EVIDENCE_LOW * sigma, MIN_EVIDENCE)
    high = max(med + EVIDENCE_HIGH * sigma, 2.0 * MIN_EVIDENCE)
    m = ridge_mask(evidence, low=low, high=high)
    if roi is not None:
        m &= roi
    return m, low, high


#: The ground's statistics are read on the ground alone when it holds at least this share of the scene.
MIN_GROUND_SHARE = 0.1


def _ground_level_spread(evidence: np.ndarray, roi, ground) -> tuple[float, float]:
    """The median of the ground's line evidence and the robust spread of its lower half (:func:`evidence_mask`)."""
    vals = None
    if ground is not None:
        use = ground if roi is None else (roi & ground)
        if np.count_nonzero(use) >= MIN_GROUND_SHARE * (evidence.size if roi is None else np.count_nonzero(roi)):
            vals = evidence[use]
    if vals is None:   # the whole scene
        vals = evidence[roi] if roi is not None else evidence.ravel()
    vals = vals[:: max(1, vals.size // 500_000)]
    q25, med = (float(v) for v in np.percentile(vals, (25, 50)))
    # the spread of the ground's side of the distribution (cracks lie above the median)
    return med, (med - q25) / 0.6745


@dataclass(frozen=True)
class CrackEvidence:
    """Line evidence of a scene, scaled so that its high hysteresis level reads 1.

    Attributes
    ----------
    strength : (H, W) float32
        :func:`line_evidence` divided by the high level of :func:`evidence_mask`.
    support : float
        One robust standard deviation above the scene's median (at least 0.25 of a
        typical crack), on the same scale: pixels above it are crack evidence.
    mask : (H, W) bool
        :func:`evidence_mask`.
    levels : (float, float)
        The low and high levels of the unscaled line evidence.
    length : float
        The segment length of the line evidence, pixels.
    """

    strength: np.ndarray
    support: float
    mask: np.ndarray
    levels: tuple
    length: float


def crack_evidence(ridge: RidgeResponse, crack_width: float, roi: np.ndarray | None = None, *,
                   widths: float = LINE_WIDTHS, ground: np.ndarray | None = None) -> CrackEvidence:
    """The line evidence over `widths` crack widths (default 4), its mask and levels.

    See :func:`line_evidence` and :func:`evidence_mask` (`ground`: the pixels away from
    the thresholded cracks, whose line evidence the levels are read on).

    Examples
    --------
    >>> g = np.ones((80, 80), np.float32); g[:, 38:42] = 0.0
    >>> ev = crack_evidence(ridge_response(g, 4.0, contrast=1.0), 4.0)
    >>> bool(ev.mask[:, 40].all()), bool(ev.strength[40, 40] >= 1.0), 0 < ev.support < 1
    (True, True, True)
    """
    length = float(widths) * float(crack_width)
    e = line_evidence(ridge, length)
    med, sigma = _ground_level_spread(e, roi, ground)
    m, low, high = _evidence_mask(e, roi, med, sigma)
    scale = np.float32(1.0 / high) if high > 0 else np.float32(1.0)
    support = max(med + sigma, MIN_EVIDENCE)
    return CrackEvidence(e * scale, float(support * scale), m, (low, high), length)


def evidence_support(threshold: np.ndarray, evidence: np.ndarray, crack_width: float) -> float:
    """The share of the thresholded crack pixels within one crack width of the evidence mask.

    Below one half the threshold has read texture (grain, lichen, shading) rather than
    the lines the evidence holds.

    Examples
    --------
    >>> thr = np.zeros((20, 20), bool); thr[:, 9:11] = True; thr[2:4, 2:4] = True   # a crack and a speck
    >>> ev = np.zeros((20, 20), bool); ev[:, 10] = True
    >>> round(evidence_support(thr, ev, 2.0), 2)   # the crack's 40 pixels of 44
    0.91
    """
    r = max(1, int(round(float(crack_width))))
    near = cv2.dilate(evidence.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    return float((threshold & (near > 0)).sum()) / max(1, int(threshold.sum()))


# The polarity's line evidence is measured on at most this many pixels (cracks kept >= 2 px wide).
POLARITY_PIXELS = 300_000


def line_mass(dark: np.ndarray, crack_width: float, contrast: float, roi: np.ndarray | None = None) -> float:
    """Line evidence along the centre lines of the evidence mask, per pixel of the scene.

    The scene's dark lines (:func:`ridge_response` in units of `contrast`, then
    :func:`line_evidence` over 4 crack widths) are thresholded by
    :func:`evidence_mask` and thinned to centre lines; the evidence summed along them,
    divided by the number of pixels, measures how much crack-like line the scene holds
    for this polarity: long, continuous, high-contrast lines count, specks and grain
    (blob-like, short) count little.

    Parameters
    ----------
    dark : (H, W) float
        The image with the candidate cracks dark.
    crack_width : float
        Crack width, pixels.
    contrast : float
        Intensity difference that reads 1 (the same for both polarities when they are compared).
    roi : (H, W) bool, optional

    Returns
    -------
    float

    Examples
    --------
    >>> g = np.ones((80, 80), np.float32); g[:, 38:42] = 0.0   # one dark line
    >>> bool(line_mass(g, 4.0, 1.0) > 5 * line_mass(1.0 - g, 4.0, 1.0))  # far more line as dark than as light
    True
    """
    return _line_mass(dark, crack_width, contrast, roi)[0]


def _line_mass(dark, crack_width, contrast, roi):
    """:func:`line_mass` and the evidence mask it was taken on."""
    from skimage.morphology import skeletonize

    r = ridge_response(dark, crack_width, contrast=contrast, roi=roi)
    e = line_evidence(r, LINE_WIDTHS * float(crack_width))
    m, _, _ = evidence_mask(e, roi)
    n = float(e.size if roi is None else max(int(roi.sum()), 1))
    return float(e[skeletonize(m)].sum() / n), m


@dataclass(frozen=True)
class PolarityEvidence:
    """Result of :func:`polarity_evidence`.

    Attributes
    ----------
    mass : dict
        ``{"dark": m, "light": m}``: the line evidence of each reading (:func:`line_mass`).
    support : dict
        For each reading whose threshold mask was given: the share of its thresholded
        crack pixels within one crack width of its line evidence mask. Below one half,
        the threshold has read texture (grain, lichen, shading) rather than lines.
    """

    mass: dict
    support: dict

    @property
    def polarity(self) -> str:
        """The reading with more line evidence (dark on a tie)."""
        return "dark" if self.mass["dark"] >= self.mass["light"] else "light"


def polarity_evidence(flat: np.ndarray, crack_width: float, roi: np.ndarray | None = None, *,
                      masks: dict | None = None) -> PolarityEvidence:
    """Line evidence of the scene read with dark and with light cracks (:func:`line_mass`).

    `flat` is the photo divided by its background (ground about 1,
    :attr:`~crackvision.image.mask.CrackMask.dark` of the dark reading); the light
    reading is its negative, so both are in the same units: a crack half as dark (or
    half as bright again) as its surroundings reads 0.5 in either. Each reading is
    looked at on the image reduced until its cracks are about 4 px wide (at most about
    300 000 pixels, but never below cracks 2 px wide), and its mass is per pixel of
    the full image, so that the two compare whatever their scales. A crack
    network holds far more line as its own polarity than as the other: the other
    reading sees the cracks' flanks and the blobs of grain and texture.

    Parameters
    ----------
    flat : (H, W) float
        The flattened photo.
    crack_width : float or dict
        The crack width of each reading (``{"dark": w, "light": w}``, pixels; one
        float for both): each reading is looked at with the scales and segment
        length of the cracks it measured.
    roi : (H, W) bool, optional
    masks : dict, optional
        ``{"dark": mask, "light": mask}`` (either may be missing): the readings'
        threshold masks, whose support by the line evidence is measured.

    Returns
    -------
    PolarityEvidence

    Examples
    --------
    >>> g = np.ones((120, 120), np.float32)
    >>> for k in range(10, 120, 30): g[k:k + 3, :] = 0.2; g[:, k:k + 3] = 0.2   # dark grid lines 3 px wide
    >>> ev = polarity_evidence(g, 3.0, masks={"dark": g < 0.5})
    >>> ev.polarity, bool(ev.mass["dark"] > 2 * ev.mass["light"]), round(ev.support["dark"], 2)
    ('dark', True, 1.0)
    >>> polarity_evidence(2 - g, 3.0).polarity
    'light'
    """
    flat = np.ascontiguousarray(flat, dtype=np.float32)
    h, w = flat.shape
    widths = crack_width if isinstance(crack_width, dict) else {"dark": crack_width, "light": crack_width}
    masks = dict(masks or {})
    mass, support = {}, {}
    for pol, sign in (("dark", 1.0), ("light", -1.0)):
        cw = max(float(widths[pol]), 1e-6)
        # cracks about 4 px wide (never under 2 px) on at most POLARITY_PIXELS pixels
        f = min(1.0, max(2.0 / cw, min(float(np.sqrt(POLARITY_PIXELS / float(h * w))), 4.0 / cw)))
        g, r_roi, thr = flat, roi, masks.get(pol)
        if f < 1.0:
            size = (max(2, int(round(w * f))), max(2, int(round(h * f))))
            g = cv2.resize(flat, size, interpolation=cv2.INTER_AREA)
            if roi is not None:
                r_roi = cv2.resize(roi.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
            if thr is not None:
                thr = cv2.resize(thr.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
        m_f, ev_mask = _line_mass(sign * g, cw * f, 1.0, r_roi)
        mass[pol] = m_f * f   # per pixel of the full image: lines are f times shorter, pixels f² fewer
        if thr is not None:
            support[pol] = evidence_support(thr if r_roi is None else thr & r_roi, ev_mask, cw * f)
    return PolarityEvidence(mass, support)
