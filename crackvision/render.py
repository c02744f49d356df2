"""Photo-like images of a mosaic, with the true mosaic in pixel coordinates.

:func:`render_mosaic` draws the cracks of any :class:`~crackvision.mosaic.Mosaic`
(for example from :mod:`crackvision.synth`) as a grey photo: cracks of a given
width, blur, noise, a lighting gradient, ground texture, dead-end spurs, small
gaps, either polarity and JPEG compression. It returns the image and the mosaic it
shows, in the image's pixel coordinates (pixel (row r, column c) covers
``[c, c+1] × [r, r+1]``), so the image pipeline can be checked against a known
answer.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .errors import ParameterError
from .mosaic import Mosaic

__all__ = ["render_mosaic"]

GROUND = 0.78   # grey level of the ground (cell interiors), before lighting
CRACK = 0.22    # grey level of a crack


def _rng(rng) -> np.random.Generator:
    return np.random.default_rng(rng)


def render_mosaic(mosaic: Mosaic, *, px_per_unit: float = 1.0, crack_width: float = 4.0, blur: float = 0.0,
                  noise: float = 0.0, gradient: float = 0.0, texture: float = 0.0, texture_scale: float | None = None,
                  spurs: float = 0.0, spur_length: float = 0.4, gaps: float = 0.0, gap_length: float | None = None, polarity: str = "dark",
                  jpeg: int | None = None, supersample: int | None = None, rng=None) -> tuple[np.ndarray, Mosaic]:
    """Render a mosaic's cracks as a photo-like grey image.

    Parameters
    ----------
    mosaic : Mosaic
        The cells; its domain's bounding box becomes the image frame.
    px_per_unit : float
        Pixels per mosaic unit. The image is ``ceil(width · px_per_unit)`` wide.
    crack_width : float
        Crack width in pixels.
    blur : float
        Gaussian blur σ in pixels (optics).
    noise : float
        Standard deviation of additive Gaussian noise, in units of the 0..1 grey range.
    gradient : float
        Lighting falls linearly by this fraction across the image (diagonally).
    texture : float
        Amplitude of a smooth random ground texture (fraction of the grey level).
    texture_scale : float, optional
        Correlation length of the texture, pixels (default: a fifth of the mean cell's side).
    spurs : float
        Fraction of the crack edges that get a dead-end spur into a neighbouring cell.
        A spur whose tip would come within three crack widths of another crack or
        spur is left out, so spurs stay dead ends.
    spur_length : float
        Spur length as a fraction of the way from the edge's midpoint to the cell's centroid.
    gaps : float
        Fraction of the crack edges interrupted by a small gap.
    gap_length : float, optional
        Length of each gap in pixels (default 0.8 crack widths).
    polarity : {"dark", "light"}
        Dark cracks on light ground, or light walls on dark cells.
    jpeg : int, optional
        JPEG quality (1-100) to compress and decompress with.
    supersample : int, optional
        Drawing is done at this many times the resolution and averaged down
        (default 4 up to 1 megapixel, else 2); cracks are w wide to within
        about 1/(2 supersample) px, and at least 1/supersample px.
    rng : None, int or numpy.random.Generator

    Returns
    -------
    image : (H, W) uint8
    truth : Mosaic
        The mosaic in the image's pixel coordinates (units ``"px"``).

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> img, truth = render_mosaic(square_lattice(domain=(0, 0, 100, 80), side=20.0), crack_width=3)
    >>> img.shape, truth.domain.bounds
    ((80, 100), (0.0, 0.0, 100.0, 80.0))
    """
    if polarity not in ("dark", "light"):
        raise ParameterError(f"polarity must be 'dark' or 'light', got {polarity!r}")
    if not crack_width > 0:
        raise ParameterError("crack_width must be positive")
    g = _rng(rng)
    truth, W, H, ss = _frame(mosaic, px_per_unit, supersample)
    P = truth.nodes
    ec = truth.edge_cells
    inner = (ec >= 0).all(axis=1)
    e = truth.edges[inner]
    segs = np.stack([P[e[:, 0]], P[e[:, 1]]], axis=1)  # (S, 2, 2)
    extra = []
    if spurs > 0 and len(segs):
        extra = _spur_segments(segs, ec[inner], truth.cell_centroids, g, spurs=spurs, spur_length=spur_length,
                               crack_width=crack_width)
    canvas = np.zeros((H * ss, W * ss), np.uint8)
    all_segs = np.concatenate([segs, np.asarray(extra, float).reshape(-1, 2, 2)]) if len(extra) else segs
    if len(all_segs):
        _fill_cracks(canvas, all_segs, crack_width=crack_width, ss=ss)
    if gaps > 0 and len(segs):
        _cut_gaps(canvas, segs, g, gaps=gaps, gap_length=gap_length, crack_width=crack_width, ss=ss)
    if ss > 1:   # averaged down as 8-bit coverage, so large photos need no float canvas
        canvas = cv2.resize(canvas, (W, H), interpolation=cv2.INTER_AREA)
    img = _shade(canvas, truth, g, texture=texture, texture_scale=texture_scale, gradient=gradient, blur=blur)
    if polarity == "light":
        img = 1.0 - img
    if noise > 0:
        img = img + g.normal(0.0, noise, img.shape).astype(np.float32)
    out = np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)
    if jpeg is not None:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg)])
        out = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    return out, truth


def _frame(mosaic: Mosaic, px_per_unit: float, supersample: int | None) -> tuple[Mosaic, int, int, int]:
    """The mosaic in pixel coordinates, the image's width and height, and the supersampling factor."""
    x0, y0, x1, y1 = mosaic.domain.bounds
    k = float(px_per_unit)
    truth = mosaic.transformed(k * np.eye(2), (-k * x0, -k * y0), units="px")
    W, H = int(math.ceil((x1 - x0) * k - 1e-9)), int(math.ceil((y1 - y0) * k - 1e-9))
    if W < 8 or H < 8:
        raise ParameterError(f"the image would be {W}x{H} pixels; raise px_per_unit")
    if supersample is None:
        supersample = 4 if W * H <= 1_000_000 else 2
    ss = int(supersample)
    if ss < 1:
        raise ParameterError(f"supersample must be a positive integer, got {supersample!r}")
    return truth, W, H, ss


def _spur_segments(segs: np.ndarray, cells: np.ndarray, cen: np.ndarray, g: np.random.Generator, *,
                   spurs: float, spur_length: float, crack_width: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Dead-end spurs (start, tip) from the midpoints of a fraction `spurs` of the crack segments.

    `cells` (S, 2) are the two cells of each segment; a spur points at one of their
    centroids `cen`, chosen at random, and is kept only when it ends clear of every
    other crack and spur (three crack widths).
    """
    import shapely

    extra = []
    pick = np.flatnonzero(g.random(len(segs)) < spurs)
    side = g.integers(0, 2, len(pick))
    mid = segs[pick].mean(axis=1)
    target = cen[cells[pick, side]]
    tips = mid + float(spur_length) * (target - mid)
    # a spur must end clear of every other crack and spur (3 crack widths), so it stays a dead end
    net = shapely.multilinestrings(list(segs))
    for a, b in zip(mid, tips):
        tip = shapely.Point(b)
        others = [np.stack([p, q]) for p, q in extra]
        clear = shapely.distance(tip, net) >= 3 * crack_width + 1
        if clear and others:
            clear = shapely.distance(tip, shapely.multilinestrings(others)) >= 3 * crack_width + 1
            clear = clear and shapely.distance(shapely.LineString([a, b]),
                                               shapely.multilinestrings(others)) >= 3 * crack_width + 1
        if clear:
            extra.append((a, b))
    return extra


_SHIFT = 4   # fractional bits of the fixed-point coordinates given to OpenCV


def _fixed(p: np.ndarray, ss: int) -> np.ndarray:
    """Pixel coordinates as OpenCV's fixed-point coordinates on the canvas supersampled `ss` times."""
    return np.round((p * ss - 0.5) * (1 << _SHIFT)).astype(np.int64)


def _fill_cracks(canvas: np.ndarray, all_segs: np.ndarray, *, crack_width: float, ss: int) -> None:
    """Fill each segment dilated by a disk `crack_width` across into `canvas` (255), in place.

    Each crack is a rectangle and two disks, filled at the supersampled resolution
    (OpenCV's thick and anti-aliased lines are 1-2 px too wide).
    """
    half = max(0.0, (crack_width * ss - 1.0) / 2.0)   # filled shapes cover their boundary pixels too
    d = all_segs[:, 1] - all_segs[:, 0]
    d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
    nrm = np.column_stack([-d[:, 1], d[:, 0]]) * (half / ss)
    a, b = all_segs[:, 0], all_segs[:, 1]
    quads = _fixed(np.stack([a - nrm, b - nrm, b + nrm, a + nrm], axis=1), ss).astype(np.int32)
    for quad in quads:
        cv2.fillConvexPoly(canvas, quad, 255, cv2.LINE_8, _SHIFT)
    radius = int(round(half * (1 << _SHIFT)))
    for x, y in np.unique(_fixed(all_segs.reshape(-1, 2), ss), axis=0):
        cv2.circle(canvas, (int(x), int(y)), radius, 255, -1, cv2.LINE_8, _SHIFT)


def _cut_gaps(canvas: np.ndarray, segs: np.ndarray, g: np.random.Generator, *, gaps: float,
              gap_length: float | None, crack_width: float, ss: int) -> None:
    """Clear a small gap across a fraction `gaps` of the segments long enough to hold one, in place."""
    glen = 0.8 * crack_width if gap_length is None else float(gap_length)
    pick = np.flatnonzero(g.random(len(segs)) < gaps)
    for s in pick:
        a, b = segs[s]
        L = np.hypot(*(b - a))
        if L < 4 * glen + 4 * crack_width:
            continue
        t = g.uniform(0.3, 0.7)
        u = (b - a) / L
        n = np.array([-u[1], u[0]])
        c = a + t * (b - a)
        half_w = crack_width + 2
        quad = np.array([c - u * glen / 2 - n * half_w, c + u * glen / 2 - n * half_w,
                         c + u * glen / 2 + n * half_w, c - u * glen / 2 + n * half_w])
        cv2.fillConvexPoly(canvas, _fixed(quad, ss).astype(np.int32), 0, cv2.LINE_8, _SHIFT)


def _shade(canvas: np.ndarray, truth: Mosaic, g: np.random.Generator, *, texture: float,
           texture_scale: float | None, gradient: float, blur: float) -> np.ndarray:
    """(H, W) float32 grey levels from the crack coverage `canvas` (uint8): ground, texture, lighting, blur."""
    H, W = canvas.shape
    frac = canvas.astype(np.float32) / 255.0
    ground = np.full((H, W), GROUND, np.float32)
    if texture > 0:
        if texture_scale is None:
            inner_cells = truth.interior if truth.interior.any() else np.ones(truth.n_cells, bool)
            texture_scale = 0.2 * float(np.sqrt(np.mean(truth.cell_areas[inner_cells])))
        field = g.standard_normal((H, W)).astype(np.float32)
        field = cv2.GaussianBlur(field, (0, 0), max(0.5, texture_scale))
        field /= max(float(field.std()), 1e-6)
        ground = ground * (1.0 + np.float32(texture) * field)
    img = ground * (1.0 - frac) + np.float32(CRACK) * frac
    if gradient:
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
        ramp = (xx / W + yy / H) / 2.0
        img = img * (1.0 - np.float32(gradient) * ramp)
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), float(blur))
    return img
