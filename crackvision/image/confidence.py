"""How far a photo's mosaic can be trusted: a confidence from the evidence, with its reasons.

:func:`photo_confidence` scores what the pipeline saw, each score in [0, 1], and
takes the weakest as the photo's confidence:

- **evidence**: the share of the network's inner crack length whose line evidence
  (:class:`~crackvision.image.network.CrackNetwork` ``ridge``) reaches the level of
  clear cracks (the low level of :func:`~crackvision.image.ridge.evidence_mask`).
  Cracks a person would trace have it; boundaries drawn through texture, shading
  or noise, or across gaps, do not. The fast preset has no ridge stage: there it
  is the share of the pilot's thresholded crack pixels within a crack width of line
  evidence (:func:`~crackvision.image.ridge.polarity_evidence`, measured when the
  polarity is detected on the evidence; not measured otherwise).
- **coverage**: the share of the scene's line evidence that the network traces
  (:func:`evidence_coverage`): the centre lines of the line evidence's mask, in
  pieces at least 3 crack widths long, that lie within 1.5 crack widths of a traced
  crack. It is 1 from 90 % and 0 at 50 %. The evidence score asks whether the cracks
  found are cracks; this one asks whether the cracks seen were found: where crack-like
  lines are left untraced (faint or gapped cracks that close no cell, so their
  cells merge, or cracks that end in the ground) the mosaic is not the one a person
  sees. Not measured by the fast preset (no ridge stage) or for packings.
- **contrast**: the crack contrast over the noise (median ground minus median crack
  intensity, over the robust noise level): 0 at a contrast-to-noise ratio of 2, 1 from 6.
- **resolution**: 1 − the share of interior cells less than 3.5 crack widths
  across (:func:`~crackvision.image.pipeline.near_limit_fraction`): a photo with
  many cells just above the resolution limit has lost some just below it.
- **cells**: the interior cells counted, over 30 (fewer cells than that give
  wide confidence intervals and no distribution to speak of).
- **lattice** (packings only): the share of the interior cells that sit on the
  packing's lattice (:func:`~crackvision.image.packing.lattice_cells`); the others are
  not measured. A packing read with few of its cells on a lattice was not segmented
  cell by cell (or is no packing).
- **packing** (packings only): how clearly the spectrum shows a packing, from its
  regularity (:func:`~crackvision.image.packing.packing_evidence`): 0 at 2.5 (crack
  networks stay below), 1 from 4 (where a scene is read as a packing unasked). A scene
  read as a packing because ``scene="packing"`` was given, whose spectrum shows none,
  is not understood as one.
- **perspective**: how much the cell size drifts across the photo. The log cell
  areas are fitted by a plane over the centroids (of 20 interior cells or more;
  a gradient within 3 standard errors of 0 counts as none); when the fitted area
  grows by a factor r from one side of the cells' extent to the other, the score is
  1 for r ≤ 2 and falls to 0 at r = 8 (an oblique view, or a scene whose cells
  change across it: either way one set of numbers does not describe it).

Below :data:`RELIABLE` the numbers are reported with a plain statement that they are
not reliable, and why.
"""

from __future__ import annotations

import numpy as np

__all__ = ["photo_confidence", "RELIABLE", "contrast_to_noise", "evidence_coverage"]

RELIABLE = 0.5
MIN_CELLS = 30
CNR_LOW, CNR_HIGH = 2.0, 6.0
DRIFT_OK, DRIFT_BAD = 2.0, 8.0
DRIFT_T = 3.0         # the drift counts when the fitted gradient is this many standard errors from 0
DRIFT_MIN_CELLS = 20
REGULARITY_LOW, REGULARITY_HIGH = 2.5, 4.0   # the packing score's 0 and 1
COVERAGE_LOW, COVERAGE_HIGH = 0.5, 0.9        # the coverage score's 0 and 1
COVERAGE_NEAR = 1.5   # evidence within this many crack widths of a traced crack is on it
COVERAGE_PIECE = 3.0  # centre-line pieces shorter than this many crack widths are not counted

