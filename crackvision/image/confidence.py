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

__all__ = ["photo_confidence", "RELIABLE", "contrast_to_noise"]

RELIABLE = 0.5
MIN_CELLS = 30
CNR_LOW, CNR_HIGH = 2.0, 6.0
DRIFT_OK, DRIFT_BAD = 2.0, 8.0
DRIFT_T = 3.0         # the drift counts when the fitted gradient is this many standard errors from 0
DRIFT_MIN_CELLS = 20
REGULARITY_LOW, REGULARITY_HIGH = 2.5, 4.0   # the packing score's 0 and 1

REASONS = {
    "evidence": "{:.0f} % of the cracks found have no clear line evidence "
                "(the boundaries may follow texture, shading or noise, or cross gaps)",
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
                     packing_regularity: float | None = None) -> dict:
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
        "contrast": (None if contrast_to_noise is None else
                     float(np.clip((contrast_to_noise - CNR_LOW) / (CNR_HIGH - CNR_LOW), 0.0, 1.0))),
        "resolution": float(np.clip(1.0 - near_limit_fraction, 0.0, 1.0)),
        "cells": float(min(1.0, n_cells / MIN_CELLS)),
        "lattice": None if lattice_share is None else float(np.clip(lattice_share, 0.0, 1.0)),
        "packing": (None if packing_regularity is None else
                    float(np.clip((packing_regularity - REGULARITY_LOW) / (REGULARITY_HIGH - REGULARITY_LOW), 0.0, 1.0))),
        "perspective": float(np.clip((DRIFT_BAD - drift) / (DRIFT_BAD - DRIFT_OK), 0.0, 1.0)),
    }
    known = {k: v for k, v in scores.items() if v is not None}
    conf = float(min(known.values())) if known else 1.0
    values = {"evidence": None if evidence_share is None else 100 * (1 - evidence_share),
              "contrast": contrast_to_noise, "resolution": 100 * near_limit_fraction, "cells": n_cells,
              "lattice": None if lattice_share is None else 100 * lattice_share, "packing": packing_regularity,
              "perspective": drift}
    reasons = [REASONS[k].format(values[k]) for k, v in known.items() if v < RELIABLE]
    return {"confidence": conf, "reliable": conf >= RELIABLE, "scores": scores, "reasons": reasons,
            "cell_area_drift": drift}
