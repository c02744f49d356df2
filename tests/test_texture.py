"""Texture edges: a low class of line evidence (loops through streaky paint) is removed, real cracks stay.

``image3_texture_loops.png`` is the whole of craquelure_image3.jpg (as read, 1772 × 1181)
reduced to 565 × 377 px (INTER_AREA), the scale the balanced preset works at on the
photo. Counted by eye on it (enlarged 2× and 4×): five whole polygons lie inside the
frame and are bounded all round by cracks the network traces — the large polygon at the
left, (170, 130); the one left of the arc crack at the top right, (420, 150); the one
right of it, (485, 165); and the two on the long dark crack in the middle, (300, 242)
and (360, 240). The one at (300, 242) holds no crack from (295, 240) to (330, 240): it
is one polygon, which main's pipeline split in two through the paint near x = 313.
Four more whole polygons, (355, 260), (373, 263), (415, 245) and (500, 280), have cracks
that are faint or broken in places. Everything else that main's pipeline closed on this
image (16 of its 21 interior cells, e.g. around (366, 285), (480, 318), (517, 312)) is
a loop through blank streaky paint inside a polygon.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from crackvision.image import extract_mosaic
from crackvision.image.texture import MIN_SEPARATION, evidence_classes, texture_class

DATA = Path(__file__).parent / "data"
CLOSED_POLYGONS = [(170, 130), (420, 150), (485, 165), (300, 242), (360, 240)]
# whole polygons whose cracks are partly untraced (faint or broken): one cell each, or none
OTHER_POLYGONS = [(355, 260), (373, 263), (415, 245), (500, 280)]


def _cells_at(mosaic, points):
    polys = mosaic.to_polygons()
    return [np.flatnonzero(shapely.contains_xy(polys, x, y)) for x, y in points]


@pytest.fixture(scope="module")
def image3():
    return extract_mosaic(DATA / "image3_texture_loops.png")


def test_each_closed_polygon_is_one_interior_cell(image3):
    m, _ = image3
    hits = _cells_at(m, CLOSED_POLYGONS)
    cells = [int(h[0]) for h in hits]
    assert all(len(h) == 1 for h in hits)
    assert all(m.interior[c] for c in cells)
    assert len(set(cells)) == len(CLOSED_POLYGONS)
    # the polygon at (300, 242) is one cell across its blank paint
    assert [h.tolist() for h in _cells_at(m, [(295, 240), (313, 240), (330, 240)])] == [[cells[3]]] * 3


def test_no_interior_cell_is_a_loop_through_the_paint(image3):
    m, info = image3
    polygons = {int(c) for h in _cells_at(m, CLOSED_POLYGONS + OTHER_POLYGONS) for c in h}
    # every interior cell holds a polygon counted by eye: none is a loop in blank paint
    assert set(np.flatnonzero(m.interior).tolist()) <= polygons
    assert "low evidence class" in info["stages"]["texture"]


def _classes_sample(rng, low_share=0.25, low=0.6, high=1.8, spread=0.08):
    n_low = int(round(200 * low_share))
    ev = np.r_[low * np.exp(rng.normal(0, spread, n_low)), high * np.exp(rng.normal(0, 0.25, 200 - n_low))]
    return ev, rng.uniform(20, 80, 200), np.r_[np.ones(n_low, bool), np.zeros(200 - n_low, bool)]


def test_a_separated_low_class_is_found_exactly():
    rng = np.random.default_rng(3)
    ev, lengths, truth = _classes_sample(rng)
    c = evidence_classes(ev, lengths)
    # D = √2 ln 3 / √(0.08² + 0.25²) = 5.92 for the classes drawn (sampling moves it a little)
    assert abs(c.separation - 5.92) < 0.6
    assert c.low.tolist() == truth.tolist()
    assert abs(np.log(c.levels[0] / 0.6)) < 0.05 and abs(np.log(c.levels[1] / 1.8)) < 0.1


def test_one_broad_class_of_real_cracks_removes_nothing():
    rng = np.random.default_rng(4)
    ev = np.exp(rng.normal(np.log(1.4), 0.35, 300))   # mud: a continuum, no gap
    removed, c = texture_class(ev, rng.uniform(20, 80, 300), fitted=np.ones(300, bool), ground_level=1.0)
    assert c.separation < MIN_SEPARATION
    assert not removed.any()


def test_a_low_class_the_ground_does_not_reach_is_not_texture():
    rng = np.random.default_rng(5)
    ev, lengths, truth = _classes_sample(rng)
    fitted = np.ones(len(ev), bool)
    assert texture_class(ev, lengths, fitted=fitted, ground_level=0.9)[0].tolist() == truth.tolist()
    assert not texture_class(ev, lengths, fitted=fitted, ground_level=0.5)[0].any()


def test_a_low_class_holding_most_of_the_length_is_not_texture():
    rng = np.random.default_rng(6)
    ev, lengths, _ = _classes_sample(rng, low_share=0.7)
    assert not texture_class(ev, lengths, fitted=np.ones(len(ev), bool), ground_level=0.9)[0].any()


def test_inputs_are_not_modified():
    rng = np.random.default_rng(7)
    ev, lengths, _ = _classes_sample(rng)
    e0, l0 = ev.copy(), lengths.copy()
    texture_class(ev, lengths, fitted=np.ones(len(ev), bool), ground_level=0.9)
    assert np.array_equal(ev, e0) and np.array_equal(lengths, l0)
