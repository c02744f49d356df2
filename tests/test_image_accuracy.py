"""End-to-end accuracy of the image pipeline on rendered synthetic photos with known answers.

Expected values are the metrics of the true mosaic (synthetic ground truth), with two
documented visibility rules for what a photo can show at crack width w:

- A photo cannot separate two junctions closer than about a crack width: its pipeline
  states that resolution (``info["r_min"]``) and the photo's mosaic is measured at it.
  The reference is the true mosaic measured at the same r_min (two Y's closer than r_min
  are one X; ``docs/metrics.md``, "Resolution"), for every family.
- A cell whose boundary runs within w/2 of the frame is separated from it by a sliver
  that lies under the crack, so it touches the frame in the photo; the interior count
  is compared with the true interior cells farther than w/2 from the frame (cells
  within a pixel of that limit may go either way), within 2 %.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from shapely.geometry import box

from crackvision.image import extract_mosaic
from crackvision.image.pipeline import PRESETS
from crackvision.metrics import compute_metrics
from crackvision.mosaic import Mosaic
from crackvision.render import render_mosaic
from crackvision.synth import brick_wall, centroidal_voronoi, hexagon_lattice, poisson_voronoi, square_lattice
from sim import gilbert_tessellation

BOUNDS = {"n": 0.05, "v": 0.1, "D": 0.05, "lambda": 0.01}
SAMPLES = Path(__file__).resolve().parents[1] / "sample_images"
W, H = 480, 400


def visible_interior(truth: Mosaic, w: float) -> tuple[int, int]:
    """True interior cells farther than w/2 from the frame, give or take one pixel (low, high)."""
    polys = truth.to_polygons()
    d = shapely.distance(polys, truth.domain.boundary)
    return int((truth.interior & (d > 0.5 * w + 1)).sum()), int((truth.interior & (d > 0.5 * w - 1)).sum())


def metrics(m: Mosaic, r_min: float = 0.0) -> dict:
    return compute_metrics(m, n_boot=0, r_min=r_min).to_dict()


def at_photo_resolution(truth: Mosaic, m: Mosaic, info: dict) -> tuple[dict, dict]:
    """The metrics of the true mosaic and of the photo's, both at the photo's resolution."""
    return metrics(truth, info["r_min"]), metrics(m, info["r_min"])


def check(mosaic, *, p_exact=False, d_H_max=None, **render):
    img, truth = render_mosaic(mosaic, rng=0, **render)
    before = img.copy()
    m, info = extract_mosaic(img)
    assert np.array_equal(img, before), "the pipeline must not modify its input"
    w = render.get("crack_width", 4.0)
    assert info["r_min"] == pytest.approx(info["resolution_px"]) and 0.5 <= info["resolution_crack_widths"] <= 2
    a, b = at_photo_resolution(truth, m, info)
    for k, tol in BOUNDS.items():
        assert abs(a[k] - b[k]) <= tol, f"{k}: true {a[k]:.4f}, measured {b[k]:.4f}"
    if p_exact:
        assert b["p"] == a["p"]
    lo, hi = visible_interior(truth, w)
    assert 0.98 * lo <= b["cells"] <= 1.02 * hi, f"interior cells: {lo}-{hi} visible, {b['cells']} measured"
    if d_H_max is not None:
        assert b["d_H"] <= d_H_max
    return a, b, info


VARIANTS = {
    "w3": dict(crack_width=3),
    "w5": dict(crack_width=5),
    "w8": dict(crack_width=8),
    "blur_noise": dict(crack_width=4, blur=1.2, noise=0.04),
    "gradient_texture": dict(crack_width=4, gradient=0.5, texture=0.08),
    "spurs_gaps": dict(crack_width=4, spurs=0.3, gaps=0.15),
    "light_jpeg": dict(crack_width=4, polarity="light", jpeg=85),
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_honeycomb(variant):
    mos = hexagon_lattice(domain=(0, 0, W, H), side=26.0, rotation=7, offset=(3, 5))
    a, b, info = check(mos, p_exact=True, d_H_max=1.5, **VARIANTS[variant])
    assert (b["n"], b["v"]) == (3.0, 6.0)
    assert info["polarity"] == VARIANTS[variant].get("polarity", "dark")


@functools.lru_cache(maxsize=None)
def cvt_scene() -> Mosaic:
    return centroidal_voronoi(100, size=(W, H), rng=3, tol=1e-6)


@pytest.mark.parametrize("variant", ["w3", "w8", "blur_noise", "spurs_gaps"])
def test_centroidal_voronoi(variant):
    check(cvt_scene(), p_exact=True, **VARIANTS[variant])


@pytest.mark.parametrize("variant", ["w3", "w8", "gradient_texture", "spurs_gaps"])
def test_squares(variant):
    # four nearly cocircular centroids at each X: p is 0 within its tolerance eps_p
    a, b, _ = check(square_lattice(domain=(0, 0, W, H), side=40.0, rotation=12, offset=(3, 5)), p_exact=True,
                    **VARIANTS[variant])
    assert a["p"] == 0.0


def test_square_grid_photo_is_voronoi():
    # cells 80 px, cracks 5 px, rotated 12 degrees: p and d_H of the exact grid are 0
    img, truth = render_mosaic(square_lattice(domain=(0, 0, 800, 640), side=80.0, rotation=12, offset=(3, 5)),
                               crack_width=5, rng=0)
    m, info = extract_mosaic(img)
    b = metrics(m, info["r_min"])
    assert b["p"] == 0.0
    assert b["d_H"] <= 0.05 * 80 and b["d_M"] <= 0.01 * 80


@pytest.mark.parametrize("variant", ["w3", "w5", "blur_noise", "light_jpeg"])
def test_bricks(variant):
    a, b, _ = check(brick_wall(domain=(0, 0, W, H), width=64, height=32, offset=(7, 9)), **VARIANTS[variant])
    assert b["n"] == 2.0


@pytest.mark.parametrize("variant", ["w3", "gradient_texture", "spurs_gaps", "light_jpeg"])
def test_poisson_voronoi(variant):
    check(poisson_voronoi(100, size=(W, H), rng=3), **VARIANTS[variant])


@pytest.mark.parametrize("variant", ["w5", "w8"])
def test_poisson_voronoi_wide_cracks(variant):
    # Poisson-Voronoi cells come in every size: with 100 cells in 480 x 400 px a crack 8 px
    # wide leaves the mean cell 5.5 w across and many small ones under the resolution limit
    # (benchmarks/bench_gilbert_accuracy.py counts them over ten seeds); at three times the
    # size (cells 16 w across at w = 8) the bounds hold for every seed there
    check(poisson_voronoi(100, size=(3 * W, 3 * H), rng=3), **VARIANTS[variant])


# Gilbert mosaics (young mud cracks, T-junctions) have wedges and slivers of every width:
# two cracks that meet at a few degrees, or run closer than the crack width, enclose ground
# no photo at that crack width resolves. Cells whose inscribed circle is narrower than about
# 2.5 w are lost (docs/image.md, "Resolution limit"); with cells about 56 crack widths across
# or more that is under 2 % of them and every bound of the issue holds, for cracks 3, 5 and 8 px
# wide, clean or blurred (0.3 w) with noise, and in the tests' other renderings (gradient +
# texture, spurs + gaps, light cracks + JPEG). At 31 w (1200 px, w = 3) it is 2-3.5 %: the
# test after this one checks that only such cells are lost.
# name: (image side in px, rendering); cells 60-64 (w = 3 and 4), 54-58 (w = 5) and 68-72
# (w = 8) crack widths across
GILBERT_RENDERINGS = {
    "w3": (2400.0, dict(crack_width=3)),
    "w3_blur_noise": (2400.0, dict(crack_width=3, blur=0.9, noise=0.04)),
    "w5": (3600.0, dict(crack_width=5)),
    "w5_blur_noise": (3600.0, dict(crack_width=5, blur=1.5, noise=0.04)),
    "w8": (7200.0, dict(crack_width=8)),
    "w8_blur_noise": (7200.0, dict(crack_width=8, blur=2.4, noise=0.04)),
    "gradient_texture": (3200.0, VARIANTS["gradient_texture"]),
    "spurs_gaps": (3200.0, VARIANTS["spurs_gaps"]),
    "light_jpeg": (3200.0, VARIANTS["light_jpeg"]),
}


@functools.lru_cache(maxsize=None)
def gilbert_scene(seed: int, side: float) -> Mosaic:
    return gilbert_tessellation(150, size=1.0, rng=seed).transformed(np.eye(2) * side)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("rendering", list(GILBERT_RENDERINGS))
def test_gilbert(rendering, seed):
    """T-junctions stay T's: a wedge's tip is where its two sides meet, not where its ground ends."""
    side, render = GILBERT_RENDERINGS[rendering]
    img, truth = render_mosaic(gilbert_scene(seed, side), rng=0, **render)
    m, info = extract_mosaic(img)
    a, b = at_photo_resolution(truth, m, info)
    assert np.sqrt(truth.cell_areas[truth.interior].mean()) >= 54 * render["crack_width"]
    for k, tol in BOUNDS.items():
        assert abs(a[k] - b[k]) <= tol, f"{k}: true {a[k]:.4f}, measured {b[k]:.4f}"
    assert 0.98 * a["cells"] <= b["cells"] <= 1.02 * a["cells"]


def _matches(ref: Mosaic, m: Mosaic) -> np.ndarray:
    """For each cell of `ref`, the best intersection over union with a cell of `m`."""
    pa, pb = ref.to_polygons(), m.to_polygons()
    tree = shapely.STRtree(pb)
    best = np.zeros(len(pa))
    i, j = tree.query(pa, predicate="intersects")
    iou = shapely.area(shapely.intersection(pa[i], pb[j])) / shapely.area(shapely.union(pa[i], pb[j]))
    np.maximum.at(best, i, iou)
    return best


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("variant", ["w3", "blur_noise"])
def test_gilbert_loses_only_cells_under_the_resolution_limit(variant, seed):
    # At 31 crack widths per cell (1200 px, w = 3; 21-24 w for blur_noise, whose 4 px cracks
    # measure 4.6-4.8 px) 2-3.5 % of a Gilbert mosaic's cells are slivers
    # and corners too narrow to resolve: every true interior cell whose inscribed circle is
    # 3 w across or more is found, the measured cells are all true ones, and the interior
    # count is short by at most the number of narrower cells. (The lost cells' junctions,
    # mostly T's, go with them, so n and v are biased up: benchmarks/bench_gilbert_accuracy.py.)
    img, truth = render_mosaic(gilbert_scene(seed, 1200.0), rng=0, **VARIANTS[variant])
    m, info = extract_mosaic(img)
    w = info["crack_width_px"]
    ref = compute_metrics(truth, n_boot=0, r_min=info["r_min"]).resolution.mosaic
    polys = ref.to_polygons()
    wide = 2 * shapely.length(shapely.maximum_inscribed_circle(polys, 0.05)) >= 3.0 * w
    found = _matches(ref, m) >= 0.5
    lost = ref.interior & wide & ~found
    assert not lost.any(), f"cells wider than 3 w lost at {[polys[k].centroid.coords[0] for k in np.flatnonzero(lost)]}"
    assert (_matches(m, ref)[m.interior] >= 0.5).all(), "a measured cell matches no true cell"
    a, b = metrics(ref), metrics(m, info["r_min"])
    assert a["cells"] - int((ref.interior & ~wide).sum()) <= b["cells"] <= a["cells"]


@pytest.mark.parametrize("source", ["gilbert-1", "gilbert-3", "mud_nobiax_ground_cracked.jpg"])
def test_refined_cells_are_simple_polygons(source):
    # refinement moves nodes one by one; two at the tip of a thin wedge could pass each other
    # and make a bow tie (2 and 4 cells of these Gilbert scenes, 12 of the photo's did)
    if source.startswith("gilbert"):
        img, _ = render_mosaic(gilbert_scene(int(source[-1]), 1200.0), rng=0, **VARIANTS["w3"])
    else:
        img = SAMPLES / source
    m, info = extract_mosaic(img)
    polys = m.to_polygons()
    assert shapely.is_valid(polys).all()
    assert "pulled back" in info["stages"]["refine"]


def rotated_clipped(m: Mosaic, deg: float, frame) -> Mosaic:
    """`m` rotated by `deg` degrees about its domain's centroid, clipped to `frame`."""
    c = np.asarray(m.domain.centroid.coords[0])
    t = np.deg2rad(deg)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    r = m.transformed(R, c - R @ c)
    polys = shapely.intersection(r.to_polygons(), frame)
    cells = [p for p in shapely.get_parts(polys) if p.geom_type == "Polygon" and p.area > 1e-6]
    return Mosaic.from_polygons(cells, domain=frame)


