"""Real photos traced as a careful person would: gaps, dead ends, crack generations, confidence.

The crops in tests/data are cut from the sample photos; the expected values were
established by eye on the crops (enlarged 2x), not from the pipeline's output:

- ``ge230_gap.png`` (craquelure_ge230.jpg, columns 230-530, rows 60-360): a vertical
  crack at x ~ 160 runs from the upper horizontal crack (y ~ 62) down to the lower
  one (y ~ 215), faint and broken over its lowest 15 px. A person closes it: the
  ground left of it (100, 130) and right of it (200, 130) are two cells. A short hair
  crack leaves the left crack at (50, 150) and stops after ~20 px in the left cell,
  and another stops in the right cell near (215, 200): both are dead ends, so
  (70, 130) and (70, 165) lie in one cell, and so do (215, 160) and (215, 185).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import shapely

from crackvision.image import extract_mosaic
from crackvision.image.network import crack_generations, merge_cells_across, trace_network
from crackvision.measure import measure

DATA = Path(__file__).parent / "data"


def cell_at(mosaic, x: float, y: float) -> int:
    """The cell whose chord polygon holds (x, y); -1 if none."""
    k = np.flatnonzero(shapely.contains_xy(mosaic.to_polygons(), x, y))
    return int(k[0]) if len(k) else -1


@pytest.fixture(scope="module", params=["balanced", "accurate"])
def ge230_gap(request):
    return extract_mosaic(DATA / "ge230_gap.png", preset=request.param)


def test_a_faint_broken_crack_is_closed(ge230_gap):
    m, info = ge230_gap
    left, right = cell_at(m, 100, 130), cell_at(m, 200, 130)
    assert left >= 0 and right >= 0 and left != right
    assert m.interior[left] and m.interior[right]
    assert "dead ends along minimum-cost paths" in info["stages"]["bridge_gaps"]


def test_a_dead_end_crack_stays_open(ge230_gap):
    m, _ = ge230_gap
    assert cell_at(m, 70, 130) == cell_at(m, 70, 165) >= 0
    assert cell_at(m, 215, 160) == cell_at(m, 215, 185) >= 0


def test_traced_paths_follow_the_crack_not_the_chord(ge230_gap):
    """Traced paths run along dark pixels: darker than the chords, and dark on nearly every edge."""
    m, info = ge230_gap
    grey = cv2.imread(str(DATA / "ge230_gap.png"), cv2.IMREAD_GRAYSCALE).astype(float)
    net = info["crack_network"]
    ground, darkest = np.median(grey), np.percentile(grey, 1)

    def median_along(p):
        seg = np.concatenate([np.linspace(a, b, max(2, int(np.hypot(*(b - a))) + 1)) for a, b in zip(p[:-1], p[1:])])
        r = np.clip(seg[:, 1].astype(int), 0, grey.shape[0] - 1)
        c = np.clip(seg[:, 0].astype(int), 0, grey.shape[1] - 1)
        return float(np.median(grey[r, c]))

    dark, checked = 0, 0
    for e in np.flatnonzero((net.edge_cells >= 0).all(axis=1)):
        p = net.path(e)
        if np.hypot(*(p[-1] - p[0])) < 20:
            continue
        checked += 1
        traced, chord = median_along(p), median_along(p[[0, -1]])
        assert traced <= chord + 5, f"edge {e}: the traced path is lighter than its chord"
        dark += traced < ground - 0.25 * (ground - darkest)
    assert checked >= 8 and dark >= 0.85 * checked


def _two_generation_scene(rng=0, thin=2):
    """Squares 96 px cut by wide cracks (9 px); in 5 of the 16 squares a thin crack (`thin` px) from side to side.

    Returns the image (cracks dark) and, for each thin crack, a point on either side of it.
    """
    r = np.random.default_rng(rng)
    img = np.full((4 * 96 + 40, 4 * 96 + 40), 200, np.uint8)
    for k in range(5):
        c = 20 + 96 * k
        img[:, c - 4:c + 5] = 40
        img[c - 4:c + 5, :] = 40
    sides = []
    for (i, j) in [(0, 0), (1, 2), (2, 1), (3, 3), (2, 3)]:
        x0, y0 = 20 + 96 * j, 20 + 96 * i
        if (i + j) % 2:   # vertical thin crack
            x = x0 + 40 + int(r.integers(0, 16))
            img[y0:y0 + 96, x - thin // 2:x - thin // 2 + thin] = 60
            sides.append(((x - 20, y0 + 48), (x + 20, y0 + 48)))
        else:
            y = y0 + 40 + int(r.integers(0, 16))
            img[y - thin // 2:y - thin // 2 + thin, x0:x0 + 96] = 60
            sides.append(((x0 + 48, y - 20), (x0 + 48, y + 20)))
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    noise = r.normal(0, 4, img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8), sides


def test_network_primary_removes_the_thin_cracks_that_end_on_wide_ones():
    img, sides = _two_generation_scene()
    m_all, info = extract_mosaic(img)
    assert info["generations"]["levels"] == 2
    for a, b in sides:   # the thin cracks split their squares
        assert cell_at(m_all, *a) != cell_at(m_all, *b)
    m_prim, info_p = extract_mosaic(img, network="primary")
    for a, b in sides:   # ... and are gone from the primary network
        assert cell_at(m_prim, *a) == cell_at(m_prim, *b) >= 0
    assert int(m_prim.interior.sum()) == 16   # the 4 x 4 squares, whole again
    assert "kept generations <= 1" in info_p["stages"]["network"]
    # the wide cracks are all of the first generation, the thin ones of the second
    net = info["crack_network"]
    inner = (net.edge_cells >= 0).all(axis=1)
    assert set(net.generation[inner].tolist()) == {1, 2}


def test_one_generation_when_the_widths_do_not_split():
    img, _ = _two_generation_scene(thin=9)   # every crack 9 px wide
    m, info = extract_mosaic(img)
    assert info["generations"]["levels"] == 1
    assert info["generations"]["split_width"] is None


def test_merge_cells_across_keeps_the_labels_tiling():
    lab = np.array([[1, 1, 2, 2], [1, 1, 2, 2], [3, 3, 4, 4]], np.int32)
    out = merge_cells_across(lab, np.array([1, 2, 3, 4]), np.array([[0, 1], [2, 3], [0, 2], [1, 3]]),
                             np.array([True, True, False, False]))
    assert sorted(np.unique(out).tolist()) == [1, 2]
    assert (out[:2] == out[0, 0]).all() and (out[2] == out[2, 0]).all()
    assert np.array_equal(lab, np.array([[1, 1, 2, 2], [1, 1, 2, 2], [3, 3, 4, 4]]))   # input unchanged


def test_share_out_cells_splits_a_strip_down_its_middle_and_keeps_the_input():
    from crackvision.image.network import share_out_cells

    lab = np.zeros((20, 30), np.int32)
    lab[:, 1:12], lab[:, 18:29], lab[:, 12:18] = 1, 2, 3   # a strip 6 px wide (label 3); 0 at the far columns
    before = lab.copy()
    out = share_out_cells(lab, np.array([1, 2, 3]), np.array([False, False, True]))
    assert np.array_equal(lab, before)                      # input unchanged
    assert (out[:, 12:15] == 1).all() and (out[:, 15:18] == 2).all()   # 3 px to each side
    assert (out[:, [0, 29]] == 0).all() and not (out == 3).any()       # outside stays outside


def test_traced_cells_of_a_bowed_crack_have_the_area_of_the_curve():
    """Two cells split by a sine-shaped crack: traced areas follow the curve, chords do not."""
    from crackvision.image.graph import mosaic_from_labels
    from crackvision.image.network import traced_cells

    yy, xx = np.mgrid[:80, :120]
    amp = 8.0
    lab = np.where(xx < 60 + amp * np.sin(np.pi * yy / 80.0), 1, 2).astype(np.int32)
    m, gi = mosaic_from_labels(lab, crack_width=2.0, refine=False)
    net = trace_network(m, gi.labels, gi.cell_labels, mask=np.zeros(lab.shape, bool), crack_width=2.0)
    net, _ = crack_generations(m, net)
    areas, perims = traced_cells(m, net)
    left = cell_at(m, 10, 40)
    # the left cell holds the pixels with x < 60 + 8 sin(pi y / 80): 60 * 80 + 8 * 80 * 2 / pi
    truth = float((lab == 1).sum())
    assert abs(areas[left] - truth) < 0.01 * truth
    assert abs(m.cell_areas[left] - truth) > 0.05 * truth   # the chord misses the bulge
    assert abs(areas.sum() - m.domain.area) < 1e-6 * m.domain.area


def test_noise_is_not_a_mosaic_it_can_trust():
    rng = np.random.default_rng(3)
    noise = rng.uniform(0, 255, (300, 300)).astype(np.uint8)
    try:
        r = measure(noise, n_boot=0)
    except Exception as exc:   # refusing is fine too
        assert "cell" in str(exc) or "crack" in str(exc)
        return
    conf = r.to_dict()["confidence"]
    assert not conf["reliable"] and conf["reasons"]


def test_a_clean_photo_is_reliable_and_says_so():
    r = measure(DATA / "ge230_gap.png", n_boot=0)
    d = r.to_dict()
    assert d["confidence"]["scores"]["evidence"] > 0.8 and d["confidence"]["scores"]["contrast"] == 1.0


def _honeycomb_with_loose_cracks(side=40.0, w=4, loose=True):
    """A rendered honeycomb (480 x 400 px) and, with `loose`, a straight crack 0.9 side long across the middle of
    every cell whose centre is more than a side from the frame, at a random angle: both ends in the ground, at
    least 16 px (4 w) from every wall, so it closes no cell and no gap join reaches it.

    Returns the image, the true mosaic, the true cracks' length in the frame (the cells' sides, not the frame),
    the loose cracks' length each and their (n, 2, 2) end points.
    """
    from crackvision.render import render_mosaic
    from crackvision.synth import hexagon_lattice

    W, H = 480, 400
    truth_in = hexagon_lattice(domain=(0, 0, W, H), side=side, rotation=7, offset=(3, 5))
    img, truth = render_mosaic(truth_in, crack_width=w, blur=0.8, noise=0.02, rng=0)
    inner_edges = (np.asarray(truth.edge_cells) >= 0).all(axis=1)
    length = float(np.asarray(truth.edge_lengths)[inner_edges].sum())
    half = 0.45 * side
    segments = []
    if loose:
        rng = np.random.default_rng(1)
        dark = int(np.percentile(img, 1))
        for c in np.asarray(truth.cell_centroids):
            if not (side < c[0] < W - side and side < c[1] < H - side):
                continue
            a = rng.uniform(0.0, np.pi)
            u = half * np.array([np.cos(a), np.sin(a)])
            ends = [tuple(np.round((q - 0.5) * 16).astype(int)) for q in (c + u, c - u)]
            cv2.line(img, ends[0], ends[1], dark, w, cv2.LINE_AA, shift=4)
            segments.append((c + u, c - u))
    return img, truth, length, 2 * half, np.array(segments).reshape(-1, 2, 2)


def test_cracks_left_untraced_lower_the_coverage():
    """The coverage score: the share of the line evidence that the network traces.

    A rendered honeycomb is traced whole: coverage at least 90 %, score 1. The same
    honeycomb with a loose straight crack across the middle of 30 cells (dead ends both
    sides, closing nothing; the cells stay the 30 hexagons) holds line evidence the
    network cannot trace. The expected coverage comes from the drawn lengths: the
    cells' sides L over L plus the loose cracks' length, each loose crack's evidence
    counted between its drawn length less a crack width at each end (where the mask
    tapers) and that plus half the line filter (2 w) at each end (the evidence averages
    4 w along the line, past its end); the junctions' blobs shorten the sides' centre
    lines by about a crack width each, which the lower bound allows for.
    """
    from crackvision.image.confidence import COVERAGE_HIGH, COVERAGE_LOW

    img, truth, length, _, _ = _honeycomb_with_loose_cracks(loose=False)
    m, info = extract_mosaic(img)
    assert info["confidence"]["scores"]["coverage"] == 1.0 and len(info["untraced_evidence"]) == 0
    img, truth, length, each, segments = _honeycomb_with_loose_cracks()
    m, info = extract_mosaic(img)
    w, n = 4.0, len(segments)
    assert n == 30 and int(m.interior.sum()) == int(truth.interior.sum()) == 30
    assert set(m.cell_sizes[m.interior].tolist()) == {6}
    n_sides = int((np.asarray(truth.edge_cells) >= 0).all(axis=1).sum())
    lo = (length - n_sides * w) / (length - n_sides * w + n * (each + 4 * w))
    hi = length / (length + n * (each - 2 * w))
    score = info["confidence"]["scores"]["coverage"]
    coverage = COVERAGE_LOW + score * (COVERAGE_HIGH - COVERAGE_LOW)
    assert lo <= coverage <= hi, (lo, coverage, hi)
    assert 0.0 < score < 1.0
    # what is left untraced is the loose cracks (within a crack width of one), and every one of them
    pts = info["untraced_evidence"]
    a, b = segments[:, 0], segments[:, 1]
    t = np.clip((((pts[:, None] - a) * (b - a)).sum(-1)) / ((b - a) ** 2).sum(-1), 0.0, 1.0)
    dist = np.hypot(*(pts[:, None] - (a + t[..., None] * (b - a))).transpose(2, 0, 1))
    assert dist.min(axis=1).max() <= 2 * w   # the evidence averages 4 w along the line, past its ends
    assert (np.bincount(dist.argmin(axis=1), minlength=n) >= each - 4 * w).all()


def test_geojson_edges_follow_the_traced_cracks(tmp_path):
    import json

    r = measure(DATA / "ge230_gap.png", n_boot=0)
    fc = r.geojson("edges")
    edges = fc["features"]
    assert len(edges) == r.mosaic.n_edges and {f["geometry"]["type"] for f in edges} == {"LineString"}
    curved = [f for f in edges if len(f["geometry"]["coordinates"]) > 2]
    assert curved, "no edge follows its crack"
    up = np.array([1.0, -1.0])  # the file holds (column, -row)
    for f in edges:
        pr = f["properties"]
        assert pr["traced_length_px"] >= pr["length_px"] - 1e-9
        assert set(pr) >= {"width_px", "generation", "evidence"}
        c = f["geometry"]["coordinates"]
        assert np.allclose(c[0], r.mosaic.nodes[pr["u"]] * up) and np.allclose(c[-1], r.mosaic.nodes[pr["v"]] * up)
    json.dumps(fc, allow_nan=False)


def test_brood_comb_is_read_as_a_packing():
    m, info = extract_mosaic(DATA / "brood_crop.png")
    assert info["scene"] == "packing" and info["stages"]["scene"].startswith("packing (auto")
    sides = m.cell_sizes[m.interior]
    assert abs(sides.mean() - 6.0) < 0.1


def test_scene_option_is_checked():
    from crackvision.errors import ParameterError

    with pytest.raises(ParameterError, match="scene"):
        extract_mosaic(DATA / "ge230_gap.png", scene="foam")
    with pytest.raises(ParameterError, match="network"):
        extract_mosaic(DATA / "ge230_gap.png", network="secondary")


SAMPLES = Path(__file__).parent.parent / "sample_images"


@pytest.mark.parametrize("photo, polarity", [
    # by eye: dark joints between grey rock speckled with light lichen (the lichen's light
    # specks close more "cells" than the joints do, so coverage alone reads light cracks)
    ("rock_joints_orkney.tiff", "dark"),
    # light cracks in dark varnish
    ("craquelure_nga_crop.png", "light"),
    # dark cracks between light mud plates
    ("mud_polyhaven_dry03.jpg", "dark"),
])
def test_the_polarity_is_the_one_the_cracks_are_lines_in(photo, polarity):
    _, info = extract_mosaic(SAMPLES / photo, preset="fast")
    assert info["polarity"] == polarity
    assert "line evidence" in info["stages"]["polarity"]


def test_fast_preset_does_not_trust_texture_read_as_cracks():
    # Orkney: with no ridge stage, fast's threshold reads the lichen; most of those
    # "cracks" have no line evidence, and the confidence says so
    r = measure(SAMPLES / "rock_joints_orkney.tiff", preset="fast", n_boot=0)
    conf = r.to_dict()["confidence"]
    assert not conf["reliable"]
    assert conf["scores"]["evidence"] < 0.5 and any("line evidence" in s for s in conf["reasons"])
    # a clean craquelure (its network within 3 px of the published skeleton: bench_real.py)
    # keeps its evidence in fast too
    clean = measure(SAMPLES / "craquelure_fl187.jpg", preset="fast", n_boot=0).to_dict()["confidence"]
    assert clean["reliable"] and clean["scores"]["evidence"] > 0.8


@pytest.mark.parametrize("photo", ["mud_nobiax_desert_cracks.jpg", "mud_nobiax_ground_cracked.jpg"])
def test_the_mosaic_of_a_real_photo_tiles_its_frame(photo):
    # refinement moves each node on its own and can push one past a neighbour's edge or
    # out of the frame (on these photos, without the check, overlapping cells and holes)
    m, info = extract_mosaic(SAMPLES / photo)
    m.validate()   # simple cells, no crossings, every inner edge between two cells, areas sum to the frame
    assert abs(m.cell_areas.sum() - m.domain.area) < 1e-6 * m.domain.area


def test_network_primary_removes_a_thin_mud_crack_and_keeps_the_wide_ones():
    """A crop of mud_nobiax_ground_cracked.jpg (columns 300–812, rows 250–762, halved to 256 px).

    By eye (the crop at 3x with a 16 px grid): wide black cracks, 7–10 px, run from
    (98, 76) down to (58, 113) at the upper left, down the right middle from (175, 164)
    to (172, 196), and at the lower left from (78, 213) to (59, 233); inside the polygon
    left of the centre a thin brown crack, 2–3 px and much lighter, runs from (104, 154)
    to (57, 174) and ends on other cracks at both ends (each pair of points below lies
    7–10 px either side of a crack, across it). The thin crack is secondary:
    the primary network merges the ground on its two sides, and keeps every wide crack.
    """
    m_all, info = extract_mosaic(DATA / "ground_cracked_generations.png")
    m_prim, _ = extract_mosaic(DATA / "ground_cracked_generations.png", network="primary")
    assert info["generations"]["levels"] >= 2
    thin = ((75, 178), (69, 164))          # either side of the thin crack, 7 px from it
    assert cell_at(m_all, *thin[0]) != cell_at(m_all, *thin[1])
    assert cell_at(m_prim, *thin[0]) == cell_at(m_prim, *thin[1]) >= 0
    for a, b in [((91, 98), (81, 86)), ((166, 180), (186, 180)), ((62, 215), (74, 229))]:   # the wide cracks
        assert cell_at(m_prim, *a) != cell_at(m_prim, *b), (a, b)
        assert cell_at(m_prim, *a) >= 0 and cell_at(m_prim, *b) >= 0
    # its widths are read from the image: the thin crack under half as wide as the wide ones
    net = info["crack_network"]
    mid = np.array([[72.0, 171.0], [173.0, 180.0]])
    far = [int(np.argmin([np.min(np.hypot(*(net.path(e) - p).T)) if (net.edge_cells[e] >= 0).all() else np.inf
                          for e in range(len(net.edges))])) for p in mid]
    assert net.width[far[0]] < 0.5 * net.width[far[1]]


def _cells_along(mosaic, a, b) -> list:
    """The cells met walking from `a` to `b` (x, y), one pixel a step, each once per visit; -1 outside every cell."""
    polys = mosaic.to_polygons()
    n = int(np.hypot(b[0] - a[0], b[1] - a[1])) + 1
    seq = []
    for t in np.linspace(0.0, 1.0, n):
        k = np.flatnonzero(shapely.contains_xy(polys, a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
        k = int(k[0]) if len(k) else -1
        if not seq or seq[-1] != k:
            seq.append(k)
    return seq


def test_a_wide_mud_crack_with_a_crumb_on_its_floor_is_one_crack():
    """A crop of mud_nobiax_ground_cracked.jpg (columns 250–650, rows 0–400, full resolution).

    By eye (the crop at 5x, window x 140–270, y 100–230): a wide black crack, 12–16 px,
    runs from (245, 125) down to a junction at (200, 172) and on to (150, 215). Along its
    upper wall, from (195, 140) to (215, 165), lies a light crumb of mud 8–10 px wide,
    brighter than the ground beside it and set off from it by a sharp edge: a piece of
    the crack's lip lying in the crack, narrower than the crack. The two segments below
    run from the ground on the upper left, over the crumb, across the crack, to the
    ground on the lower right; the grey profile along each has one dark run, where it
    crosses the crack. A person counts two cells along each segment, the crack between
    them; main traced the crumb as a cell of its own between two paths (three cells).
    """
    m, info = extract_mosaic(DATA / "ground_cracked_wide_crack.png")
    assert info["stages"]["crack_interiors"].startswith("run")
    for a, b in [((190, 140), (225, 175)), ((180, 150), (215, 185))]:
        seq = _cells_along(m, a, b)
        assert len(seq) == 2 and min(seq) >= 0, (a, b, seq)


def test_no_cell_where_wide_mud_cracks_meet():
    """The crop tests/data/ground_cracked_generations.png, whole network.

    By eye (the crop at 4x, 80 px windows): at (177, 157) three wide black cracks meet
    in one dark junction, with no ground between them, so no interior cell may have its
    centroid within 4 px of it (main traced a sliver cell there, its polygon along the
    cracks' centre lines 28 px², between cracks 4.4 px wide). At (204, 122) the corners
    of a small plate of mud bunch together: the plate (about 20 x 20 px, centred near
    (190, 119)) is bounded by thin cracks, one curved crack running from its corner
    round to it, so its chord polygon is a sliver 2.5 px thick but the plate is a cell:
    one interior cell's traced outline holds (190, 119), of the plate's area (200-800 px²).
    """
    m, info = extract_mosaic(DATA / "ground_cracked_generations.png")
    xy = m.cell_centroids[m.interior]
    assert np.hypot(*(xy - (177, 157)).T).min() > 4.0
    net = info["crack_network"]
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(np.asarray(net.edges).tolist())}
    outlines = []
    for f in np.flatnonzero(m.interior):
        ring = m.cell(f).tolist()
        pts = []
        for u, v in zip(ring, ring[1:] + ring[:1]):
            k = index[(min(u, v), max(u, v))]
            q = net.path(k)
            pts.append(q if net.edges[k][0] == u else q[::-1])
        outlines.append(shapely.Polygon(np.vstack(pts)))
    plate = [o.buffer(0).area for o in outlines if o.buffer(0).contains(shapely.Point(190, 119))]
    assert len(plate) == 1 and 200 < plate[0] < 800, plate   # the plate alone, not merged into a neighbour