REASONS = {
    "evidence": "{:.0f} % of the cracks found have no clear line evidence "
                "(the boundaries may follow texture, shading or noise, or cross gaps)",
    "coverage": "{:.0f} % of the scene's line evidence is not on the cells' boundaries (cracks a person "
                "would see are not traced: their cells merge, or they end in the ground)",
    "contrast": "the cracks stand out from the noise by a contrast-to-noise ratio of {:.1f} only",
    "resolution": "{:.0f} % of the cells are within 3.5 crack widths of the resolution limit "
                  "(smaller cells are lost)",
    "cells": "only {:d} interior cells",
    "lattice": "only {:.0f} % of the cells sit on the packing's lattice (it was not segmented cell by cell, "
               "or is no packing)",
    "packing": "the spectrum shows no regular packing (regularity {:.1f}; a packing reaches 4): the scene may "
               "be no packing of walled cells",
    "perspective": "the cell area changes {:.1f}-fold across the photo (an oblique view, or cells "
                   "that change across the scene)",
}


def contrast_to_noise(dark: np.ndarray, mask: np.ndarray, roi: np.ndarray | None = None) -> float:
    """Median ground minus median crack intensity, over the robust noise (1.4826 × MAD of the pixel-to-3×3-median differences).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> g = np.ones((64, 64), np.float32) + rng.normal(0, 0.05, (64, 64)).astype(np.float32)
    >>> m = np.zeros((64, 64), bool); m[:, 30:34] = True; g[m] -= 0.5
    >>> 5 < contrast_to_noise(g, m) < 15
    True
    """
    import cv2

    from .ridge import crack_contrast

    c = crack_contrast(dark, mask, roi)
    g = np.asarray(dark, np.float32)
    med = cv2.medianBlur(g, 3)
    d = (g - med) if roi is None else (g - med)[roi]
    d = d.ravel()[:: max(1, d.size // 500_000)]
    noise = 1.4826 * float(np.median(np.abs(d - np.median(d))))
    return float(c / noise) if noise > 0 else float("inf")


def evidence_coverage(centre_lines: np.ndarray, paths, crack_width: float, *, untraced: bool = False):
    """The share of the line evidence's centre lines that lie on the traced cracks.

    Parameters
    ----------
    centre_lines : (H, W) bool
        The line evidence's mask thinned to centre lines, in the working image's pixels.
    paths : list of (k, 2) arrays
        The traced cracks (x, y) in the same pixels.
    crack_width : float
        w, pixels.
    untraced : bool
        Also return the centre-line pixels that are not on a traced crack.

    Returns
    -------
    coverage : float or None
        The share of the centre-line pixels (pieces at least 3 w long) within 1.5 w
        of a path; None when there are none.
    untraced : (K, 2) float array
        With ``untraced=True``: the centres (x, y) of the centre-line pixels farther
        than 1.5 w from every path, in the same pixels.

    Examples
    --------
    Two cracks seen, one traced:

    >>> lines = np.zeros((60, 60), bool); lines[10, 5:55] = True; lines[40, 5:55] = True
    >>> evidence_coverage(lines, [np.array([[0.0, 10.5], [60.0, 10.5]])], 3.0)
    0.5
    """
    import cv2

    from .mask import remove_small

    w = float(crack_width)
    lines, _ = remove_small(np.asarray(centre_lines, bool), COVERAGE_PIECE * w)
    total = int(lines.sum())
    if total == 0:
        return (None, np.zeros((0, 2))) if untraced else None
    near = np.zeros(lines.shape, np.uint8)
    thick = max(1, int(round(2 * COVERAGE_NEAR * w)) + 1)
    pts = [np.round((np.asarray(p, np.float64) - 0.5) * 16).astype(np.int32) for p in paths if len(p) >= 2]
    if pts:   # pixel centres at +0.5; 4 bits of sub-pixel position
        cv2.polylines(near, pts, False, 1, thick, cv2.LINE_8, shift=4)
    on = lines & (near > 0)
    coverage = float(np.count_nonzero(on) / total)
    if not untraced:
        return coverage
    rows, cols = np.nonzero(lines & ~on)
    return coverage, np.column_stack([cols + 0.5, rows + 0.5])


def _ramp(x: float | None, zero: float, one: float) -> float | None:
    """A score rising linearly from 0 at `zero` to 1 at `one` (either may be the larger), clipped; None for None."""
    return None if x is None else float(np.clip((x - zero) / (one - zero), 0.0, 1.0))


def _drift(mosaic) -> float:
    """The factor by which a plane fitted to the log cell areas changes across the cells' extent."""
    inner = np.flatnonzero(mosaic.interior)
    if len(inner) < DRIFT_MIN_CELLS:
        return 1.0
    xy = np.asarray(mosaic.cell_centroids)[inner]
    la = np.log(np.maximum(np.asarray(mosaic.cell_areas)[inner], 1e-300))
    A = np.column_stack([np.ones(len(inner)), xy - xy.mean(axis=0)])
    coef, res, *_ = np.linalg.lstsq(A, la, rcond=None)
    g = coef[1:]
    if not np.any(g):
        return 1.0
    # only a gradient well above its standard error counts (cell sizes scatter)
    resid = la - A @ coef
    cov = np.linalg.pinv(A.T @ A) * float(resid @ resid) / max(1, len(inner) - 3)
    gn = np.hypot(*g)
    u = g / gn
    se = float(np.sqrt(max(u @ cov[1:, 1:] @ u, 0.0)))
    if se > 0 and gn < DRIFT_T * se:
        return 1.0
    u = g / np.hypot(*g)
    proj = (xy - xy.mean(axis=0)) @ u
    return float(np.exp(np.hypot(*g) * (proj.max() - proj.min())))


def photo_confidence(mosaic, *, evidence_share: float | None, contrast_to_noise: float | None,
                     near_limit_fraction: float, lattice_share: float | None = None,
                     packing_regularity: float | None = None, coverage: float | None = None) -> dict:
    """The confidence of a photo's mosaic: its scores, the weakest, and the reasons below :data:`RELIABLE`.

    Parameters
    ----------
    mosaic : Mosaic
        The photo's mosaic.
    evidence_share : float or None
        Share of the inner crack length with line evidence (None: not measured).
    contrast_to_noise : float or None
        :func:`contrast_to_noise` (None: not measured).
    near_limit_fraction : float
        :func:`~crackvision.image.pipeline.near_limit_fraction`.
    lattice_share : float or None
        Share of a packing's interior cells on its lattice (None: not a packing).
    packing_regularity : float or None
        A packing's spectral regularity (None: not a packing).
    coverage : float or None
        :func:`evidence_coverage` (None: not measured).

    Returns
    -------
    dict
        ``confidence`` (the lowest score), ``reliable`` (bool), ``scores`` (each
        component), ``reasons`` (a sentence per component below :data:`RELIABLE`),
        ``cell_area_drift``.

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> c = photo_confidence(hexagon_lattice(12, 12), evidence_share=1.0, contrast_to_noise=20.0,
    ...                      near_limit_fraction=0.0)
    >>> c["confidence"], c["reliable"], c["reasons"]
    (1.0, True, [])
    >>> photo_confidence(hexagon_lattice(3, 3), evidence_share=0.3, contrast_to_noise=20.0,
    ...                  near_limit_fraction=0.0)["reasons"][0][:9]
    '70 % of t'
    >>> c = photo_confidence(hexagon_lattice(12, 12), evidence_share=None, contrast_to_noise=None,
    ...                      near_limit_fraction=0.0, lattice_share=0.3)
    >>> c["confidence"], c["reasons"][0][:38]
    (0.3, 'only 30 % of the cells sit on the pack')
    """
    n_cells = int(np.sum(mosaic.interior))
    drift = _drift(mosaic)
    scores = {
        "evidence": None if evidence_share is None else float(np.clip(evidence_share, 0.0, 1.0)),
        "coverage": _ramp(coverage, COVERAGE_LOW, COVERAGE_HIGH),
        "contrast": _ramp(contrast_to_noise, CNR_LOW, CNR_HIGH),
        "resolution": float(np.clip(1.0 - near_limit_fraction, 0.0, 1.0)),
        "cells": float(min(1.0, n_cells / MIN_CELLS)),
        "lattice": None if lattice_share is None else float(np.clip(lattice_share, 0.0, 1.0)),
        "packing": _ramp(packing_regularity, REGULARITY_LOW, REGULARITY_HIGH),
        "perspective": _ramp(drift, DRIFT_BAD, DRIFT_OK),
    }
    known = {k: v for k, v in scores.items() if v is not None}
    conf = float(min(known.values())) if known else 1.0
    values = {"evidence": None if evidence_share is None else 100 * (1 - evidence_share),
              "coverage": None if coverage is None else 100 * (1 - coverage),
              "contrast": contrast_to_noise, "resolution": 100 * near_limit_fraction, "cells": n_cells,
              "lattice": None if lattice_share is None else 100 * lattice_share, "packing": packing_regularity,
              "perspective": drift}
    reasons = [REASONS[k].format(values[k]) for k, v in known.items() if v < RELIABLE]
    return {"confidence": conf, "reliable": conf >= RELIABLE, "scores": scores, "reasons": reasons,
            "cell_area_drift": drift}
