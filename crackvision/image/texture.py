"""Texture edges: boundaries of a photo's network that follow the paint or ground, not a crack.

An edge's line evidence (:attr:`~crackvision.image.network.CrackNetwork.ridge`, its
median line evidence on the scale where the evidence mask's high level reads 1) tells
a crack from texture in two ways:

- **the floor**: an edge at or below a quarter of a typical crack's strength (or the
  scene's support level, over texture) has none (the pipeline's texture stage tests
  this first);
- **a low class**: on a photo whose texture is streaky (craquelure on brushed paint),
  the gap closing and the gap paths can close loops through streaks whose evidence
  is above the floor yet far below the cracks'. The length-weighted log evidence of
  the edges is then bimodal: a two-component normal mixture
  (:func:`evidence_classes`) separates a narrow low class from the cracks. Its edges
  are texture when the classes are well apart (Ashman's D, the distance of the means
  over their pooled spread, at least :data:`MIN_SEPARATION`), the low class holds at
  least :data:`MIN_CLASS_SHARE` and at most half of the length, and its median is
  within the evidence that the scene's ground alone reaches (``ground_level``, the 99.9th percentile of
  the line evidence on ground farther than a crack width from the cracks). The
  evidence of real cracks forms one broad class (mud, clean craquelure: D ≈ 1.2–2.9 on
  the sample photos) and is left alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EvidenceClasses", "evidence_classes", "texture_class", "not_texture", "ground_level",
           "MIN_SEPARATION", "MIN_CLASS_SHARE", "GROUND_PERCENTILE"]

MIN_SEPARATION = 3.0     # Ashman's D between the two classes (2 is the usual "clearly bimodal")
MIN_CLASS_SHARE = 0.05   # the low class holds at least this share of the network's length
GROUND_PERCENTILE = 99.9  # the ground's line evidence level the low class must lie within
_MIN_SPREAD = 0.05       # log units: a class is never narrower (a few edges of one value)
_ITERATIONS = 200
_TOLERANCE = 1e-10       # EM stops when the weighted mean log-likelihood rises less than this


@dataclass(frozen=True)
class EvidenceClasses:
    """A two-class normal mixture of the length-weighted log line evidence of a network's edges.

    Attributes
    ----------
    means, spreads : (2,) float
        The classes' means and standard deviations of log evidence, low class first.
    shares : (2,) float
        The share of the length in each class.
    low : (E,) bool
        Edges more likely in the low class (False for edges not fitted).
    """

    means: np.ndarray
    spreads: np.ndarray
    shares: np.ndarray
    low: np.ndarray

    @property
    def separation(self) -> float:
        """Ashman's D: √2 |μ₁ − μ₀| / √(σ₀² + σ₁²)."""
        return float(np.sqrt(2.0) * abs(self.means[1] - self.means[0]) / np.hypot(*self.spreads))

    @property
    def levels(self) -> tuple[float, float]:
        """The classes' median evidence (exp of the means): (low, high)."""
        return float(np.exp(self.means[0])), float(np.exp(self.means[1]))


