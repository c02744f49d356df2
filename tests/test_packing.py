"""Cell packings (crackvision.image.packing): walled cells segmented by a watershed.

- A rendered hexagonal comb of walled cells (random dark/light fills, thin light
  walls, noise) with a known number of whole cells: the segmentation finds each
  of them, hexagons all.
- Crack networks (rendered, and the sample photos of cracks) are no packing.
- A crop of a real honeybee brood frame (``tests/data/brood_crop.png``, grey,
  400 x 400 px: rows 260-660, columns 747-1147 of ``honeycomb_brood_frame.jpg``,
  from FJ-Rodriguez-Lozano/HoneySeg, image samples/_DSC0309-small.JPG, MIT): the
  number of cells whose centre lies in the window x in [50, 350), y in [44, 355)
  was counted by eye (zoomed views, row by row): 14 horizontal rows of cells
  about 22 px apart, alternately 11 and 12 cells whose centres fall inside
  (cells about 26 px apart along a row), 7 x 11 + 7 x 12 = 161. The window's
  edges run midway between cell centres, so no cell is on the fence.
- Cells off the lattice (``lattice_cells``): a hexagonal lattice of Voronoi cells
  with a patch of random generators (the patch's cells are no lattice), and the
  same lattice jittered as a whole (an amorphous packing: every cell stays). On the
  whole brood frame, the band of capped honey along its top (rows 20-100,
  columns 560-1400: by eye no cell walls can be seen under the flat caps there,
  but for three open cells near x 1130-1200; farther right the caps are domes whose
  outlines show) and the comb below it (rows 200-700, columns 200-1500: every
  cell's walls visible).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy import ndimage as ndi

from crackvision.errors import ParameterError
from crackvision.image.graph import mosaic_from_labels
from crackvision.image.load import load_image
from crackvision.image.packing import PackingPartition, lattice_cells, packing_evidence, packing_partition
from crackvision.measure import measure
from crackvision.render import render_mosaic
from crackvision.synth import poisson_voronoi, voronoi_mosaic

DATA = Path(__file__).resolve().parent / "data"
SAMPLES = Path(__file__).resolve().parents[1] / "sample_images"
SQ3 = np.sqrt(3.0)

# The brood crop's counting window (crop pixels, x = column, y = row) and the count by eye.
BROOD_WINDOW = (50, 350, 44, 355)
BROOD_EYE_COUNT = 161


def comb(nx: int = 14, ny: int = 14, *, spacing: float = 22.0, wall: float = 2.0, noise: float = 0.04,
         seed: int = 0) -> tuple[np.ndarray, int]:
    """A comb of pointy-top hexagonal cells, `spacing` px apart, and its number of whole cells.

    Rows of cells run along x, ``spacing * sqrt(3) / 2`` apart; the frame passes
    through the centres of the first and last rows and of the first and last cells
    of the even rows (those cells are cut in half), and along the outer walls of
    the odd rows (their first and last cells touch it). Fills are dark, mid or
    light grey at random, walls light (0.85) and `wall` px thick; blur 0.7 px and
    Gaussian noise. Returns the uint8 image and the number of cells that do not
    touch the frame.
    """
    rng = np.random.default_rng(seed)
    W = int(round(nx * spacing))
    H = int(round(ny * spacing * SQ3 / 2))
    ss = 4   # drawn at 4x and averaged down
    img = np.full((H * ss, W * ss), 0.85, np.float32)
    ang = np.deg2rad(30.0 + 60.0 * np.arange(6))
    R = spacing / SQ3                    # circumradius of the cell (wall centre line)
    inset = R - wall / SQ3               # the fill stops wall/2 short of the centre line
    whole = 0
    for j in range(ny + 1):
        for i in range(-1, nx + 2):
            x, y = (i + 0.5 * (j % 2)) * spacing, j * spacing * SQ3 / 2
            vx, vy = x + R * np.cos(ang), y + R * np.sin(ang)
            if vx.max() < 0 or vx.min() > W or vy.max() < 0 or vy.min() > H:
                continue
            margin = min(vx.min(), vy.min(), W - vx.max(), H - vy.max())
            assert margin < -1 or abs(margin) < 1e-6 or margin > 2, "a cell lies on the fence"
            whole += margin > 2
            fill = rng.choice([0.15, 0.4, 0.65, 0.7], p=[0.35, 0.15, 0.3, 0.2])
            pts = np.column_stack([x + inset * np.cos(ang), y + inset * np.sin(ang)]) * ss
            cv2.fillPoly(img, [np.round(pts * 16).astype(np.int32)], float(fill), lineType=cv2.LINE_AA, shift=4)
    img = cv2.resize(img, (W, H), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 0.7) + rng.normal(0.0, noise, img.shape).astype(np.float32)
    return np.clip(np.rint(img * 255), 0, 255).astype(np.uint8), whole


def interior_labels(labels: np.ndarray) -> np.ndarray:
    """Labels of the cells that touch neither the frame nor label 0."""
    lp = np.pad(labels, 1)
    near0 = (lp[1:-1, :-2] == 0) | (lp[1:-1, 2:] == 0) | (lp[:-2, 1:-1] == 0) | (lp[2:, 1:-1] == 0)
    return np.setdiff1d(np.unique(labels), np.unique(labels[near0]))


@pytest.fixture(scope="module")
def comb_case():
    img, whole = comb()
    return img, whole, packing_partition(img)


def test_comb_evidence():
    img, _ = comb()
    ev = packing_evidence(img)
    assert ev.is_packing, ev.reason
    assert ev.spacing == pytest.approx(22.0, rel=0.03)


def test_comb_count_and_sides(comb_case):
    img, whole, part = comb_case
    assert isinstance(part, PackingPartition)
    assert part.labels.shape == img.shape and (part.labels > 0).all()   # the cells tile the image
    assert part.labels.max() == part.n_cells == len(part.ground_areas)
    assert len(interior_labels(part.labels)) == whole == 162
    # the cell size is that of the whole hexagons: sqrt(sqrt(3)/2) * spacing
    assert part.cell_size == pytest.approx(np.sqrt(SQ3 / 2) * 22.0, rel=0.05)
    mosaic, _ = mosaic_from_labels(part.labels, crack_width=part.wall_width, refine=True)
    assert int(mosaic.interior.sum()) == whole
    assert abs(mosaic.cell_sizes[mosaic.interior].mean() - 6.0) <= 0.1
    assert "cell spacing" in part.stages["packing"]


def test_comb_one_cell_per_true_cell(comb_case):
    """Every whole cell's centre lies in its own segmented cell, and near its centroid."""
    _, _, part = comb_case
    inner = interior_labels(part.labels)
    cy, cx = np.array(ndi.center_of_mass(np.ones_like(part.labels), part.labels, inner)).T + 0.5
    # nearest lattice site of each centroid: row j, then column in that row
    j = np.rint(cy / (22.0 * SQ3 / 2))
    i = np.rint(cx / 22.0 - 0.5 * (j % 2))
    site_x, site_y = (i + 0.5 * (j % 2)) * 22.0, j * 22.0 * SQ3 / 2
    assert np.hypot(cx - site_x, cy - site_y).max() < 0.1 * 22.0
    assert len(set(zip(i.tolist(), j.tolist()))) == len(inner)


