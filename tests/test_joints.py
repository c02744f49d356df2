"""Straight joint sets broken by texture (crackvision.image.joints) and the Orkney rhombs."""

from pathlib import Path

import numpy as np
import pytest

from crackvision.image.joints import _crossings, crack_directions, joint_sets
from crackvision.image.pipeline import extract_mosaic
from crackvision.image.ridge import ridge_response

DATA = Path(__file__).parent / "data"
SAMPLES = Path(__file__).parent.parent / "sample_images"

SIZE, SPACING, WIDTH, ANGLES = 360, 90.0, 5.0, (60.0, 120.0)
ORIGIN = (SIZE / 2, SIZE / 2 + 45.0)   # a crossing of the two sets: no rhomb corner within 24 px of the frame


def _crossing(k, m):
    """(x, y) where joint k of the 60° set crosses joint m of the 120° set (joints `SPACING` apart)."""
    rows = [[-np.sin(np.deg2rad(a)), np.cos(np.deg2rad(a))] for a in ANGLES]
    x, y = np.linalg.solve(np.array(rows), [k * SPACING, m * SPACING])
    return np.array([x + ORIGIN[0], y + ORIGIN[1]])


# breaks (discs of ground, radius 20 px = 4 w, so 8 w of joint gone) at the middles of six rhomb sides
BREAK_SIDES = [((0, 0), (0, 1)), ((0, 0), (1, 0)), ((-1, 0), (-1, 1)), ((0, -1), (1, -1)), ((1, 0), (1, 1)),
               ((-1, -1), (0, -1))]
BREAK_RADIUS = 20.0


def _joint_scene(rng=1):
    """Two joint sets (60° and 120°, 90 px apart, 5 px wide, dark) on blotchy ground, with breaks.

    The blotches (smoothed noise, grey about 0.45-0.95 against the joints' 0.25) are dark enough for
    the threshold to read many of them, as lichen on a rock pavement.

    Returns the uint8 image and the breaks (x, y, r).
    """
    import cv2

    gen = np.random.default_rng(rng)
    yy, xx = np.mgrid[:SIZE, :SIZE].astype(np.float64)
    blots = cv2.GaussianBlur(gen.standard_normal((SIZE, SIZE)), (0, 0), 3.0)
    ground = 0.7 + 0.25 * np.tanh(2 * blots / blots.std()) + 0.02 * gen.standard_normal((SIZE, SIZE))
    g = ground.copy()
    for deg in ANGLES:
        t = np.deg2rad(deg)
        d = (xx - ORIGIN[0]) * -np.sin(t) + (yy - ORIGIN[1]) * np.cos(t)
        for k in SPACING * np.arange(-4, 5):
            g[np.abs(d - k) < WIDTH / 2] = 0.25
    breaks = []
    for a, b in BREAK_SIDES:
        x, y = (_crossing(*a) + _crossing(*b)) / 2
        inside = np.hypot(xx - x, yy - y) < BREAK_RADIUS
        g[inside] = ground[inside]
        breaks.append((x, y, BREAK_RADIUS))
    return (np.clip(g, 0, 1) * 255).astype(np.uint8), breaks


def test_joint_sets_broken_by_texture_read_as_their_rhombs():
    img, breaks = _joint_scene()
    yy, xx = np.mgrid[:SIZE, :SIZE]
    for x, y, r in breaks:   # the breaks are real: nothing as dark as a joint in them
        assert img[np.hypot(xx - x, yy - y) < r].min() > 0.3 * 255
    from shapely.geometry import Point, Polygon

    m, info = extract_mosaic(img)
    assert info["stages"]["joints"].startswith("run (straight joint sets")
    # a rhomb between joints s apart crossing at 60° has area s² / sin 60°; the whole rhombs in the frame
    # are those whose four corners lie inside it with room for the joints
    area = SPACING ** 2 / np.sin(np.deg2rad(60.0))
    whole = []
    for k in range(-5, 5):
        for j in range(-5, 5):
            corners = np.array([_crossing(k, j), _crossing(k + 1, j), _crossing(k + 1, j + 1), _crossing(k, j + 1)])
            margin = np.minimum(corners, SIZE - corners).min()
            assert abs(margin) > 2 * WIDTH   # the construction: each rhomb is clearly in the frame or cut by it
            if margin > 0:
                whole.append(corners)
    assert len(whole) == 5
    cents, areas = m.cell_centroids[m.interior], m.cell_areas[m.interior]
    for corners in whole:
        # each whole rhomb is one cell: one centroid inside it, at its centre, with its area
        inside = [k for k, c in enumerate(cents) if Polygon(corners).contains(Point(c))]
        assert len(inside) == 1
        k = inside[0]
        assert np.hypot(*(cents[k] - corners.mean(axis=0))) < WIDTH and abs(areas[k] / area - 1.0) < 0.03
    # any other interior cell is a piece of a rhomb the frame cuts, closed by the outlines of blotches
    assert len(cents) - len(whole) <= 1 and areas.sum() - len(whole) * area < 0.25 * area