def test_invariance_half_scale_and_rotation():
    """The same scene at 1x, 0.5x and rotated by 30 degrees gives the same n, v, D, lambda."""
    import cv2

    big = centroidal_voronoi(160, size=(900, 900), rng=7, tol=1e-6)
    frame = box(130, 130, 770, 690)
    mos = Mosaic.from_polygons([p for p in shapely.get_parts(shapely.intersection(big.to_polygons(), frame))
                                if p.geom_type == "Polygon"], domain=frame)
    img, _ = render_mosaic(mos, crack_width=6, blur=0.8, rng=1)
    half = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
    rot, _ = render_mosaic(rotated_clipped(big, 30.0, frame), crack_width=6, blur=0.8, rng=1)
    res = [metrics(extract_mosaic(x)[0]) for x in (img, half, rot)]
    for k, tol in BOUNDS.items():
        vals = [r[k] for r in res]
        assert max(vals) - min(vals) <= tol, f"{k}: 1x, 0.5x, 30 deg = {vals}"


@pytest.mark.parametrize("preset", ["fast", "accurate"])
def test_other_presets_on_a_honeycomb(preset):
    mos = hexagon_lattice(domain=(0, 0, W, H), side=26.0, rotation=7, offset=(3, 5))
    img, truth = render_mosaic(mos, crack_width=4, rng=0)
    m, info = extract_mosaic(img, preset=preset)
    b = metrics(m)
    assert (b["n"], b["v"], b["p"]) == (3.0, 6.0, 0.0)
    assert abs(b["lambda"] - metrics(truth)["lambda"]) <= BOUNDS["lambda"]
    assert info["preset"] == preset
    assert info["stages"]["refine"].startswith("skipped" if preset == "fast" else "run")