def test_cell_size_given_and_roi():
    img, _ = comb(8, 8, seed=1)
    roi = np.zeros(img.shape, bool)
    roi[20:-20, 30:-30] = True
    part = packing_partition(img, roi=roi, cell_size=np.sqrt(SQ3 / 2) * 22.0)
    assert part.spacing == pytest.approx(22.0)
    assert "given" in part.stages["cell_spacing"]
    assert (part.labels[~roi] == 0).all() and (part.labels[roi] > 0).all()
    with pytest.raises(ParameterError):
        packing_partition(img, cell_size="big")
    with pytest.raises(ParameterError):
        packing_partition(img, cell_size=-3)
    with pytest.raises(ParameterError):
        packing_partition(np.zeros((20, 20, 3)))
    with pytest.raises(ParameterError):   # a uniform image has no spacing
        packing_partition(np.full((64, 64), 0.5))


def test_large_cells_reduced_copy():
    """Cells farther apart than 32 px are segmented on a reduced copy; the ROI is still tiled."""
    big, whole = comb(9, 9, spacing=44.0, wall=3.0, seed=2)
    ev = packing_evidence(big)
    assert ev.is_packing and ev.spacing == pytest.approx(44.0, rel=0.03)
    part = packing_partition(big)
    assert part.stages["working_scale"].startswith("run")
    assert len(interior_labels(part.labels)) == whole
    roi = np.zeros(big.shape, bool)
    roi[:, : big.shape[1] // 2 + 7] = True
    part = packing_partition(big, roi=roi, cell_size=np.sqrt(SQ3 / 2) * 44.0)
    assert (part.labels[~roi] == 0).all() and (part.labels[roi] > 0).all()


def test_crack_network_is_no_packing():
    cracks = poisson_voronoi(120, size=(1.4, 1.0), rng=3)
    img, _ = render_mosaic(cracks, px_per_unit=300, crack_width=3, blur=0.7, noise=0.03, rng=3)
    ev = packing_evidence(img)
    assert not ev.is_packing, ev.reason
    assert ev.regularity < 3.0


@pytest.mark.parametrize("name", ["craquelure_nga_crop.png", "craquelure_ge230.jpg", "mud_nobiax_desert_cracks.jpg",
                                  "mud_polyhaven_dry03.jpg", "synthetic_mudcrack.jpg"])
def test_crack_photos_are_no_packing(name):
    im = load_image(SAMPLES / name)
    ev = packing_evidence(im.grey, roi=im.roi)
    assert not ev.is_packing, ev.reason


def test_brood_crop_count():
    grey = cv2.imread(str(DATA / "brood_crop.png"), cv2.IMREAD_GRAYSCALE)
    ev = packing_evidence(grey)
    assert ev.is_packing, ev.reason
    part = packing_partition(grey)
    n = part.n_cells
    cy, cx = np.array(ndi.center_of_mass(np.ones_like(part.labels), part.labels, np.arange(1, n + 1))).T + 0.5
    x0, x1, y0, y1 = BROOD_WINDOW
    count = int(((cx >= x0) & (cx < x1) & (cy >= y0) & (cy < y1)).sum())
    assert abs(count - BROOD_EYE_COUNT) <= 0.05 * BROOD_EYE_COUNT, count
    mosaic, _ = mosaic_from_labels(part.labels, crack_width=part.wall_width, refine=True)
    assert abs(mosaic.cell_sizes[mosaic.interior].mean() - 6.0) <= 0.1


def test_side_levels_are_the_medians_of_the_slices_below_and_above_each_radius():
    """All radii at once, as np.median of each side's slice and Python's max of the two (ties, NaN, empty sides)."""
    from crackvision.image.packing import SIDE_FAR, SIDE_NEAR, _side_level

    rng = np.random.default_rng(1)
    for trial in range(30):
        n = int(rng.integers(3, 400))
        v = np.round(rng.random(n) * 5) / 5 if trial % 2 else rng.random(n)
        if trial % 5 == 0:
            v[rng.integers(0, n, 2)] = np.nan
        k = np.arange(1, n + 5)
        want = np.full(len(k), np.inf)
        for i, kk in enumerate(k):
            lo = v[max(1, int(kk / SIDE_FAR)):int(np.ceil(kk / SIDE_NEAR))]
            hi = v[int(kk * SIDE_NEAR) + 1:int(kk * SIDE_FAR) + 2]
            if len(lo) and len(hi):
                want[i] = max(np.median(lo), np.median(hi))
        assert np.array_equal(_side_level(v, k), want, equal_nan=True)


def _hex_generators(d: float, box=(0.0, 0.0, 240.0, 200.0)) -> np.ndarray:
    """Centres of a hexagonal lattice `d` apart, strictly inside `box` (offset so that none is on its edge)."""
    i, j = np.mgrid[-2:16, -2:16].reshape(2, -1)
    pts = np.column_stack([d * i + d / 2 * (j % 2) + 3.3, d * SQ3 / 2 * j + 2.1])
    x0, y0, x1, y1 = box
    return pts[(pts[:, 0] > x0) & (pts[:, 0] < x1) & (pts[:, 1] > y0) & (pts[:, 1] < y1)]


@pytest.mark.parametrize("seed", range(4))
def test_a_patch_of_random_cells_is_off_the_lattice(seed):
    d, box = 20.0, (0.0, 0.0, 240.0, 200.0)
    pts = _hex_generators(d, box)
    patch = (pts[:, 0] > 60) & (pts[:, 0] < 140) & (pts[:, 1] > 60) & (pts[:, 1] < 130)
    rnd = np.random.default_rng(seed).uniform([60, 60], [140, 130], size=(int(patch.sum()), 2))
    m = voronoi_mosaic(np.r_[pts[~patch], rnd], domain=box)
    on, tol = lattice_cells(m, d)
    c = m.cell_centroids
    inside = (c[:, 0] > 65) & (c[:, 0] < 135) & (c[:, 1] > 65) & (c[:, 1] < 125)
    far = ((c[:, 0] < 40) | (c[:, 0] > 160) | (c[:, 1] < 40) | (c[:, 1] > 150)) & m.interior
    assert tol == pytest.approx(0.15)                 # the lattice's own distances are exact
    assert on[far].all() and far.sum() > 50           # the regular hexagons, all of them
    assert (~on[inside]).sum() >= 0.5 * inside.sum()  # most of the random cells


@pytest.mark.parametrize("jitter", [0.05, 0.15])
def test_an_amorphous_packing_is_its_own_lattice(jitter):
    """Every generator of the lattice moved at random by `jitter` spacings: a foam of nearly equal cells."""
    d, box = 20.0, (0.0, 0.0, 240.0, 200.0)
    pts = _hex_generators(d, box) + np.random.default_rng(1).normal(0.0, jitter * d, (len(_hex_generators(d, box)), 2))
    pts = pts[(pts[:, 0] > 0) & (pts[:, 0] < 240) & (pts[:, 1] > 0) & (pts[:, 1] < 200)]
    m = voronoi_mosaic(pts, domain=box)
    on, tol = lattice_cells(m, d)
    assert on[m.interior].all()
    assert tol >= 0.15


def test_the_capped_honey_band_of_the_brood_frame_is_not_measured():
    r = measure(SAMPLES / "honeycomb_brood_frame.jpg", n_boot=0)
    m = r.mosaic
    x, y = m.cell_centroids.T
    honey = (y > 20) & (y < 100) & (x > 560) & (x < 1400)
    comb = (y > 200) & (y < 700) & (x > 200) & (x < 1500)
    assert honey.sum() > 60 and comb.sum() > 1000
    assert m.interior[honey].mean() <= 0.1            # the band: set aside, but for the open cells
    assert m.interior[comb].mean() >= 0.99            # the comb: measured
    d = r.to_dict()
    assert d["off_lattice_cells"] == int(d["stages"]["lattice"].split()[1][1:])
    assert d["off_lattice_cells"] >= 0.8 * honey.sum()
    inner = d["cells"] + d["off_lattice_cells"]
    assert d["confidence"]["scores"]["lattice"] == pytest.approx(d["cells"] / inner)


def test_the_share_of_cells_on_the_lattice_is_scored():
    """A hexagonal lattice with a patch of random generators: the cells off it are set aside and counted, and the
    confidence's lattice score is the share of the interior cells left; below a half it would say NOT RELIABLE."""
    from crackvision.image.confidence import photo_confidence
    from crackvision.image.pipeline import _on_lattice

    d, box = 20.0, (0.0, 0.0, 240.0, 200.0)
    pts = _hex_generators(d, box)
    patch = (pts[:, 0] > 60) & (pts[:, 0] < 140) & (pts[:, 1] > 60) & (pts[:, 1] < 130)
    rnd = np.random.default_rng(0).uniform([60, 60], [140, 130], size=(int(patch.sum()), 2))
    m = voronoi_mosaic(np.r_[pts[~patch], rnd], domain=box)
    out, stage, aside, share = _on_lattice(m, d)
    assert stage.startswith("run") and aside.sum() >= 7
    assert (out.interior == (m.interior & ~aside)).all()
    assert share == pytest.approx(out.interior.sum() / m.interior.sum())
    conf = photo_confidence(out, evidence_share=None, contrast_to_noise=None, near_limit_fraction=0.0,
                            lattice_share=share)
    assert conf["scores"]["lattice"] == pytest.approx(share) and conf["reliable"]
    low = photo_confidence(out, evidence_share=None, contrast_to_noise=None, near_limit_fraction=0.0,
                           lattice_share=0.4)
    assert not low["reliable"] and "40 % of the cells sit on the packing's lattice" in low["reasons"][0]


def test_a_crack_network_forced_to_be_read_as_a_packing_is_flagged():
    """The rendered mud-crack photo is a Poisson-Voronoi crack network, by construction no packing of walled cells:
    read as one because the user asked, its spectrum's regularity (crack networks stay near 1.5-2.5) scores 0."""
    from crackvision.image import extract_mosaic

    _, info = extract_mosaic(SAMPLES / "synthetic_mudcrack.jpg", scene="packing")
    conf = info["confidence"]
    assert info["scene"] == "packing" and "given" in info["stages"]["scene"]
    assert conf["scores"]["packing"] == 0.0 and not conf["reliable"]
    assert any("no regular packing" in r for r in conf["reasons"])
    _, brood = extract_mosaic(DATA / "brood_crop.png")   # read as a packing unasked: a clear one
    assert brood["scene"] == "packing" and brood["confidence"]["scores"]["packing"] == 1.0


@pytest.mark.parametrize("spacing, wall, min_D", [(26.0, 3.3, 0.85), (18.0, 2.2, 0.75)])
def test_comb_angles_and_shape_follow_the_walls(spacing, wall, min_D):
    """A comb of regular hexagons (true D = 1, λ = 4πA/P² = π√3/6 = 0.9069, v = 6): the nodes sit on the walls' centres.

    D = 1 / (1 + Σ|θ_i − 2π/3|): D ≥ 0.85 is a mean error of at most 1.7° per corner (Σ over six ≤ 0.18 rad),
    what a node error of about half a pixel does on walls spacing/√3 = 15 px long; D ≥ 0.75 (3.2° per
    corner) on the 10 px walls of cells 18 px apart. Nodes placed on the watershed's boundary instead
    (0.9 px RMS off at 26 px) read D 0.76 at 26 px and 0.64 at 18 px. λ within 0.0015 of the hexagon's:
    the cells' area-to-perimeter ratio is not biased by nodes pulled in from the corners (0.0025 and
    0.0074 low on the boundary's nodes).
    """
    from crackvision.image import extract_mosaic
    from crackvision.metrics import compute_metrics

    nx = int(400 / spacing)
    img, whole = comb(nx, nx, spacing=spacing, wall=wall, seed=1)
    m, info = extract_mosaic(img, scene="packing")
    d = compute_metrics(m, r_min=info["r_min"], n_boot=0).to_dict()
    assert int(m.interior.sum()) == whole and d["v"] == pytest.approx(6.0)
    assert d["D"] >= min_D
    assert d["lambda"] == pytest.approx(np.pi * SQ3 / 6, abs=0.0015)


def test_wall_centre_of_a_profile_between_two_fills():
    """A light wall 3 px wide between a dark and a mid fill (drawn at 4x, averaged down): its centre to 0.1 px (the
    search step; the parabola through the best three refines it)."""
    from crackvision.image.refine import wall_centres

    x = (np.arange(240) + 0.5) / 4
    for centre in (30.0, 30.3, 30.5):
        for left, right in ((0.15, 0.15), (0.15, 0.65), (0.7, 0.3)):
            row = np.where(x < centre - 1.5, left, np.where(x < centre + 1.5, 0.85, right))
            img = cv2.resize(np.tile(row, (40, 1)).astype(np.float32), (60, 40), interpolation=cv2.INTER_AREA)
            q = np.array([[30.0, 20.0], [30.4, 10.0]])
            shift = wall_centres(img, q, np.array([[1.0, 0.0], [1.0, 0.0]]), wall_width=3.0, blur=0.3)
            assert np.abs(q[:, 0] + shift - centre).max() <= 0.1, (centre, left, right, q[:, 0] + shift)