def _em(x: np.ndarray, w: np.ndarray, split: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Two normal classes fitted by EM to `x` (weights `w`, summing to 1) from a split at `split`.

    Returns the weighted log-likelihood, the means, spreads, shares and responsibilities (2, N).
    """
    r = np.stack([x <= split, x > split]).astype(np.float64)
    loglik = -np.inf
    for _ in range(_ITERATIONS):
        rw = r * w
        share = rw.sum(axis=1)
        if not (share > 0).all():
            return -np.inf, np.zeros(2), np.ones(2), share, r
        mean = (rw * x).sum(axis=1) / share
        spread = np.maximum(np.sqrt((rw * (x - mean[:, None]) ** 2).sum(axis=1) / share), _MIN_SPREAD)
        dens = (share[:, None] / (spread[:, None] * np.sqrt(2.0 * np.pi))
                * np.exp(-0.5 * ((x - mean[:, None]) / spread[:, None]) ** 2))
        total = np.maximum(dens.sum(axis=0), 1e-300)
        r = dens / total
        # EM never lowers the likelihood: stop when it no longer rises. A sum, not `w @ ...`: OpenBLAS
        # splits dot products of more than 10,000 values over threads, whose start-up took 1-8 ms per
        # call on a busy 2-core machine (3 s for the 13,000 edges of a 12 MP scene) and whose
        # rounding depends on the number of threads
        new = float(np.sum(w * np.log(total)))
        if new - loglik < _TOLERANCE:
            loglik = new
            break
        loglik = new
    return loglik, mean, spread, share, r


def evidence_classes(evidence: np.ndarray, lengths: np.ndarray, fitted: np.ndarray | None = None
                     ) -> EvidenceClasses | None:
    """Fit two normal classes to the log line evidence of the edges, weighted by their length.

    The mixture (EM, the best fit from splits at the deciles) describes each class by its mean,
    spread and share of the length; an edge is in the low class when the low class's
    weighted density is the larger at its evidence.

    Parameters
    ----------
    evidence : (E,) float
        Each edge's median line evidence (> 0; NaN or 0 edges are not fitted).
    lengths : (E,) float
        Each edge's length (the weights).
    fitted : (E,) bool, optional
        The edges to fit (default all with finite positive evidence).

    Returns
    -------
    EvidenceClasses, or None when fewer than 4 edges (or one value) are fitted.

    Examples
    --------
    >>> ev = np.r_[np.full(10, 0.6), np.full(30, 1.8)] * np.exp(np.tile([-0.05, 0.0, 0.05, 0.1], 10))
    >>> c = evidence_classes(ev, np.ones(40))
    >>> int(c.low.sum()), round(c.levels[0], 1), round(c.levels[1], 1), c.separation > 10
    (10, 0.6, 1.8, True)
    """
    evidence = np.asarray(evidence, np.float64)
    lengths = np.asarray(lengths, np.float64)
    ok = np.isfinite(evidence) & (evidence > 0) & (lengths > 0)
    if fitted is not None:
        ok &= np.asarray(fitted, bool)
    if ok.sum() < 4 or np.ptp(evidence[ok]) <= 0:
        return None
    x, w = np.log(evidence[ok]), lengths[ok] / lengths[ok].sum()
    # the likelihood has several maxima: start from splits at every decile, keep the best fit
    order = np.argsort(x)
    starts = np.interp(np.arange(1, 10) / 10.0, np.cumsum(w[order]), x[order])
    fits = [_em(x, w, t) for t in np.unique(starts)]
    _, mean, spread, share, r = max(fits, key=lambda f: f[0])
    order = np.argsort(mean)
    mean, spread, share, r = mean[order], spread[order], share[order], r[order]
    low = np.zeros(len(evidence), bool)
    low[ok] = r[0] > r[1]
    return EvidenceClasses(mean, spread, share, low)


def texture_class(evidence: np.ndarray, lengths: np.ndarray, *, fitted: np.ndarray, ground_level: float
                  ) -> tuple[np.ndarray, EvidenceClasses | None]:
    """The edges of a low evidence class that is texture, and the classes fitted.

    The low class of :func:`evidence_classes` is texture when the classes are well
    apart (:attr:`EvidenceClasses.separation` ≥ :data:`MIN_SEPARATION`), it holds at
    least :data:`MIN_CLASS_SHARE` and at most half of the fitted length (the cracks are
    the network's main class), and its median evidence is at
    most `ground_level` (the evidence the ground alone reaches). Otherwise no edge is.

    Parameters
    ----------
    evidence, lengths : (E,) float
        Each edge's median line evidence and length.
    fitted : (E,) bool
        The edges to judge (inner edges above the evidence floor).
    ground_level : float
        The line evidence that the scene's ground reaches (on the scale of `evidence`).

    Returns
    -------
    (E,) bool, and the EvidenceClasses (None if too few edges).

    Examples
    --------
    >>> ev = np.r_[np.full(10, 0.6), np.full(30, 1.8)] * np.exp(np.tile([-0.05, 0.0, 0.05, 0.1], 10))
    >>> int(texture_class(ev, np.ones(40), fitted=np.ones(40, bool), ground_level=0.9)[0].sum())
    10
    >>> int(texture_class(ev, np.ones(40), fitted=np.ones(40, bool), ground_level=0.5)[0].sum())
    0
    """
    classes = evidence_classes(evidence, lengths, fitted)
    none = np.zeros(len(evidence), bool)
    if classes is None:
        return none, None
    if not_texture(classes, ground_level) is not None:
        return none, classes
    return classes.low, classes


def not_texture(classes: EvidenceClasses, ground_level: float) -> str | None:
    """Why the low class of `classes` is not texture (:func:`texture_class`), or None when it is.

    Examples
    --------
    >>> ev = np.r_[np.full(10, 0.6), np.full(30, 1.8)] * np.exp(np.tile([-0.05, 0.0, 0.05, 0.1], 10))
    >>> c = evidence_classes(ev, np.ones(40))
    >>> not_texture(c, 0.9), not_texture(c, 0.5)
    (None, "above the ground's level")
    """
    if classes.separation < MIN_SEPARATION:
        return f"D below {MIN_SEPARATION:g}"
    if not MIN_CLASS_SHARE <= classes.shares[0] <= 0.5:
        return f"the share outside {100 * MIN_CLASS_SHARE:.0f}-50 %"
    if classes.levels[0] > ground_level:
        return "above the ground's level"
    return None


def ground_level(strength: np.ndarray, mask: np.ndarray, crack_width: float, roi=None) -> float:
    """The line evidence the ground alone reaches: its 99.9th percentile farther than `crack_width` from `mask`.

    (:func:`~crackvision.image.gaps.texture_level` reads the 95th percentile of the same
    ground for the gap paths.) 0 when no ground lies that far.

    Examples
    --------
    >>> s = np.full((40, 40), 0.3, np.float32); s[:, 19:22] = 2.0   # a crack on ground of 0.3
    >>> m = np.zeros((40, 40), bool); m[:, 20] = True
    >>> round(ground_level(s, m, 2.0), 2)   # the crack's flanks within 2 px are not ground
    0.3
    """
    import cv2

    far = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5) > crack_width
    if roi is not None:
        far &= roi
    vals = strength[far]
    return float(np.percentile(vals, GROUND_PERCENTILE)) if vals.size else 0.0