def test_thin_cracks_on_a_large_photo_are_measured_at_full_resolution():
    """Cracks 3 px wide are 1.1 px at the pilot's scale, where blur widens them: the width
    comes from a full-resolution crop, and the working scale keeps them as wide as the preset asks."""
    mos = hexagon_lattice(domain=(0, 0, 3000, 2400), side=110.0, rotation=7, offset=(3, 5))
    img, truth = render_mosaic(mos, crack_width=3, rng=0, supersample=1)
    m, info = extract_mosaic(img)
    assert info["crack_width_px"] == pytest.approx(3.0, rel=0.1)
    assert info["working_scale"] * 3.0 >= 0.9 * PRESETS["balanced"]["min_crack"]
    assert "full-resolution crop" in info["stages"]["working_scale"]
    a, b = at_photo_resolution(truth, m, info)
    assert (b["n"], b["v"], b["p"]) == (3.0, 6.0, 0.0)
    assert abs(a["lambda"] - b["lambda"]) <= BOUNDS["lambda"]
    # with a region of interest (30 % of the frame) the crop lies in it and is compared inside it
    side = np.sqrt(0.3)
    roi = box(3000 * (1 - side) / 2, 2400 * (1 - side) / 2, 3000 * (1 + side) / 2, 2400 * (1 + side) / 2)
    _, info_roi = extract_mosaic(img, roi=roi)
    assert info_roi["crack_width_px"] == pytest.approx(3.0, rel=0.1)
    # a centre with no crack (inside one large cell, noisy or clean) says nothing: the crop is
    # taken where the pilot shows cracks as densely as on the whole, near the centre (the
    # pilot alone reads these cracks 2-3 times too wide, and the working scale would then
    # make them sub-pixel); the top-left quarter is blank too, so a crop there would fail
    ground = float(np.median(img))
    for sd in (8.0, 0.0):
        blank = img.copy()
        noise = np.random.default_rng(0).normal(ground, sd, (1000, 1000))
        blank[700:1700, 1000:2000] = np.clip(noise, 0, 255).astype(np.uint8)
        blank[:1200, :1500] = np.uint8(ground)
        _, info2 = extract_mosaic(blank)
        assert "full-resolution crop" in info2["stages"]["working_scale"]
        assert info2["crack_width_px"] == pytest.approx(3.0, rel=0.1)
    # the same with a region of interest whose centre is blank: the crop stays in it
    blank = img.copy()
    blank[:, :1500] = np.uint8(ground)
    blank[700:1700, 1750:2750] = np.uint8(ground)
    _, info3 = extract_mosaic(blank, roi=box(1500, 0, 3000, 2400))
    assert "full-resolution crop" in info3["stages"]["working_scale"]
    assert info3["crack_width_px"] == pytest.approx(3.0, rel=0.1)