def test_cracks_in_every_direction_are_not_joint_sets():
    from crackvision.render import render_mosaic
    from crackvision.synth import poisson_voronoi

    img, _ = render_mosaic(poisson_voronoi(60, size=300.0, rng=3), crack_width=4)
    g = np.asarray(img, np.float32)
    g = g.mean(axis=2) if g.ndim == 3 else g
    g = g / g.max()
    r = ridge_response(g, 4.0, contrast=0.5)
    _, conc, _ = crack_directions(r, g < 0.5)
    j = joint_sets(r, g < 0.5, 4.0)
    assert conc < 0.5 and not j.is_joints and not j.lines.any()


def test_whole_cracks_skip_the_joint_stage():
    # this rectilinear craquelure's cracks run in two directions, but the threshold reads them as lines
    # (no texture breaks them): no joint lines
    _, info = extract_mosaic(DATA / "ge230_gap.png")
    assert info["stages"]["joints"].startswith("skipped: the threshold read the cracks as lines")


def test_crossings_tell_x_from_t():
    # by hand: a horizontal segment crossed in its middle by a vertical one (X); a vertical one ending
    # on it (T); a vertical one far off (no crossing)
    segs = np.array([[0, 50, 100, 50], [50, 0, 50, 100], [20, 0, 20, 50], [200, 0, 200, 100]], float)
    assert _crossings(segs, np.array([0, 1, 1, 1]), 2.0) == (1, 1)


def _shoelace(pts):
    x, y = np.asarray(pts, float).T
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _cells_inside(m, rhomb):
    """Areas of the interior cells whose centroids lie inside the quadrilateral `rhomb`, largest first."""
    from shapely.geometry import Point, Polygon

    poly = Polygon(rhomb)
    cents, areas = m.cell_centroids[m.interior], m.cell_areas[m.interior]
    return sorted((a for c, a in zip(cents, areas) if poly.contains(Point(c))), reverse=True)


# corners (x, y) of two rhombs of rock_joints_orkney.tiff, photo pixels, marked by eye: the right half
# of the photo at 2.5x, contrast-stretched, with a 20 px grid. Two joint sets, one running down to the
# right at about 55°, the other steeply down to the left at about 110°, dark grooves 5-10 px wide with
# light lichen over parts of them. The two rhombs lie one above the other and share the X junction
# near (276, 140). The upper one's upper-right side is one joint broken by a lichen strip near
# (380-395, 90-130); the lower one's lower-right side, (390, 297)-(348, 422), is a faint joint under lichen.
RHOMB_UPPER = [(318, 22), (425, 185), (390, 297), (276, 140)]
RHOMB_LOWER = [(276, 140), (390, 297), (348, 422), (263, 305)]


def _check_rhomb(m, rhomb):
    inside = _cells_inside(m, rhomb)
    # the rhomb is one cell (the hand-marked corners are good to a few pixels: its area to 20 %); small
    # cells of lichen outlines at its corners may sit inside the quadrilateral beside it
    assert inside and abs(inside[0] / _shoelace(rhomb) - 1.0) < 0.2
    assert sum(inside[1:]) < 0.1 * _shoelace(rhomb)


@pytest.mark.parametrize("rhomb", [RHOMB_UPPER, RHOMB_LOWER], ids=["upper", "lower"])
def test_orkney_photo_reads_the_rhombs_seen_by_eye(rhomb):
    m, info = extract_mosaic(SAMPLES / "rock_joints_orkney.tiff")
    assert info["stages"]["joints"].startswith("run (straight joint sets")
    _check_rhomb(m, rhomb)


@pytest.mark.parametrize("rhomb", [RHOMB_UPPER, RHOMB_LOWER], ids=["upper", "lower"])
def test_orkney_crop_reads_the_rhombs_seen_by_eye(rhomb):
    """The same rhombs in a crop of the photo (columns 256-476, rows 0-440: tests/data/orkney_rhombs.png)."""
    m, info = extract_mosaic(DATA / "orkney_rhombs.png")
    assert info["stages"]["joints"].startswith("run (straight joint sets")
    _check_rhomb(m, [(x - 256, y) for x, y in rhomb])
