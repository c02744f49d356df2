"""Crack generations from the widths: two classes only where the length-weighted widths have a valley."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import stats

from crackvision.image import extract_mosaic
from crackvision.image.network import width_classes

SAMPLES = Path(__file__).parent.parent / "sample_images"


def _quantiles(dist, n: int) -> np.ndarray:
    """`n` points at the mid-quantiles of `dist`: a sample without noise."""
    return dist.ppf((np.arange(n) + 0.5) / n)


def test_a_skewed_single_class_of_widths_does_not_split():
    """Log widths of a gamma distribution (shape 2): one class, most length at 1.6-3 px, a tail past 6 px.

    Its density is log-concave, so smoothed with any Gaussian kernel it keeps one mode: no valley.
    The two halves Otsu would cut it into still have medians more than 1.5 times apart.
    """
    lw = np.log(1.6) + _quantiles(stats.gamma(2.0, scale=0.3), 400)
    w, L = np.exp(lw), np.ones(400)
    assert np.exp(np.median(lw[lw > np.median(lw)])) > 1.5 * np.exp(np.median(lw[lw < np.median(lw)]))
    assert width_classes(w, L) is None
    assert width_classes(w, np.linspace(10.0, 30.0, 400)) is None   # longer wide cracks: still one class


def test_two_width_classes_split_at_the_bottom_of_their_valley():
    """75 % of the length at 2.5 px and 25 % at 8 px (log-normal, sigma 0.25 each): the split is where
    the smoothed two-class density is lowest, shifted from the midpoint towards the smaller class."""
    s = 0.25
    lw = np.r_[_quantiles(stats.norm(np.log(2.5), s), 300), _quantiles(stats.norm(np.log(8.0), s), 100)]
    split = width_classes(np.exp(lw), np.ones(400))
    assert split is not None
    # the kernel's bandwidth (Silverman's, for the within-class spread s over 400 chains) widens each class
    sd = np.hypot(s, 0.9 * s * 400 ** -0.2)
    x = np.linspace(np.log(2.5), np.log(8.0), 2001)
    density = 0.75 * stats.norm.pdf(x, np.log(2.5), sd) + 0.25 * stats.norm.pdf(x, np.log(8.0), sd)
    bottom = x[np.argmin(density)]
    assert abs(np.log(split) - bottom) < 0.02
    assert np.log(split) > 0.5 * (np.log(2.5) + np.log(8.0)) + 0.03


def test_desert_cracks_read_as_one_generation():
    """sample_images/mud_nobiax_desert_cracks.jpg, the whole photo.

    By eye (the photo at 800 px, and the window of columns and rows 300-684 at 2x): one
    generation of small polygons, 30-60 px across, whose cracks are 1.5-3 px wide; a few
    longer, darker cracks 4-8 px wide run among them but end in the ground or on fine
    cracks and do not close polygons of their own. So there is no older network to peel
    out: the primary network is the whole one.
    """
    m, info = extract_mosaic(SAMPLES / "mud_nobiax_desert_cracks.jpg", network="primary")
    assert info["generations"]["levels"] == 1
    assert info["generations"]["split_width"] is None
    assert info["stages"]["network"].startswith("skipped")