def test_thin_cracks_are_measured_beside_a_large_central_cell():
    # a 52 MP Gilbert scene whose central 1000 x 1000 px lie inside one cell: before the
    # crop moved, the pilot alone read its 3 px cracks as 13 px and balanced worked where
    # they were 0.3 px wide, losing two cells
    img, truth = render_mosaic(gilbert_scene(3, 7200.0), crack_width=3, rng=0)
    m, info = extract_mosaic(img)
    assert "full-resolution crop" in info["stages"]["working_scale"]
    assert info["crack_width_px"] == pytest.approx(3.0, rel=0.15)
    assert info["working_scale"] * info["crack_width_px"] >= 0.9 * PRESETS["balanced"]["min_crack"]
    a, b = at_photo_resolution(truth, m, info)
    assert b["cells"] == a["cells"]


def test_fast_reports_the_crack_width_in_photo_pixels_when_it_decodes_at_half_size(tmp_path):
    """Fast decodes JPEGs above 8 MP at half size; the crack width it reports is still in photo pixels."""
    import cv2

    mos = hexagon_lattice(domain=(0, 0, 3600, 2600), side=110.0, rotation=7, offset=(3, 5))
    img, _ = render_mosaic(mos, crack_width=4, rng=0, supersample=1)
    path = tmp_path / "big.jpg"
    cv2.imwrite(str(path), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
    m, info = extract_mosaic(path, preset="fast")
    assert info["image_size"] == [3600, 2600]
    # at half size the 2 px cracks measure wider (up to 1.5x); in half-size pixels they would be 2
    assert 0.75 * 4 <= info["crack_width_px"] <= 1.5 * 4


def test_large_photo_uses_a_working_scale_from_the_cell_size():
    """Above 1.5 MP the pilot pass sets the working scale; coordinates stay in photo pixels."""
    mos = hexagon_lattice(domain=(0, 0, 1800, 1200), side=70.0, rotation=7, offset=(3, 5))
    img, truth = render_mosaic(mos, crack_width=8, blur=1.0, rng=0, supersample=1)
    m, info = extract_mosaic(img, preset="balanced")
    assert info["working_scale"] < 1.0 and info["image_size"] == [1800, 1200]
    a, b = at_photo_resolution(truth, m, info)
    assert (b["n"], b["v"], b["p"]) == (3.0, 6.0, 0.0)
    for k in ("D", "lambda"):
        assert abs(a[k] - b[k]) <= BOUNDS[k]
    assert b["d_H"] <= 1.5 / info["working_scale"]
    assert m.domain.bounds == pytest.approx((0.0, 0.0, 1800.0, 1200.0), abs=1e-9)


def test_auto_polarity_skips_the_light_trial_only_when_dark_cells_cover_most_of_the_photo():
    # Dark cracks whose cells cover more than half the photo (no top-hat): light cracks
    # could close cells only in the other half, so the light trial is not run. With the
    # same cells drawn as light walls the dark reading covers little, both are tried,
    # and light wins.
    mos = hexagon_lattice(domain=(0, 0, W, H), side=26.0, rotation=7, offset=(3, 5))
    dark, _ = render_mosaic(mos, crack_width=4, rng=0)
    light, _ = render_mosaic(mos, crack_width=4, polarity="light", rng=0)
    _, a = extract_mosaic(dark)
    _, b = extract_mosaic(light)
    assert a["polarity"] == "dark" and "more than light cracks could" in a["stages"]["polarity"]
    assert b["polarity"] == "light" and "more than light cracks could" not in b["stages"]["polarity"]
    # the trial it skipped would have lost: read as light cracks, the dark photo's closed
    # cells cover less than its dark cells do
    from crackvision.image.mask import crack_mask
    from crackvision.image.skeleton import count_closed_cells, partition_cells

    from crackvision.errors import InputFileError

    cover = {}
    for pol in ("dark", "light"):
        try:
            cm = crack_mask(dark.astype(np.float32), cracks=pol)
            cover[pol] = count_closed_cells(partition_cells(cm.mask, crack_width=cm.crack_width, bridge=False))[1]
        except InputFileError:   # no light lines at all
            cover[pol] = 0.0
    assert cover["light"] < cover["dark"]


def test_near_limit_fraction_flags_cells_close_to_the_resolution_limit():
    # Bricks 12 px high with 4 px cracks are 3 crack widths across: resolved (ground 2 w
    # high), but every one is under 3.5 w, so the photo is flagged as near the limit;
    # 32 px bricks are 8 w across and none is.
    from crackvision.image.pipeline import near_limit_fraction

    for height, expected in ((12, 1.0), (32, 0.0)):
        mos = brick_wall(domain=(0, 0, W, H), width=64, height=height, offset=(7, 9))
        img, truth = render_mosaic(mos, crack_width=4, rng=0)
        m, info = extract_mosaic(img)
        assert near_limit_fraction(truth, 4.0) == expected
        assert info["near_limit_fraction"] == expected
        assert abs(metrics(m)["cells"] - metrics(truth)["cells"]) <= 0.02 * metrics(truth)["cells"] + 1


def test_gaps_are_closed_at_the_working_scale_of_a_large_photo():
    # 1.6 MP: balanced works at half size, where the 4 px cracks are 2 px wide and a gap
    # of 0.8 w is shorter than 2 w: it used to stay open (21 of 137 hexagons merged)
    mos = hexagon_lattice(domain=(0, 0, 1300, 1200), side=60.0, offset=(3, 5))
    img, truth = render_mosaic(mos, crack_width=4, gaps=0.3, rng=0)
    m, info = extract_mosaic(img)
    assert info["working_scale"] < 0.6
    a, b = at_photo_resolution(truth, m, info)
    assert b["cells"] == a["cells"]
    for k, tol in BOUNDS.items():
        assert abs(a[k] - b[k]) <= tol, f"{k}: true {a[k]:.4f}, measured {b[k]:.4f}"


@pytest.mark.parametrize("preset", ["fast", "balanced"])
def test_cells_reach_the_frame_after_close_junctions_merge(preset):
    # A junction within w of the frame merged with the border node there used to take the
    # mean of the two and leave the frame, opening a gap between the border cells and the
    # frame (0.06 % of the sample honeycomb's area); border nodes now merge only with each other.
    # Nor may an image corner merge with the border node beside it (a triangle along the
    # frame was left uncovered).
    m, _ = extract_mosaic(SAMPLES / "synthetic_honeycomb.jpg", preset=preset)
    gap = shapely.difference(m.domain, shapely.union_all(m.to_polygons())).area
    assert gap <= 1e-9 * m.domain.area


@pytest.mark.parametrize("photo", sorted(p.name for p in SAMPLES.glob("*.jpg")) + ["craquelure_nga_crop.png"])
def test_sample_photo_cells_tile_the_frame(photo):
    # The cells cover the frame, no cell crosses itself, and chord polygons of curved
    # cracks overlap only a little where a crack bulges far into the neighbour (a
    # lens-shaped cell whose chords cross): under 0.1 % of the frame on the sample photos.
    m, _ = extract_mosaic(SAMPLES / photo)
    polys = m.to_polygons()
    assert shapely.is_valid(polys).all()
    union = shapely.union_all(polys)
    assert shapely.difference(m.domain, union).area <= 1e-9 * m.domain.area
    assert shapely.area(polys).sum() - union.area <= 1e-3 * m.domain.area


def test_a_crack_reaching_the_frame_near_a_junction_stays_a_separate_node():
    # Bricks whose top row is cut 9 px from the frame: at the working scale of a 3 MP photo
    # the vertical cracks of that sliver row are shorter than w, and their border nodes
    # used to merge with the T-junctions below, pulling them onto the frame (the bricks
    # then read 5 corners) or off it (a gap along the frame).
    frame = box(0, 0, 1920, 1600)
    big = brick_wall(domain=(-340, -500, 2260, 2100), width=192, height=96, offset=(7, 9))
    img, truth = render_mosaic(rotated_clipped(big, 0.0, frame), crack_width=6, blur=0.8, rng=1)
    m, info = extract_mosaic(img)
    assert info["working_scale"] < 0.5
    assert metrics(m)["v"] == 4.0 and metrics(m)["n"] == 2.0
    on_frame = shapely.dwithin(shapely.points(m.nodes), frame.boundary, 1e-9)
    assert not on_frame[m.cell_nodes[np.repeat(m.interior, np.diff(m.cell_offsets))]].any()


@pytest.mark.parametrize("source", ["synthetic_honeycomb.jpg", 22, 29, 38])
def test_a_junction_a_pixel_from_the_frame_is_not_a_frame_node(source):
    # A junction whose pixel blob touches the frame, with a crack running on to the frame,
    # used to become one node on the frame: the interior cell beyond it then touched the
    # frame at that vertex (two cells of the sample honeycomb; Poisson-Voronoi with 8 px
    # cracks, pattern seeds 22, 29 and 38). It stays an inner node, with a short edge to the
    # border node where the crack meets the frame.
    if isinstance(source, str):
        m, _ = extract_mosaic(SAMPLES / source)
    else:
        img, _ = render_mosaic(poisson_voronoi(100, size=(W, H), rng=source), rng=0, **VARIANTS["w8"])
        m, _ = extract_mosaic(img)
    rings = np.repeat(m.interior, np.diff(m.cell_offsets))
    assert not m.node_on_boundary[m.cell_nodes[rings]].any()
    assert m.interior.sum() > 0


def test_a_t_between_two_close_ts_on_a_straight_crack_stays_a_t():
    # Three T's 7 and 6 px apart on one straight crack, their stems slanting in from both
    # sides, the whole scene turned by 13 degrees, cracks 3 px: the middle T's edges along
    # the crack are too short for their own line fits, which used to turn the straight
    # angles of it and its neighbour into corners (164 and 157 degrees: read as Y's).
    from shapely.geometry import Polygon

    from crackvision.metrics import node_corner_degree

    xs = (190, 197, 203)
    a, b, c = xs
    polys = [box(-200, -200, 600, 40), box(-200, 260, 600, 500), box(-200, 40, 40, 260), box(360, 40, 600, 260),
             Polygon([(40, 40), (a + 60, 40), (a, 150), (40, 150)]),
             Polygon([(a + 60, 40), (c + 60, 40), (c, 150), (a, 150)]),
             Polygon([(c + 60, 40), (360, 40), (360, 150), (c, 150)]),
             Polygon([(40, 150), (b, 150), (b - 60, 260), (40, 260)]),
             Polygon([(b, 150), (360, 150), (360, 260), (b - 60, 260)])]
    big = Mosaic.from_polygons(polys, domain=box(-200, -200, 600, 500))   # centred on (200, 150)
    img, _ = render_mosaic(rotated_clipped(big, 13.0, box(0, 0, 400, 300)), crack_width=3, rng=0)
    m, _ = extract_mosaic(img)
    nk = node_corner_degree(m)
    t = np.deg2rad(13.0)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    for x in xs:
        p = R @ (np.array([x, 150.0]) - (200, 150)) + (200, 150)
        k = int(np.argmin(np.hypot(*(m.nodes - p).T)))
        assert np.hypot(*(m.nodes[k] - p)) < 1.0
        assert nk[k] == 2, f"the T at x = {x} reads {nk[k]} corners"


@pytest.mark.parametrize("width, blur", [(3, 2.0), (7, 0.5)])
def test_dense_cracks_are_read_as_cracks_not_texture(width, blur):
    """Cracks on cells about 36 px across: 3 px wide out of focus (blur σ = 2 px), and 7 px wide.

    The cracks (the blurred ones measure 5-6 px) and their flanks cover a third of the
    scene, so the scene's median line evidence lies on crack flanks and levels read on
    the whole scene rise above the cracks' own evidence. Read on the ground alone
    (farther than w from the thresholded cracks), the levels find the thresholded cracks
    on line evidence: they are cracks, not texture, and every drawn crack is one with
    clear evidence (the evidence score is high). Every true interior cell is read but
    those the photo does not resolve, and the confidence's weakest score is the
    resolution: the cracks are a sixth to a fifth of the cells' size.
    """
    truth_in = poisson_voronoi(150, size=(480.0, 400.0), rng=3)
    img, truth = render_mosaic(truth_in, crack_width=width, blur=blur, noise=0.02, rng=0)
    m, info = extract_mosaic(img)
    assert "texture" not in info["stages"]["ridge"]
    scores = info["confidence"]["scores"]
    assert scores["evidence"] >= 0.9 and scores["coverage"] == 1.0
    assert info["confidence"]["confidence"] == scores["resolution"]
    lo, hi = visible_interior(truth, info["crack_width_px"])
    # cells whose inscribed circle is narrower than about 2.5 crack widths are not resolved
    # (docs/image.md, "Resolution limit")
    inscribed = 2 * np.array([shapely.maximum_inscribed_circle(p).length for p in truth.to_polygons()])
    narrow = int((truth.interior & (inscribed < 2.5 * info["crack_width_px"])).sum())
    assert lo - narrow - 0.05 * lo <= int(m.interior.sum()) <= hi


def _comb_scene():
    from test_packing import SQ3, comb

    spacing = 18.0
    nx = int(400 / spacing)
    img, _ = comb(nx, nx, spacing=spacing, wall=2.2, seed=1)
    R = spacing / SQ3
    ang = np.deg2rad(30.0 + 60.0 * np.arange(6))
    centres = [((i + 0.5 * (j % 2)) * spacing, j * spacing * SQ3 / 2) for j in range(nx + 1) for i in range(-1, nx + 2)]
    nodes = np.array([(x + R * np.cos(a), y + R * np.sin(a)) for x, y in centres for a in ang])
    m, info = extract_mosaic(img, scene="packing")
    return m, info, nodes, 1.0, np.pi * SQ3 / 6


def _rendered_scene(mosaic, crack_width):
    img, truth = render_mosaic(mosaic, crack_width=crack_width)
    m, info = extract_mosaic(img)
    t = compute_metrics(truth, r_min=info["r_min"], n_boot=0)
    return m, info, np.asarray(truth.nodes), t.D, t.lambda_


@pytest.mark.parametrize("scene", [
    lambda: _rendered_scene(hexagon_lattice(domain=(0, 0, 400, 360), side=16.0), 3),
    lambda: _rendered_scene(poisson_voronoi(150, size=500.0, rng=2), 4),
    _comb_scene], ids=["honeycomb", "poisson-voronoi", "comb"])
def test_node_localisation_is_told_and_bounds_d(scene):
    """The refined nodes' stated localisation error against their true error, and D's range against the true D.

    The stated error (from how far each node's fitted lines miss it) is within a factor 2.5 of the RMS
    distance per axis of the interior nodes from the true ones (their mean offset removed). The true D (of
    the drawn mosaic at the photo's r_min) lies within [D − 2 se, D_upper + 2 se + 0.01] (the 0.01: the
    bound is exceeded by 1-3 % of the cells, test_metrics); on the honeycomb and the comb (true D = 1) the
    bootstrap interval of D alone misses it. The true λ lies between λ and twice the stated shift of λ
    above it (lambda_upper − λ, the second-order effect of the stated node error), within 2 se: the
    bootstrap interval alone misses it on the honeycomb (λ 5e-6 low, se 2e-7).
    """
    from scipy.spatial import cKDTree

    m, info, truth_nodes, true_D, true_lambda = scene()
    nodes = np.asarray(m.nodes)[m.interior_nodes]
    _, k = cKDTree(truth_nodes).query(nodes)
    err = nodes - truth_nodes[k]
    rms = float(np.sqrt(((err - err.mean(axis=0)) ** 2).mean()))
    assert 0.4 * rms <= info["node_sigma_px"] <= 2.5 * rms
    r = compute_metrics(m, r_min=info["r_min"], n_boot=300, node_sigma=info["node_sigma"])
    se = r.se["D"]
    assert r.D - 2 * se <= true_D <= r.D_upper + 2 * se + 0.01
    if true_D == pytest.approx(1.0):
        assert r.D + 2 * se < true_D
    # λ: the true value lies between λ and twice the stated shift above it (within 2 se)
    se = r.se["lambda"]
    assert r.lambda_ - 2 * se <= true_lambda <= 2 * r.lambda_upper - r.lambda_ + 2 * se
