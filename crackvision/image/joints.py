"""Straight joint sets: whole lines fitted across the frame along a rock pavement's two joint directions.

A rock pavement cut by two joint sets (rhombs, many X junctions) has its cracks along
two directions, each joint a long straight line through several junctions. Where
lichen, debris or wear covers a joint, its evidence breaks into pieces that the line
evidence over 4-8 w (:func:`~crackvision.image.ridge.line_evidence`) and the gap paths
(:mod:`~crackvision.image.gaps`) do not bridge, and the rhombs merge. A joint is one
straight line, so its pieces are found together as one line of a Hough transform, and
what lies between them on that line is the joint under the lichen.

:func:`joint_sets` reads the scene's line evidence on its own (over 8 w, as over
texture), so which lines it finds does not depend on which way the pipeline's
threshold went. Every length is in crack widths w:

- **When.** Only where texture breaks the cracks: the stage skips when at least 70 %
  of the thresholded crack pixels lie within w of line evidence (the threshold read the
  cracks as lines; every sample photo but Orkney reads 75-100 %, Orkney 35 % and at
  half size 68 %).
- **Centre lines.** The line evidence over 8 w, by hysteresis at 1 and 2 robust σ above
  its median (lower than the crack mask's 2 and 3: the straight lines are the filter),
  thinned to centre lines.
- **Directions.** The centre lines of the line evidence's usual mask (2 and 3 σ), each
  pixel with the Hessian's line direction
  (:attr:`~crackvision.image.ridge.RidgeResponse.across_cos2`), weighted by its ridge
  strength: a 1° histogram smoothed over 9° and its two highest peaks at least 25°
  apart (:func:`crack_directions`).
- **Lines.** For each set, the centre-line pixels within 15° of its direction; the
  strongest line of a Hough transform (``skimage.transform.hough_line``) over
  directions within 12° of it (0.5° steps) is taken and sampled every pixel across the
  frame; a sample is held when a centre-line pixel of the set lies within w of it.
  Held samples are one segment across a break of at most 24 w whose samples lack the
  set's directional line evidence (its ridge strength along the line averaged over 8 w,
  at least 1 robust σ above its median, within w/2 across) over at most 10 w; a segment
  needs 8 w held, on at least half its length. Each end runs on along the line to the
  other set's centre lines when it meets them within 24 w lacking evidence over at most
  10 w. The centre-line pixels within 4 w of a segment are then explained by it and
  taken away; lines are sought until the strongest holds fewer than 4 w of votes.
- **Joint sets or not.** At least 55 % of the centre lines' ridge strength within 15°
  of the two directions and each a quarter of that (two sets; cracks in every
  direction give 0.35-0.51 on the mud, craquelure and Mars sample photos), and the
  segments of the two sets cross each other: at least 30 % of their crossings X (both
  run on more than 2 w past it) rather than T (the whole craquelure_ge230.jpg 23 %, the
  Orkney photo 71 %, its crops 33-83 %).
- **Drawing.** Each segment is drawn 1 px wide (8-connected, which separates the
  4-connected ground of two cells), on its nearest centre-line pixel where it is held
  (so it follows the joint as it bends within reach) and straight across its breaks;
  a break along which the crack mask runs beside the line (80 % of it within 2 w) is
  the joint bending away and is not drawn.

The lines are added to the crack mask before the gap stages
(:func:`~crackvision.image.skeleton.partition_cells`); the pipeline counts them as line
evidence, so the texture stage does not take their edges for texture.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .ridge import line_kernel

__all__ = ["JointSets", "joint_sets", "crack_directions"]

HIST_SMOOTH_DEG = 9
PEAK_SEPARATION_DEG = 25.0
SET_TOLERANCE_DEG = 15.0      # a centre-line pixel this close to a set's direction belongs to it
HOUGH_SPAN_DEG = 12.0         # a joint's line within this of its set's direction
HOUGH_STEP_DEG = 0.5
MIN_CONCENTRATION = 0.55
MIN_SET_SHARE = 0.25
EVIDENCE_WIDTHS = 8.0         # the line evidence the joints are read from (as over texture)
SUPPORT_WIDTHS = 1.0          # a sample is supported by a centre-line pixel this close
GAP_WIDTHS = 24.0             # longest break of a joint bridged where its line evidence holds
SHORT_GAP_WIDTHS = 10.0       # breaks this short are bridged anyway
GAP_SIGMA = 1.0               # a break is evident where the set's evidence is this many robust σ above the median
MIN_SUPPORT_WIDTHS = 8.0      # least support of a joint segment
MIN_SUPPORT_SHARE = 0.5
EXPLAINED_WIDTHS = 4.0        # centre-line pixels this close to a segment are explained by it
MIN_VOTES_WIDTHS = 4.0
MAX_THRESHOLD_SUPPORT = 0.7    # the threshold read the cracks as lines: no texture breaks them
MIN_X_SHARE = 0.3             # joints of two sets cross each other: this share of their crossings X
CROSS_WIDTHS = 2.0            # a segment ending this close to a crossing makes it a T
MAX_LINES = 60                # per set
BEND_WIDTHS, BEND_SHARE = 2.0, 0.8   # a break with the mask this close beside most of it is a bend
FAINT_LOW, FAINT_HIGH = 1.0, 2.0


@dataclass(frozen=True)
class JointSets:
    """Result of :func:`joint_sets`.

    Attributes
    ----------
    directions : (float, float)
        The two main crack directions, degrees in [0, 180) (x = column, y = row, so
        45° runs down and to the right).
    concentration : float
        Share of the centre lines' ridge strength within 15° of the two directions.
    set_shares : (float, float)
        Each direction's part of that share.
    segments : (K, 4) float
        The joint segments found, ``x0, y0, x1, y1`` (pixel centres), both sets.
    crossings : (int, int)
        Crossings of a segment of one set with one of the other: X (both run on past
        the crossing by more than 2 w) and T (one ends within 2 w of it).
    is_joints : bool
        Whether the scene is read as joint sets (the stage ran).
    lines : (H, W) bool
        The pixels added to the crack mask (all False unless `is_joints`).
    threshold_support : float
        As given to :func:`joint_sets`.
    """

    directions: tuple
    concentration: float
    set_shares: tuple
    segments: np.ndarray
    crossings: tuple
    is_joints: bool
    lines: np.ndarray
    threshold_support: float = 0.0

    def note(self) -> str:
        """The stage note: run with the directions and lines found, or skipped and why."""
        if self.threshold_support >= MAX_THRESHOLD_SUPPORT:
            return (f"skipped: the threshold read the cracks as lines ({100 * self.threshold_support:.0f} % of its "
                    f"pixels lie near line evidence; joint lines are read where texture breaks the cracks, "
                    f"below {100 * MAX_THRESHOLD_SUPPORT:.0f} %)")
        a, b = self.directions
        sets = (f"{100 * self.concentration:.0f} % of the line evidence within {SET_TOLERANCE_DEG:g}° "
                f"of {a:.0f}° and {b:.0f}° ({100 * self.set_shares[0]:.0f} / {100 * self.set_shares[1]:.0f} %), "
                f"{len(self.segments)} straight segments, crossing in {self.crossings[0]} X and {self.crossings[1]} T")
        if not self.is_joints:
            return (f"skipped: not straight joint sets ({sets}; joint sets need {100 * MIN_CONCENTRATION:.0f} %, "
                    f"a quarter in each direction and {100 * MIN_X_SHARE:.0f} % of the crossings X)")
        return f"run (straight joint sets: {sets}; added {int(self.lines.sum())} px of joint lines)"


def _line_angles(ridge) -> np.ndarray:
    """(H, W) the line direction at each pixel, degrees in [0, 180)."""
    across = 0.5 * np.degrees(np.arctan2(ridge.across_sin2, ridge.across_cos2))
    return (across + 90.0) % 180.0


def _off(angles: np.ndarray, direction: float) -> np.ndarray:
    """Unsigned angle (degrees, 0–90) between line directions."""
    return np.abs((angles - direction + 90.0) % 180.0 - 90.0)


def crack_directions(ridge, mask: np.ndarray) -> tuple[tuple, float, tuple]:
    """The two main line directions of the pixels in `mask` and the share of their ridge strength near them.

    Parameters
    ----------
    ridge : RidgeResponse
        With `across_cos2` and `across_sin2`.
    mask : (H, W) bool
        Crack (centre-line) pixels.

    Returns
    -------
    directions : (float, float)
        Degrees in [0, 180), the stronger first.
    concentration : float
        Share of the ridge strength on `mask` within 15° of either direction.
    set_shares : (float, float)
        Each direction's part of that share.

    Examples
    --------
    Two sets of bars at 0° and 60°:

    >>> from crackvision.image.ridge import ridge_response
    >>> g = np.ones((120, 120), np.float32); g[28:32, :] = 0; g[88:92, :] = 0
    >>> yy, xx = np.mgrid[:120, :120]; g[np.abs((xx - 60) * np.sin(np.pi / 3) - (yy - 60) * np.cos(np.pi / 3)) < 2] = 0
    >>> r = ridge_response(g, 4.0, contrast=1.0)
    >>> (a, b), c, _ = crack_directions(r, g < 0.5)
    >>> sorted(round(x / 10) * 10 % 180 for x in (a, b)), c > 0.8
    ([0, 60], True)
    """
    ang = _line_angles(ridge)[mask]
    wt = np.clip(ridge.strength[mask], 0.0, None).astype(np.float64)
    total = float(wt.sum())
    if total <= 0:
        return (0.0, 90.0), 0.0, (0.0, 0.0)
    hist, _ = np.histogram(ang, bins=180, range=(0.0, 180.0), weights=wt)
    k = HIST_SMOOTH_DEG
    smooth = np.convolve(np.concatenate([hist[-k:], hist, hist[:k]]), np.ones(k) / k, mode="same")[k:-k]
    first = int(np.argmax(smooth))
    sep = _off(np.arange(180.0), float(first))
    second = int(np.argmax(np.where(sep >= PEAK_SEPARATION_DEG, smooth, -1.0)))
    dirs = (first + 0.5, second + 0.5)
    near = [_off(ang, d) <= SET_TOLERANCE_DEG for d in dirs]
    conc = float(wt[near[0] | near[1]].sum()) / total
    shares = tuple(float(wt[n].sum()) / total / max(conc, 1e-12) for n in near)
    return (float(dirs[0]), float(dirs[1])), conc, shares


class _SetReader:
    """The joint segments of one set, read from its centre lines by a Hough transform, strongest line first.

    Holds what every line of the set is measured against: the set's centre-line pixels
    not yet explained by a segment, the other set's centre lines (where a joint's run-on
    ends) and, per direction, the set's directional line evidence in robust σ.
    """

    def __init__(self, ridge, centre: np.ndarray, other: np.ndarray, direction: float, w: float, roi):
        self.ridge, self.direction, self.w, self.roi = ridge, direction, w, roi
        self.left = centre.copy()
        self.to_other = cv2.distanceTransform((~other).astype(np.uint8), cv2.DIST_L2, 5)
        self._z = {}

    def _evidence_z(self, angle: float) -> np.ndarray:
        """The ridge strength's share along `angle` averaged over 8 w along it, in robust σ above its median."""
        key = int(round(angle)) % 180
        if key not in self._z:
            e = _directional_evidence(self.ridge, float(key), EVIDENCE_WIDTHS * self.w)
            vals = e[self.roi] if self.roi is not None else e.ravel()
            q25, med = (float(v) for v in np.percentile(vals[:: max(1, vals.size // 500_000)], (25, 50)))
            self._z[key] = (e - med) / max((med - q25) / 0.6745, 1e-12)
        return self._z[key]

    def _samples(self, theta: float, rho: float):
        """The line x cos θ + y sin θ = ρ sampled 1 px apart inside the frame: (N, 2) points and unit direction."""
        H, W = self.left.shape
        n = np.array([np.cos(theta), np.sin(theta)])
        u = np.array([-n[1], n[0]])
        t = np.arange(-(H + W), H + W, 1.0)
        pts = rho * n + t[:, None] * u
        return pts[(pts[:, 0] >= 0) & (pts[:, 0] <= W - 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= H - 1)], u, n

    def _at(self, image: np.ndarray, pts: np.ndarray, n: np.ndarray, half: float, *, reduce=np.max) -> np.ndarray:
        """`image` at `pts`, reduced over offsets up to `half` across the line."""
        H, W = image.shape
        vals = []
        for s in np.arange(-np.floor(half), np.floor(half) + 1):
            x = np.clip(np.round(pts[:, 0] + s * n[0]).astype(int), 0, W - 1)
            y = np.clip(np.round(pts[:, 1] + s * n[1]).astype(int), 0, H - 1)
            vals.append(image[y, x])
        return reduce(np.array(vals), axis=0)

    def segments(self) -> list:
        """[(samples (N, 2), held (N,) bool)]: each joint segment's points 1 px apart and which lie on its centre lines."""
        from skimage.transform import hough_line

        w = self.w
        normal = np.deg2rad(self.direction - 90.0)
        thetas = normal + np.deg2rad(np.arange(-HOUGH_SPAN_DEG, HOUGH_SPAN_DEG + 1e-9, HOUGH_STEP_DEG))
        thetas = np.sort((thetas + np.pi / 2) % np.pi - np.pi / 2)   # skimage's range [-π/2, π/2)
        tried = None
        out = []
        for _ in range(MAX_LINES):
            acc, th, rho = hough_line(self.left, theta=thetas)
            if tried is not None:
                acc[tried] = 0
            i, j = np.unravel_index(int(np.argmax(acc)), acc.shape)
            if acc[i, j] < MIN_VOTES_WIDTHS * w:
                break
            pts, u, n = self._samples(th[j], rho[i])
            dist = cv2.distanceTransform((~self.left).astype(np.uint8), cv2.DIST_L2, 5)
            held = self._at(dist, pts, n, 0.0, reduce=np.min) <= max(1.5, SUPPORT_WIDTHS * w)
            angle = np.degrees(np.arctan2(u[1], u[0])) % 180.0
            evident = self._at(self._evidence_z(angle), pts, n, 0.5 * w) >= GAP_SIGMA
            meets = self._at(self.to_other, pts, n, 0.0, reduce=np.min) <= max(1.5, 0.5 * w)
            found = [(pts[a:b + 1], held[a:b + 1]) for a, b in _stretches(held, evident, meets, w)]
            if found:
                band = np.zeros(self.left.shape, np.uint8)
                for p, _ in found:
                    cv2.line(band, _px(p[0]), _px(p[-1]), 1, max(1, int(round(2 * EXPLAINED_WIDTHS * w))))
                self.left &= band == 0
                out += found
            if tried is None:
                tried = np.zeros(acc.shape, bool)
            tried[max(0, i - 2):i + 3, max(0, j - 2):j + 3] = True
        return out


def _stretches(held: np.ndarray, evident: np.ndarray, meets: np.ndarray, w: float) -> list:
    """(first, last) sample indices of the joint segments along one line.

    Consecutive supported samples (`held`) are one segment across a break of at most
    2 w, or one of at most 24 w along which the line evidence is `evident` on 90 % of
    the samples; a segment needs 8 w of support on at least half its length. Each end
    then runs on while evident (up to 24 w) when it thereby `meets` the other set.
    """
    idx = np.nonzero(held)[0]
    if idx.size == 0:
        return []
    short, reach = max(1, int(round(SHORT_GAP_WIDTHS * w))), int(round(GAP_WIDTHS * w))
    cuts = []
    for a, b in zip(idx[:-1], idx[1:]):
        gap = b - a - 1
        if gap > reach or np.count_nonzero(~evident[a + 1:b]) > short:
            cuts.append((a, b))
    starts = [idx[0]] + [b for _, b in cuts]
    ends = [a for a, _ in cuts] + [idx[-1]]
    out = []
    for s0, s1 in zip(starts, ends):
        support = int(held[s0:s1 + 1].sum())
        if support < MIN_SUPPORT_WIDTHS * w or support < MIN_SUPPORT_SHARE * (s1 - s0 + 1):
            continue
        s0, s1 = _run_on(s0, -1, evident, meets, held, reach, short), _run_on(s1, 1, evident, meets, held, reach, short)
        out.append((s0, s1))
    return out


def _run_on(end: int, step: int, evident: np.ndarray, meets: np.ndarray, held: np.ndarray, reach: int,
            short: int) -> int:
    """The end index moved on (by `step`) to where the line first meets the other set within `reach`, if the
    way there lacks line evidence over at most `short` samples."""
    for k in range(1, reach + 1):
        t = end + k * step
        if not 0 <= t < len(evident):
            return end
        if meets[t]:
            way = slice(min(end, t), max(end, t) + 1)
            return t if np.count_nonzero(~(evident[way] | held[way])) <= short else end
    return end


def _directional_evidence(ridge, theta_deg: float, length: float) -> np.ndarray:
    """The ridge strength's share along `theta_deg` (cos²), averaged over a segment of `length` in that direction
    (one direction of :func:`~crackvision.image.ridge.line_evidence`)."""
    th = np.deg2rad(theta_deg)
    half_r = 0.5 * ridge.strength
    c2, s2 = np.float32(np.cos(2 * th)), np.float32(np.sin(2 * th))
    along = half_r - half_r * (ridge.across_cos2 * c2 + ridge.across_sin2 * s2)
    return cv2.filter2D(along.astype(np.float32), -1, line_kernel(length, th), borderType=cv2.BORDER_REFLECT)


def _draw_segment(lines: np.ndarray, samples: np.ndarray, held: np.ndarray, nearest, cx, cy,
                  to_mask: np.ndarray, w: float) -> None:
    """Draw a joint segment: on its centre lines where it is held, straight across its breaks.

    Each held sample is replaced by its nearest centre-line pixel, so the drawn line
    follows the joint where it bends within reach of its straight line. A break along
    which the crack mask runs beside the line (on most of it within 2 w) is the joint
    bending away, not a break, and is not drawn straight.
    """
    H, W = lines.shape
    xi = np.clip(np.round(samples[:, 0]).astype(int), 0, W - 1)
    yi = np.clip(np.round(samples[:, 1]).astype(int), 0, H - 1)
    k = nearest[yi, xi] - 1
    snapped = np.where(held[:, None] & (k >= 0)[:, None], np.column_stack([cx[k], cy[k]]), samples)
    draw = np.ones(len(samples), bool)
    idx = np.nonzero(~held)[0]
    if idx.size:
        cut = np.nonzero(np.diff(idx) > 1)[0]
        for a, b in zip(np.r_[idx[0], idx[cut + 1]], np.r_[idx[cut], idx[-1]]):
            if np.mean(to_mask[yi[a:b + 1], xi[a:b + 1]] <= BEND_WIDTHS * w) > BEND_SHARE:
                draw[max(a - 1, 0):b + 1] = False
    pts = np.round(snapped).astype(np.int32)
    for i in range(len(pts) - 1):
        if draw[i]:
            cv2.line(lines, tuple(int(v) for v in pts[i]), tuple(int(v) for v in pts[i + 1]), 1, 1)


def _faint_mask(evidence: np.ndarray, roi) -> np.ndarray:
    """Hysteresis of the line evidence at 1 and 2 robust σ above its median (the straight lines are the filter)."""
    from .ridge import MIN_EVIDENCE, ridge_mask

    vals = evidence[roi] if roi is not None else evidence.ravel()
    q25, med = (float(v) for v in np.percentile(vals[:: max(1, vals.size // 500_000)], (25, 50)))
    sigma = (med - q25) / 0.6745
    m = ridge_mask(evidence, low=max(med + FAINT_LOW * sigma, MIN_EVIDENCE),
                   high=max(med + FAINT_HIGH * sigma, 2.0 * MIN_EVIDENCE))
    return m if roi is None else m & roi


def _crossings(segs: np.ndarray, set_of: np.ndarray, w: float) -> tuple:
    """(X, T): the crossings of segments of set 0 with segments of set 1 (see :class:`JointSets`)."""
    x = t = 0
    m = CROSS_WIDTHS * w
    for i in np.nonzero(set_of == 0)[0]:
        p, r = segs[i, :2], segs[i, 2:] - segs[i, :2]
        for k in np.nonzero(set_of == 1)[0]:
            q, s = segs[k, :2], segs[k, 2:] - segs[k, :2]
            den = r[0] * s[1] - r[1] * s[0]
            la, lb = np.hypot(*r), np.hypot(*s)
            if abs(den) < 1e-9 * la * lb:
                continue
            a = ((q - p)[0] * s[1] - (q - p)[1] * s[0]) / den * la     # along segment i, pixels
            b = ((q - p)[0] * r[1] - (q - p)[1] * r[0]) / den * lb
            if -m <= a <= la + m and -m <= b <= lb + m:
                if m < a < la - m and m < b < lb - m:
                    x += 1
                else:
                    t += 1
    return x, t


def _px(p) -> tuple:
    return int(round(float(p[0]))), int(round(float(p[1])))


def joint_sets(ridge, mask: np.ndarray, crack_width: float, roi: np.ndarray | None = None, *,
               threshold_support: float = 0.0) -> JointSets:
    """Read a scene as straight joint sets, and if it is one, the joints' whole lines.

    Parameters
    ----------
    ridge : RidgeResponse
        :func:`~crackvision.image.ridge.ridge_response` of the scene.
    mask : (H, W) bool
        The crack mask so far (where a joint bends away from its line, the break is
        left to the mask).
    crack_width : float
        w, pixels.
    roi : (H, W) bool, optional
    threshold_support : float
        The share of the thresholded crack pixels within w of the line evidence
        (:func:`~crackvision.image.ridge.evidence_support`). At 0.7 or more the
        threshold has read the scene's cracks as lines, with little texture to break
        them, and the stage skips (the gap stages close what breaks there are).

    Returns
    -------
    JointSets

    Examples
    --------
    Two sets of straight dark joints, broken by light patches over 30 px, are read as
    joint sets and their lines run across the break:

    >>> from crackvision.image.ridge import ridge_response
    >>> g = np.ones((240, 240), np.float32); yy, xx = np.mgrid[:240, :240]
    >>> for c in (-60, 0, 60):
    ...     g[np.abs((xx - 120 - c) - 0.5 * (yy - 120)) < 2.5] = 0      # set A, steep
    ...     g[np.abs((yy - 120 - c) + 0.5 * (xx - 120)) < 2.5] = 0      # set B, shallow
    >>> g[105:135, :] = np.maximum(g[105:135, :], (xx[105:135] % 7 < 3).astype(np.float32))
    >>> j = joint_sets(ridge_response(g, 5.0, contrast=1.0), g < 0.5, 5.0)
    >>> j.is_joints, bool(j.lines[115:126, 110:131].any())
    (True, True)
    """
    from skimage.morphology import skeletonize

    from .ridge import evidence_mask, line_evidence

    w = float(crack_width)
    shape = ridge.strength.shape
    if threshold_support >= MAX_THRESHOLD_SUPPORT:
        return JointSets((0.0, 0.0), 0.0, (0.0, 0.0), np.zeros((0, 4)), (0, 0), False, np.zeros(shape, bool),
                         threshold_support)
    evidence = line_evidence(ridge, EVIDENCE_WIDTHS * w)
    dirs, conc, shares = crack_directions(ridge, skeletonize(evidence_mask(evidence, roi)[0]))
    centre = skeletonize(_faint_mask(evidence, roi))
    segments, set_of = [], []
    if conc >= MIN_CONCENTRATION and min(shares) >= MIN_SET_SHARE:
        ang = _line_angles(ridge)
        own = [centre & (_off(ang, d) <= SET_TOLERANCE_DEG) for d in dirs]
        for k, d in enumerate(dirs):
            found = _SetReader(ridge, own[k], own[1 - k], d, w, roi).segments()
            segments += found
            set_of += [k] * len(found)
    segs = np.array([[p[0, 0], p[0, 1], p[-1, 0], p[-1, 1]] for p, _ in segments], float).reshape(-1, 4)
    crossings = _crossings(segs, np.array(set_of, int), w)
    x_share = crossings[0] / max(1, sum(crossings))
    is_joints = bool(conc >= MIN_CONCENTRATION and min(shares) >= MIN_SET_SHARE and x_share >= MIN_X_SHARE)
    lines = np.zeros(shape, np.uint8)
    if is_joints:
        _, nearest = cv2.distanceTransformWithLabels((~centre).astype(np.uint8), cv2.DIST_L2, 5,
                                                     labelType=cv2.DIST_LABEL_PIXEL)
        cy, cx = np.nonzero(centre)   # the labels number the centre-line pixels in row-major order
        to_mask = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
        for samples, held in segments:
            _draw_segment(lines, samples, held, nearest, cx, cy, to_mask, w)
    lines = lines > 0
    if roi is not None:
        lines &= roi
    return JointSets(dirs, conc, shares, segs, crossings, is_joints, lines, threshold_support)
