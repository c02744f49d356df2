"""The photo → Mosaic pipeline: load, mask, evidence, cells, graph, network, in one call.

:func:`extract_mosaic` runs the stages of :mod:`crackvision.image` with the
lengths measured on the scene (crack width, cell size): the scene is read as a
crack network or as a packing of walled cells (:mod:`~crackvision.image.packing`);
the crack mask (:mod:`~crackvision.image.mask`) is checked against the line
evidence of a ridge response (:mod:`~crackvision.image.ridge`), dead ends are joined
along supported minimum-cost paths (:mod:`~crackvision.image.gaps`), edges without
evidence are removed, and every edge's crack is traced and ordered into generations
(:mod:`~crackvision.image.network`); :mod:`~crackvision.image.confidence` says how far
the result can be trusted. A preset trades speed for accuracy:

- fast: cells ≈ 24 px across (cracks kept ≥ 1.5 px), at most 2 MP; photos above
  8 MP are read at half size (JPEGs decoded so, PNGs and TIFFs averaged over 2 × 2
  blocks); pilot at 0.5 MP; no ridge evidence, gap bridging (the closing only) or
  node refinement.
- balanced (default): cells ≈ 48 px across (cracks kept ≥ 1.5 px); ridge
  evidence, gap paths, texture removal; sub-pixel node refinement by line fits.
- accurate: full resolution; node refinement.

The working scale (photos above 1.5 MP) comes from a pilot pass at about one
megapixel that measures the cell size and the crack width (on a central crop at
full resolution when the cracks are thinner than 3 px at the pilot's scale,
where blur makes them look wider); smaller photos are always processed at full
resolution.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import re
import time

import cv2
import numpy as np

from ..errors import InputFileError, NoInteriorCellsError, ParameterError
from .graph import mosaic_from_labels
from .joints import joint_sets
from .refine import EdgeFitCache
from .texture import ground_level
from .load import MAX_PIXELS, LoadedImage, load_image
from .confidence import contrast_to_noise, evidence_coverage, photo_confidence
from .mask import crack_mask
from .ridge import CrackEvidence, RidgeResponse, crack_contrast, ridge_response
from .skeleton import count_closed_cells, partition_cells

__all__ = ["extract_mosaic", "PRESETS", "parse_scale", "load_roi"]

PRESETS = {
    "fast": {"target_cell": 24.0, "min_crack": 1.5, "max_pixels": 2_000_000, "refine": False, "pilot": 500_000,
             "bridge": False},
    "balanced": {"target_cell": 48.0, "min_crack": 1.5, "max_pixels": None, "refine": True, "pilot": 1_000_000,
                 "bridge": True},
    "accurate": {"target_cell": None, "min_crack": None, "max_pixels": None, "refine": True, "pilot": 1_000_000,
                 "bridge": True},
}
PILOT_PIXELS = 1_000_000
RESOLVED_CRACK = 3.0   # pilot pixels: thinner cracks are measured on a full-resolution crop
# Cells whose inscribed circle is narrower than about 2.5 crack widths are not resolved
# (docs/image.md, "Resolution limit"); the share of measured cells under NEAR_LIMIT_WIDTHS
# tells how close a photo is to losing cells.
NEAR_LIMIT_WIDTHS = 3.5
SMALL_PIXELS = 1_500_000
SCENES = ("auto", "cracks", "packing")
# A packing's cells off its lattice are set aside unless more than this share of the interior cells are.
LATTICE_MAX_OFF = 0.5
# A regular packing is read as one when the crack reading's cells are this many times larger (in area).
PACKING_AREA_RATIO = 2.0
# ... and its cells are at least this many pixels apart, and this many of the crack reading's
# crack widths (a finer spectral peak is grain or noise).
MIN_PACKING_SPACING = 10.0
PACKING_CRACK_RATIO = 1.5
# Read as cracks, a packing's "cracks" are the dark cell fills, about as wide as the cells: at
# least a quarter of their spacing. A crack network's cracks are thin lines far narrower.
PACKING_FILL_RATIO = 4.0


def parse_scale(scale) -> tuple[float, str]:
    """Parse a scale: a number of units per pixel, or a string such as ``"0.05mm"``.

    Examples
    --------
    >>> parse_scale("0.05 mm"), parse_scale(2), parse_scale(None)
    ((0.05, 'mm'), (2.0, 'unit'), (1.0, 'px'))
    """
    if scale is None:
        return 1.0, "px"
    if isinstance(scale, (int, float)):
        value, unit = float(scale), "unit"
    else:
        mt = re.fullmatch(r"\s*([0-9.eE+-]+)\s*([A-Za-zµ]*)\s*(/\s*px)?\s*", str(scale))
        if not mt:
            raise ParameterError(f"cannot read the scale {scale!r}; give units per pixel, e.g. 0.05mm")
        try:
            value = float(mt.group(1))
        except ValueError:
            raise ParameterError(f"cannot read the scale {scale!r}; give units per pixel, e.g. 0.05mm") from None
        unit = mt.group(2) or "unit"
    if not (np.isfinite(value) and value > 0):
        raise ParameterError(f"the scale must be a positive number of units per pixel, got {scale!r}")
    return value, unit


def load_roi(roi, shape: tuple[int, int]) -> np.ndarray | None:
    """A region of interest as an (H, W) bool mask.

    Parameters
    ----------
    roi : None, (H, W) array_like, path to a mask image, path to a GeoJSON
        polygon (pixel coordinates, x = column, y = row), or a shapely polygon.
    shape : (H, W)

    Examples
    --------
    >>> from shapely.geometry import box
    >>> int(load_roi(box(0, 0, 5, 4), (10, 10)).sum())
    20
    """
    if roi is None:
        return None
    from shapely.geometry import shape as to_shape
    from shapely.geometry.base import BaseGeometry

    geom = None
    if isinstance(roi, BaseGeometry):
        geom = roi
    elif isinstance(roi, (str, os.PathLike)):
        path = os.fspath(roi)
        if path.lower().endswith((".geojson", ".json")):
            import json

            try:
                with open(path) as fh:
                    data = json.load(fh)
            except FileNotFoundError:
                raise InputFileError(f"{path}: no such ROI file") from None
            except (OSError, ValueError) as exc:
                raise InputFileError(f"{path}: cannot read the ROI GeoJSON ({exc})") from None
            feats = data.get("features", [data]) if isinstance(data, dict) else []
            geoms = []
            for ft in feats:
                g = ft.get("geometry", ft) if isinstance(ft, dict) else None
                try:
                    geoms.append(to_shape(g))
                except Exception:
                    continue
            if not geoms:
                raise InputFileError(f"{path}: the ROI GeoJSON holds no polygon")
            import shapely

            geom = shapely.union_all(geoms)
        else:
            im = load_image(path)
            m = im.roi if im.roi is not None else im.grey > 0.5 * float(im.grey.max())
            if m.shape != tuple(shape):
                raise InputFileError(f"{path}: the ROI mask is {m.shape[1]}x{m.shape[0]}, the photo "
                                     f"{shape[1]}x{shape[0]}; they must match")
            return m
    else:
        m = np.asarray(roi).astype(bool)
        if m.shape != tuple(shape):
            raise ParameterError(f"the ROI mask has shape {m.shape}, the photo {tuple(shape)}")
        return m
    import shapely

    # pixel (r, c) covers [c, c+1] x [r, r+1]: it is in the ROI when its centre is
    mask = np.zeros(shape, bool)
    x0, y0, x1, y1 = geom.bounds
    c0, c1 = max(0, int(np.floor(x0))), min(shape[1], int(np.ceil(x1)))
    r0, r1 = max(0, int(np.floor(y0))), min(shape[0], int(np.ceil(y1)))
    if c1 > c0 and r1 > r0:
        yy, xx = np.mgrid[r0:r1, c0:c1]
        mask[r0:r1, c0:c1] = shapely.contains_xy(geom, xx + 0.5, yy + 0.5)
    if not mask.any():
        raise ParameterError("the ROI polygon does not cover any pixel of the photo")
    return mask


def _resize(im: LoadedImage, s: float) -> tuple[np.ndarray, np.ndarray | None]:
    h, w = im.grey.shape
    size = (max(8, int(round(w * s))), max(8, int(round(h * s))))
    g = cv2.resize(im.grey, size, interpolation=cv2.INTER_AREA)
    roi = None
    if im.roi is not None:
        roi = cv2.resize(im.roi.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST).astype(bool)
    return g, roi


def _header_pixels(source) -> int:
    """Pixels of a JPEG, PNG or TIFF file from its header (0 for anything else)."""
    if not isinstance(source, (str, os.PathLike)):
        return 0
    try:
        with open(source, "rb") as fh:
            head = fh.read(8)
        if not (head[:3] == b"\xff\xd8\xff" or head == b"\x89PNG\r\n\x1a\n"
                or head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")):
            return 0
        from PIL import Image

        with Image.open(source) as img:
            return int(img.size[0] * img.size[1])
    except Exception:  # the loader reports bad files
        return 0


def _pilot(im: LoadedImage, pixels: int = PILOT_PIXELS):
    """The image at about `pixels` (or itself if smaller), with its ROI and the scale factor."""
    h, w = im.grey.shape
    f0 = min(1.0, float(np.sqrt(pixels / (h * w))))
    g, roi = _resize(im, f0) if f0 < 1.0 else (im.grey, im.roi)
    return g, roi, f0


def _choose_polarity(im: LoadedImage, pilot) -> tuple[str, str, dict, float | None]:
    """Decide the crack polarity on line evidence (at about one megapixel).

    Dark is tried first: when its closed cells cover more than half the image and one
    Otsu threshold made its mask (no top-hat), light is not tried, since its cells
    would lie in the other phase. Otherwise both readings are thresholded, and the
    one whose cracks hold more line evidence wins
    (:func:`~crackvision.image.ridge.polarity_evidence`, each reading at the crack
    width it measured): cracks are long dark (or light) lines, while the other
    reading sees only the cracks' flanks and the blobs of grain and texture. Returns
    the polarity, the reason, the trial (mask, cells) of the chosen polarity for
    reuse, and the share of its thresholded crack pixels near line evidence (None when
    the evidence was not needed).
    """
    from .ridge import polarity_evidence

    g, roi, f0 = pilot
    total = float(g.size if roi is None else roi.sum())
    masks, trials, errors = {}, {}, []
    support = None

    def trial(pol):
        try:
            trials[pol] = (masks[pol], partition_cells(masks[pol].mask, crack_width=masks[pol].crack_width,
                                                       roi=roi, bridge=False))
        except NoInteriorCellsError:
            pass
        return trials.get(pol)

    for pol in ("dark", "light"):
        try:
            masks[pol] = crack_mask(g, cracks=pol, roi=roi)
        except InputFileError as exc:
            errors.append(exc)
            continue
        if pol == "dark" and masks[pol].stages["tophat"].startswith("skipped") and trial("dark") is not None:
            covered = count_closed_cells(trials["dark"][1])
            if covered[1] > 0.5 * total:
                # one Otsu threshold splits the photo into the two phases, and each reading's
                # cells lie in one of them: light cracks could close at most the other half
                return "dark", (f"dark (auto: closed cells cover {100 * covered[1] / total:.0f} % as dark "
                                f"cracks ({covered[0]} cells), more than light cracks could)"), trials, None
    if not masks:
        raise InputFileError(f"{im.source}: {errors[0]}")  # uniform, no contrast: either way
    if len(masks) == 1:
        pol = next(iter(masks))
        why = f"{pol} (auto: no {'light' if pol == 'dark' else 'dark'} cracks found)"
    else:
        ev = polarity_evidence(masks["dark"].dark, {k: m.crack_width for k, m in masks.items()}, roi,
                               masks={k: m.mask for k, m in masks.items()})
        if max(ev.mass.values()) <= 0.0:
            from .mask import detect_polarity

            pol = detect_polarity(g, roi)
            why = f"{pol} (auto: no line evidence either way; the thinner phase is {pol})"
        else:
            pol = ev.polarity
            other = "light" if pol == "dark" else "dark"
            if ev.mass[other] > 0:
                why = (f"{pol} (auto: the scene holds {ev.mass[pol] / ev.mass[other]:.1f} times more line "
                       f"evidence as {pol} cracks than as {other})")
            else:
                why = f"{pol} (auto: the scene holds line evidence as {pol} cracks, none as {other})"
            support = ev.support.get(pol)
    if pol not in trials:
        trial(pol)
    return pol, why, ({pol: trials[pol]} if pol in trials else {}), support


def _working_scale(im: LoadedImage, cracks: str, cfg: dict, pilot, trial=None) -> tuple[float, str, float | None]:
    """Working scale, why, and the crack width measured at full resolution (if it was)."""
    h, w = im.grey.shape
    if cfg["target_cell"] is None:
        return 1.0, "full resolution (accurate preset)", None
    if h * w <= SMALL_PIXELS:
        return 1.0, f"full resolution ({h * w / 1e6:.2f} MP is small)", None
    g, roi, f0 = pilot
    if trial is None:
        try:
            cm = crack_mask(g, cracks=cracks, roi=roi)
            part = partition_cells(cm.mask, crack_width=cm.crack_width, roi=roi, bridge=False)
        except (InputFileError, NoInteriorCellsError):
            return 1.0, "full resolution (the pilot pass found no cells)", None
    else:
        cm, part = trial
    if part.n_cells < 10:
        return 1.0, "full resolution (the pilot pass found fewer than 10 cells)", None
    cell = part.cell_size / f0
    crack = cm.crack_width / f0
    how, fine = "pilot", None
    if f0 < 1.0 and cm.crack_width < RESOLVED_CRACK:
        # cracks this thin at the pilot's scale are blurred wider than they are: the pilot
        # gives an upper bound; measure them on a full-resolution crop instead
        fine = _crack_width_at_full_resolution(im, cracks, cfg["pilot"], cm.mask, roi)
        if fine is not None and fine < crack:
            crack, how = fine, "full-resolution crop"
        else:
            fine = None
    s = cfg["target_cell"] / cell
    s = max(s, cfg["min_crack"] / crack)
    if cfg["max_pixels"] is not None:
        s = min(s, float(np.sqrt(cfg["max_pixels"] / (h * w))))
    s = min(1.0, s)
    return s, f"{s:.3f} (pilot: cells {cell:.0f} px; cracks {crack:.1f} px, from the {how})", fine


def _crack_width_at_full_resolution(im: LoadedImage, cracks: str, pixels: int, pilot_mask: np.ndarray,
                                    pilot_roi: np.ndarray | None) -> float | None:
    """Crack width (pixels of `im`) measured on a crop of about `pixels` at full resolution.

    The crop is centred on the image, or on the region of interest's bounding box. If
    that crop shows no cracks like the pilot's (it lies inside one large cell), the
    crop is taken where the pilot shows cracks as densely as on the whole: of the
    windows of the crop's size inside the pilot (and at least half inside the region
    of interest) whose crack fraction is within 5 % of the one closest to the pilot's
    overall fraction, the nearest to the first crop's centre. None if neither crop
    shows cracks, or a crack fraction (inside the region of interest) far from the
    pilot's: a crop whose noise or texture would pass for cracks.
    """
    h, w = im.grey.shape
    side = int(np.sqrt(pixels))
    ch, cw = min(h, side), min(w, side)
    inside = pilot_mask if pilot_roi is None else pilot_mask[pilot_roi]
    pilot_fraction = float(inside.mean()) if inside.size else 0.0
    cy, cx = h / 2.0, w / 2.0
    if im.roi is not None:
        rows, cols = np.flatnonzero(im.roi.any(axis=1)), np.flatnonzero(im.roi.any(axis=0))
        if len(rows) == 0:
            return None
        cy, cx = (rows[0] + rows[-1] + 1) / 2.0, (cols[0] + cols[-1] + 1) / 2.0
    first = _crop_origin(h, w, cy, cx, ch, cw)
    fine = _crop_crack_width(im, cracks, first, ch, cw, pilot_fraction)
    if fine is not None:
        return fine
    # windows of the crop's size that lie inside the pilot, by their crack fraction
    ph, pw = pilot_mask.shape
    sy, sx = h / ph, w / pw
    kh, kw = min(ph, max(1, int(round(ch / sy)))), min(pw, max(1, int(round(cw / sx))))

    def window_sums(a: np.ndarray) -> np.ndarray:
        c = cv2.integral(a.astype(np.uint8), sdepth=cv2.CV_64F)
        return c[kh:, kw:] - c[:-kh, kw:] - c[kh:, :-kw] + c[:-kh, :-kw]

    cracked = window_sums(pilot_mask)
    ground = window_sums(pilot_roi) if pilot_roi is not None else np.full(cracked.shape, float(kh * kw))
    ok = ground >= 0.5 * kh * kw
    if not ok.any():
        return None
    score = np.where(ok, np.abs(cracked / np.maximum(ground, 1.0) - pilot_fraction), np.inf)
    near = np.argwhere(score <= score.min() + 0.05 * pilot_fraction)
    centres = (near + (kh / 2.0, kw / 2.0)) * (sy, sx)
    i = int(np.argmin(np.hypot(centres[:, 0] - cy, centres[:, 1] - cx)))
    second = _crop_origin(h, w, centres[i, 0], centres[i, 1], ch, cw)
    if second == first:
        return None
    return _crop_crack_width(im, cracks, second, ch, cw, pilot_fraction)


def _crop_origin(h: int, w: int, cy: float, cx: float, ch: int, cw: int) -> tuple[int, int]:
    """Top-left corner of the ch x cw crop of an h x w image centred near (cy, cx), kept inside it."""
    return int(np.clip(round(cy - ch / 2.0), 0, h - ch)), int(np.clip(round(cx - cw / 2.0), 0, w - cw))


def _crop_crack_width(im: LoadedImage, cracks: str, origin: tuple[int, int], ch: int, cw: int,
                      pilot_fraction: float) -> float | None:
    """Crack width on the ch x cw crop of `im` at `origin`; None if it shows no cracks like the pilot's."""
    y0, x0 = origin
    roi = None if im.roi is None else im.roi[y0:y0 + ch, x0:x0 + cw]
    if roi is not None and roi.mean() < 0.5:
        return None
    try:
        cm = crack_mask(im.grey[y0:y0 + ch, x0:x0 + cw], cracks=cracks, roi=roi)
    except InputFileError:   # no cracks in the crop
        return None
    # thin cracks cover less of the crop than their blurred images cover of the pilot
    # (the pilot shows them wider), but not 10 times less; and not much more (noise
    # or texture inside one cell passes for a dense net of cracks)
    fraction = float(cm.mask.mean() if roi is None else cm.mask[roi].mean())
    if not 0.1 * pilot_fraction <= fraction <= 2.0 * pilot_fraction:
        return None
    return float(cm.crack_width)


@dataclasses.dataclass(frozen=True)
class _Evidence:
    """The crack evidence the later stages use.

    Gap joins follow `gap_strength` and count pixels above `gap_support` as crack; an
    edge whose median line evidence (`line.strength`) is at most `edge_support` is
    texture, and one that reaches the line evidence mask's low level is a clear crack;
    `ground_level` is the line evidence that the ground alone reaches (its 99.9th
    percentile farther than w from the cracks: :func:`~crackvision.image.texture.ground_level`);
    `centre_lines` the line evidence's mask thinned (what the network should trace:
    :func:`~crackvision.image.confidence.evidence_coverage`).
    """

    line: CrackEvidence
    ridge: RidgeResponse
    gap_strength: np.ndarray
    gap_support: float
    edge_support: float
    ground_level: float
    centre_lines: np.ndarray
    threshold_support: float = 1.0   # share of the thresholded crack pixels within w of the line evidence

    @property
    def edge_clear(self) -> float:
        """The low hysteresis level of the line evidence mask, on the scale of `line.strength`."""
        return self.line.levels[0] / self.line.levels[1]


def _with_ridge_evidence(cm, ridge, roi, *, over_texture: bool = False) -> tuple[np.ndarray, _Evidence, str]:
    """The crack mask with the line evidence's faint cracks added, or replaced by them over texture.

    The line evidence (:func:`~crackvision.image.ridge.crack_evidence`, over 4 w)
    marks the pixels of long line-like cracks. When at least half of the thresholded
    crack pixels lie within w of it, the threshold has read the cracks: the evidence's
    centre lines are added (faint cracks the threshold missed then separate their
    cells), and the later stages weigh the ridge strength against the scene's texture
    level (:func:`~crackvision.image.gaps.texture_level`). Otherwise the threshold has
    read the texture (grain, lichen, shading): the evidence mask replaces it (if it holds
    at least a tenth as many pixels; else the scene has no line evidence to go by), and the
    later stages use the line evidence, whose level is the mask's low hysteresis
    level; over texture the evidence is taken along segments twice as long (8 w), since
    the ridges of grain and lichen are short and a crack's are not. `over_texture` takes
    the texture's reading whatever the share (the joint stage asks for it: a joint scene's
    threshold holds its texture even where most of it lies near line evidence). Returns
    the mask, the evidence and the stage note.
    """
    from skimage.morphology import skeletonize

    from .gaps import ground_pixels, texture_level
    from .mask import remove_small
    from .ridge import LINE_WIDTHS, MIN_EVIDENCE, TEXTURE_LINE_WIDTHS, crack_evidence, evidence_support

    w = cm.crack_width
    ev = crack_evidence(ridge, w, roi)
    thr = cm.mask
    share = evidence_support(thr, ev.mask, w)
    levels_from = ""
    if share < 0.5 and not over_texture:
        # the scene's median is the ground's only while cracks cover little of it: where they and
        # their flanks cover a third (cracks a sixth of the cell size wide, or blurred as wide) the
        # levels rise above the cracks' own evidence. Whether the threshold read texture is judged
        # again with the levels of the ground alone, farther than w from the thresholded cracks;
        # when those find the cracks on line evidence, they are the scene's levels
        ev_ground = crack_evidence(ridge, w, roi, ground=ground_pixels(thr, w, roi))
        share_ground = evidence_support(thr, ev_ground.mask, w)
        if share_ground >= 0.5:
            ev, share, levels_from = ev_ground, share_ground, "levels read on the ground alone; "
    if over_texture or (share < 0.5 and ev.mask.sum() >= 0.1 * max(1, int(thr.sum()))):
        # texture's ridges are short: over it, only longer lines are taken for cracks
        ev = crack_evidence(ridge, w, roi, widths=TEXTURE_LINE_WIDTHS)
        mask = ev.mask
        centre = skeletonize(ev.mask)
        gap_strength, gap_support, edge_support = ev.strength, ev.support, ev.support
        how = (f"the thresholded cracks are texture ({100 * share:.0f} % lie near line evidence over "
               f"{LINE_WIDTHS:g} w): cracks from the line evidence alone")
    else:
        # the evidence's centre lines outside the thresholded cracks, in pieces at least 3 w long
        # (shorter ones are the skeleton's hairs around junctions and wide cracks)
        grown = cv2.dilate(thr.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        centre = skeletonize(ev.mask)
        added = centre & ~grown
        n_add, lab, stats, _ = cv2.connectedComponentsWithStats(added.astype(np.uint8), connectivity=8)
        long_enough = stats[:, cv2.CC_STAT_AREA] >= 3.0 * w
        long_enough[0] = False
        added = long_enough[lab]
        mask = thr | added
        # an edge is texture when its line evidence is below a quarter of a typical crack's
        gap_strength, gap_support = ridge.strength, texture_level(ridge.strength, thr, w, roi)
        edge_support = MIN_EVIDENCE / ev.levels[1]
        how = (f"{levels_from}{100 * share:.0f} % of the thresholded pixels lie within w of line evidence; added "
               f"{int(long_enough.sum())} faint cracks from the evidence's centre lines")
    mask, _ = remove_small(mask, (2.0 * w) ** 2)
    evidence = _Evidence(ev, ridge, gap_strength, gap_support, edge_support, ground_level(ev.strength, mask, w, roi),
                         centre, share)
    note = (f"run (line evidence over {ev.length / w:g} w, ridge scales σ {ridge.scales[0]:.1f}-{ridge.scales[-1]:.1f} px, "
            f"hysteresis {ev.levels[0]:.2f}/{ev.levels[1]:.2f}: {how})")
    return mask, evidence, note


def _scene_choice(scene: str, pilot, cracks: str, trial) -> tuple[str, float | None]:
    """``"packing (...)"`` or ``"cracks (...)"``: how to read the scene, and why; and the spectrum's regularity."""
    if scene == "cracks":
        return "cracks (given)", None
    from .packing import packing_evidence

    g, roi, f0 = pilot
    ev = packing_evidence(g, roi=roi)
    return _scene_note(scene, ev, g, roi, f0, cracks, trial), float(ev.regularity)


def _scene_note(scene: str, ev, g, roi, f0: float, cracks: str, trial) -> str:
    """The scene choice of :func:`_scene_choice` from the packing evidence `ev` of the pilot `g`."""
    if scene == "packing":
        return f"packing (given; cell spacing {ev.spacing / f0:.1f} px, regularity {ev.regularity:.1f})"
    if not ev.is_packing:
        return f"cracks (auto: no regular packing in the spectrum, regularity {ev.regularity:.1f})"
    if trial is None:
        try:
            cm = crack_mask(g, cracks=cracks, roi=roi)
            trial = (cm, partition_cells(cm.mask, crack_width=cm.crack_width, roi=roi, bridge=False))
        except (InputFileError, NoInteriorCellsError):
            trial = None
    hex_area = np.sqrt(3.0) / 2.0 * ev.spacing ** 2
    crack_area = float(trial[1].cell_size) ** 2 if trial is not None else np.inf
    crack_w = float(trial[0].crack_width) if trial is not None else 0.0
    if ev.spacing / f0 < MIN_PACKING_SPACING or ev.spacing < PACKING_CRACK_RATIO * crack_w:
        return (f"cracks (auto: the spectrum's peak, {ev.spacing / f0:.1f} px, is finer than a resolvable packing "
                f"of cells with walls: at least {MIN_PACKING_SPACING:g} px and {PACKING_CRACK_RATIO:g} crack widths)")
    if ev.spacing > PACKING_FILL_RATIO * crack_w:
        return (f"cracks (auto: a regular pattern in the spectrum, regularity {ev.regularity:.1f}, but its cracks "
                f"are thin lines ({crack_w / f0:.1f} px against cells {ev.spacing / f0:.1f} px apart), not cell fills)")
    if crack_area >= PACKING_AREA_RATIO * hex_area:
        return (f"packing (auto: a regular packing in the spectrum, regularity {ev.regularity:.1f}, cells "
                f"{ev.spacing / f0:.1f} px apart; read as cracks its cells would be "
                f"{crack_area / hex_area:.1f} times larger)")
    return (f"cracks (auto: the spectrum shows a regular packing, regularity {ev.regularity:.1f}, whose cells "
            f"the crack reading closes)")


def _extract_packing(im: LoadedImage, cfg: dict, factor: float, units: str, seconds: dict, note: str,
                     preset: str, regularity: float):
    """The mosaic of a packing of walled cells (:func:`~crackvision.image.packing.packing_partition`)."""
    from .network import crack_generations, trace_network
    from .packing import packing_partition

    t = time.perf_counter()
    try:
        part = packing_partition(im.grey, roi=im.roi)
    except (InputFileError, NoInteriorCellsError) as exc:
        raise type(exc)(f"{im.source}: {exc}") from None
    seconds["cells"] = time.perf_counter() - t
    t = time.perf_counter()
    H, W = im.grey.shape
    FW, FH = im.file_size
    sx, sy = FW / W, FH / H
    wall = float(part.wall_width)
    # the refinement fits each straight wall's line to the wall's centre in the photo
    mosaic, ginfo = mosaic_from_labels(part.labels, crack_width=wall, refine=cfg["refine"],
                                       scale=(sx * factor, sy * factor), units=units, roi_used=im.roi is not None,
                                       wall_photo=im.grey)
    _require_interior(mosaic, im.source)
    mosaic, lattice_stage, off_lattice, lattice_share = _on_lattice(mosaic, part.spacing * np.sqrt(sx * sy) * factor)
    net = trace_network(mosaic, ginfo.labels, ginfo.cell_labels, mask=None, scale=(sx * factor, sy * factor),
                        crack_width=wall, sides=ginfo.sides)
    net, report = crack_generations(mosaic, net)
    report["level_mosaics"] = {}
    seconds["graph"] = time.perf_counter() - t
    stages = {"scene": note, **part.stages, "lattice": lattice_stage,
              "merge_junctions": (f"run (merged {ginfo.n_nodes_merged} close junction pairs < the wall width)"
                                  if ginfo.n_nodes_merged else "skipped: no junctions closer than the wall width"),
              "refine": (f"run ({ginfo.n_nodes_refined} nodes moved to line-fit intersections)" if cfg["refine"]
                         else "skipped: fast preset")}
    info = {
        "source": im.source, "preset": preset, "scene": "packing", "polarity": "walls",
        "crack_width_px": wall * sx, "cell_size_px": float(part.cell_size * sx), "resolution_px": wall * sx,
        "node_sigma_px": float(ginfo.node_sigma * sx),
        "image_size": [int(FW), int(FH)], "working_scale": float(1.0 / sx), "scale": factor, "units": units,
        "roi": im.roi is not None, "stages": stages, "seconds": {k: round(v, 4) for k, v in seconds.items()},
        "crack_network": net, "generations": report, "off_lattice": off_lattice,
        "untraced_evidence": np.zeros((0, 2), np.float32),
    }
    _finish_info(info, mosaic, evidence_share=None, cnr=None, lattice_share=lattice_share, regularity=regularity)
    return mosaic, info


def _on_lattice(mosaic, spacing: float):
    """The packing's mosaic measured on its lattice alone: (mosaic, stage report, (F,) bool cells set aside,
    share of the interior cells on the lattice).

    Interior cells off the lattice (:func:`~crackvision.image.packing.lattice_cells`)
    are not measured: they are kept in the mosaic, not interior. When fewer than
    half the interior cells are on a lattice, the scene is not a lattice packing
    and all are measured.
    """
    from .packing import lattice_cells

    on, tol = lattice_cells(mosaic, spacing)
    inner = np.asarray(mosaic.interior, bool)
    n_inner = int(inner.sum())
    off = inner & ~on
    n_off = int(off.sum())
    none = np.zeros(len(inner), bool)
    share = 1.0 - n_off / max(n_inner, 1)
    if n_off == 0:
        return mosaic, "skipped: every interior cell sits on the packing's lattice", none, share
    if n_off > LATTICE_MAX_OFF * n_inner:
        return (mosaic, f"skipped: {n_off} of {n_inner} interior cells are off a lattice (more than "
                        f"{LATTICE_MAX_OFF:.0%}): no lattice to keep to, all are measured", none, share)
    return (mosaic.with_interior(inner & on),
            f"run ({n_off} of {n_inner} interior cells are off the packing's lattice and not measured: fewer than "
            f"3 neighbours on it whose centres are the typical distance apart within {tol:.0%}; no walls seen, "
            "texture, or objects on the packing)", off, share)


def _classes_note(classes, ground: float) -> str:
    """The texture stage's report of the edges' two evidence classes, and whether the low one was texture."""
    from .texture import not_texture

    lo, hi = classes.levels
    fit = (f"the edges' low evidence class: median {lo:.2f} against the cracks' {hi:.2f}, separation D "
           f"{classes.separation:.2f}, {100 * float(classes.shares[0]):.0f} % of the length, the ground reaches "
           f"{ground:.2f}")
    why = not_texture(classes, ground)
    return f"{fit}: texture" if why is None else f"{fit}: not texture ({why})"


def _network_option(network) -> int | None:
    """The deepest crack generation kept: None for all."""
    if network == "all" or network is None:
        return None
    if network == "primary":
        return 1
    if isinstance(network, (int, np.integer)) and not isinstance(network, bool) and network >= 1:
        return int(network)
    if isinstance(network, str) and network.isdigit() and int(network) >= 1:
        return int(network)
    raise ParameterError(f"network must be 'all', 'primary' or a generation number >= 1, got {network!r}")


def _network_stage(mosaic, ginfo, build, cm, evidence, roi, *, scale, network):
    """Trace the cracks, remove edges without line evidence, order the generations, keep those asked for.

    Returns the mosaic, its GraphInfo, the CrackNetwork, the stages, the generations' report, the
    share of the line evidence that the whole network (every generation) traces
    (:func:`~crackvision.image.confidence.evidence_coverage`; None without evidence) and
    the line evidence it leaves untraced ((K, 2) points in the mosaic's units).
    """
    from .network import crack_generations, merge_cells_across, trace_network

    keep_levels = _network_option(network)
    stages = {}
    strength = None if evidence is None else evidence.line.strength
    rscale = None if evidence is None else evidence.ridge.scale

    def trace(m, g):
        """The network of `m`, its widths from the ridge scales (:meth:`CrackNetwork.with_profile_widths` reads
        them from the image's profiles, for the networks kept)."""
        net = trace_network(m, g.labels, g.cell_labels, mask=cm.mask, strength=strength, ridge_scale=rscale,
                            scale=scale, crack_width=cm.crack_width, sides=g.sides)
        g.sides = None   # traced: no longer needed
        return net

    def profiled(net):
        return net.with_profile_widths(cm.dark, scale=scale, crack_width=cm.crack_width)

    def without(g, net, remove):
        """The mosaic, GraphInfo and network with the cells across the removed edges merged."""
        m_k, g_k = build(merge_cells_across(g.labels, g.cell_labels, net.edge_cells, remove))
        return m_k, g_k, trace(m_k, g_k)

    net = trace(mosaic, ginfo)
    if evidence is not None:
        from .texture import texture_class

        inner = (net.edge_cells >= 0).all(axis=1)
        level = evidence.edge_support
        weak = inner & (net.ridge <= level)
        # a low class of evidence far below the cracks', at the ground's level: loops through streaky texture
        loops, classes = texture_class(net.ridge, net.lengths, fitted=inner & ~weak,
                                       ground_level=evidence.ground_level)
        if (weak | loops).any():
            mosaic, ginfo, net = without(ginfo, net, weak | loops)
        classes_note = "" if classes is None else "; " + _classes_note(classes, evidence.ground_level)
        stages["texture"] = (f"run (removed {int(weak.sum())} of {int(inner.sum())} edges whose median "
                             f"line evidence is at most {level:.2f} of the scene's crack level"
                             + (f" and {int(loops.sum())} of the low evidence class" if loops.any() else "")
                             + f": their cells merged{classes_note})" if (weak | loops).any()
                             else f"skipped: every edge's median line evidence is above "
                                  f"{level:.2f} of the scene's crack level{classes_note}")
    else:
        stages["texture"] = "skipped: fast preset (no ridge response)"
    mosaic, ginfo, net, stages["crack_interiors"] = _without_crack_interiors(mosaic, ginfo, profiled(net), build,
                                                                              trace, profiled, scale=scale)
    net, report = crack_generations(mosaic, net)
    coverage, untraced = (None, np.zeros((0, 2))) if evidence is None else evidence_coverage(
        evidence.centre_lines, [p / scale for p in net.paths], cm.crack_width, untraced=True)
    untraced = (untraced * scale).astype(np.float32)
    sw = report["split_width"]
    stages["generations"] = (f"run ({report['levels']} generations; cracks thinner than {sw:.3g} {mosaic.units} "
                             f"are younger; {report['t_junctions']} T-junctions)" if sw is not None
                             else "run (one generation: the crack widths do not split into two classes)")
    # the primary network (and the one asked for) beside the whole one
    levels = {}
    for k in sorted({1, keep_levels or 1}):
        if k < report["levels"]:
            young = net.generation > k
            try:
                m_k, g_k, n_k = without(ginfo, net, young)
            except NoInteriorCellsError:
                continue
            gen = _carry_generations(ginfo.labels, ginfo.cell_labels, net.edge_cells, net.generation, g_k, n_k)
            levels[k] = (m_k, g_k, profiled(n_k).with_generation(gen), int(young.sum()))
    report["level_mosaics"] = {k: v[0] for k, v in levels.items()}
    if keep_levels is not None and report["levels"] > keep_levels and keep_levels in levels:
        mosaic, ginfo, net, n_young = levels[keep_levels]
        stages["network"] = (f"run (kept generations <= {keep_levels}: removed {n_young} younger edges, "
                             f"their cells merged)")
    else:
        stages["network"] = ("skipped: all generations kept" if keep_levels is None
                             else f"skipped: the network has {report['levels']} generation(s) only")
    return mosaic, ginfo, net, stages, report, coverage, untraced


def _without_crack_interiors(mosaic, ginfo, net, build, trace, profiled, *, scale):
    """The cells inside wide cracks (:func:`~crackvision.image.network.crack_interior_cells`) shared out to the
    cells beside them; returns the mosaic, GraphInfo, network (with profile widths) and the stage note."""
    from .network import crack_interior_cells, share_out_cells

    inside = crack_interior_cells(mosaic, net, ginfo.labels, ginfo.cell_labels, scale=scale)
    if not inside.any():
        return mosaic, ginfo, net, "skipped: no cell is narrower than the cracks around it"
    try:
        m2, g2 = build(share_out_cells(ginfo.labels, ginfo.cell_labels, inside))
    except NoInteriorCellsError:
        return mosaic, ginfo, net, "skipped: every cell is narrower than the cracks around it"
    return m2, g2, profiled(trace(m2, g2)), (f"run ({int(inside.sum())} cells narrower than the cracks around "
                                             f"them are the inside of wide cracks: given to the cells beside them)")


def _carry_generations(old_labels, old_cells, old_pairs, old_gen, ginfo, net) -> np.ndarray:
    """Generations of the rebuilt mosaic's edges: the oldest among the old edges between the same cells."""
    # each old label lies in one new label
    n_old = int(old_labels.max()) + 1
    to_new = np.zeros(n_old, np.int64)
    to_new[old_labels.ravel()] = ginfo.labels.ravel()
    new_cell_of_label = np.full(int(ginfo.labels.max()) + 1, -1, np.int64)
    new_cell_of_label[ginfo.cell_labels] = np.arange(len(ginfo.cell_labels))
    inner = (old_pairs >= 0).all(axis=1)
    la = to_new[np.asarray(old_cells)[np.maximum(old_pairs, 0)]]
    ca, cb = new_cell_of_label[la[:, 0]], new_cell_of_label[la[:, 1]]
    best = {}
    for a, b, g, ok in zip(ca.tolist(), cb.tolist(), old_gen.tolist(), inner.tolist()):
        if ok and a != b and a >= 0 and b >= 0:
            key = (min(a, b), max(a, b))
            best[key] = min(best.get(key, g), g)
    out = np.asarray(net.generation).copy()
    for e, (a, b) in enumerate(np.asarray(net.edge_cells).tolist()):
        if a >= 0 and b >= 0:
            out[e] = best.get((min(a, b), max(a, b)), 1)
    return out


def extract_mosaic(image, *, preset: str = "balanced", cracks: str = "auto", scale=None, roi=None,
                   max_pixels: int = MAX_PIXELS, network="all", scene: str = "auto"):
    """Extract the polygonal crack mosaic of a photo.

    Parameters
    ----------
    image : str, os.PathLike, array_like or LoadedImage
        A photo file (PNG, JPEG, TIFF, BMP), an image array (grey, RGB, RGBA), or
        a photo already read by :func:`~crackvision.image.load.load_image`.
    preset : {"fast", "balanced", "accurate"}
    cracks : {"auto", "dark", "light"}
        Crack polarity; auto tries both (at about one megapixel) and keeps the one
        whose closed cells cover more of the image.
    scale : float or str, optional
        Physical units per pixel (``0.05`` or ``"0.05mm"``); default pixels.
    roi : optional
        Region to analyse (mask array or image, GeoJSON polygon file, shapely
        polygon); combined with the photo's alpha channel.
    max_pixels : int
        Refuse larger images (decompression-bomb guard).
    network : {"all", "primary"} or int
        Which cracks bound the cells: all of them, the first generation only (the
        cells of younger cracks merge), or generations up to the number given
        (:func:`~crackvision.image.network.crack_generations`).
    scene : {"auto", "cracks", "packing"}
        How the photo is read: as a crack network (cells are the ground between
        thin cracks), as a packing of walled cells (comb, foam:
        :func:`~crackvision.image.packing.packing_partition`), or chosen from the
        scene: a packing when its spectrum shows a regular packing
        (:func:`~crackvision.image.packing.packing_evidence`) whose cells are at
        least twice smaller (in area) than the cells the crack reading closes, and
        the crack reading's "cracks" are cell fills (at least a quarter of the cell
        spacing wide), not thin lines.

    Returns
    -------
    mosaic : Mosaic
        Nodes in the photo's pixel coordinates (x = column, y = row; the image
        covers ``[0, W] × [0, H]``) times `scale`. Cells touching the ROI edge or
        the image border are not interior.
    info : dict
        ``polarity``, ``crack_width_px`` (measured at the working scale, or on a
        full-resolution crop when the cracks are thinner than 3 px at the pilot's
        scale), ``cell_size_px``, ``stages`` (run or skipped, with the reason),
        ``preset``, ``image_size`` ``[W, H]``, ``working_scale``, ``seconds`` per
        stage, ``source``, ``near_limit_fraction`` (the share of interior cells less
        than 3.5 crack widths across: see :func:`near_limit_fraction`), and the
        resolution: junctions closer than ``resolution_px`` (photo pixels; also in
        crack widths, ``resolution_crack_widths``) are merged into one node, so the
        mosaic is to be measured at ``r_min`` = that length in the mosaic's units;
        ``node_sigma_px`` and ``node_sigma`` (in the mosaic's units): the refined
        nodes' localisation error per axis, told by how far each node's fitted crack
        lines miss it (NaN for the fast preset, which does not refine);
        ``confidence`` (:func:`~crackvision.image.confidence.photo_confidence`) and
        ``untraced_evidence``, (K, 2) points (x, y) in the mosaic's units: the line
        evidence the network does not trace (none for packings and the fast preset).

    Raises
    ------
    InputFileError, NoInteriorCellsError, ParameterError

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> from crackvision.render import render_mosaic
    >>> img, truth = render_mosaic(hexagon_lattice(domain=(0, 0, 160, 140), side=16.0), crack_width=3)
    >>> m, info = extract_mosaic(img)
    >>> sorted(set(m.cell_sizes[m.interior].tolist())), info["polarity"], info["image_size"]
    ([6], 'dark', [160, 140])
    """
    _check_options(preset=preset, cracks=cracks, network=network, scene=scene)
    factor, units = parse_scale(scale)
    cfg = PRESETS[preset]
    seconds = {}
    t0 = time.perf_counter()
    im = _loaded(image, preset=preset, roi=roi, max_pixels=max_pixels)
    H, W = im.grey.shape
    FW, FH = im.file_size
    seconds["load"] = time.perf_counter() - t0
    t = time.perf_counter()
    polarity_note, trial, pilot_support = None, None, None
    pilot = _pilot(im, cfg["pilot"])
    if cracks == "auto":
        cracks, polarity_note, trials, pilot_support = _choose_polarity(im, pilot)
        trial = trials.get(cracks)
    packing_note, regularity = _scene_choice(scene, pilot, cracks, trial)
    if packing_note.startswith("packing"):
        seconds["pilot"] = time.perf_counter() - t
        return _extract_packing(im, cfg, factor, units, seconds, packing_note, preset, regularity)
    s, why, fine_crack = _working_scale(im, cracks, cfg, pilot, trial)
    if s >= 1.0:
        fine_crack = None   # at full resolution the mask measures the cracks as they are
    if s < 1.0:
        g, roi_w = _resize(im, s)
    else:
        g, roi_w = im.grey, im.roi
    seconds["pilot"] = time.perf_counter() - t  # polarity trial and working-scale pilot
    try:
        cm, evidence, part = _segment(g, roi_w, cracks=cracks, bridge=cfg["bridge"], seconds=seconds)
    except (InputFileError, NoInteriorCellsError) as exc:
        if str(exc).startswith(im.source):
            raise
        raise type(exc)(f"{im.source}: {exc}") from None
    t = time.perf_counter()
    hs, ws = g.shape
    sx, sy = FW / ws, FH / hs
    # junctions closer than the merge width are one node: the resolution of this photo's mosaic
    merge_width = cm.crack_width if fine_crack is None else fine_crack * s
    build = functools.partial(mosaic_from_labels, crack_width=cm.crack_width, refine=cfg["refine"],
                              scale=(sx * factor, sy * factor), units=units, roi_used=roi_w is not None, grey=cm.dark,
                              merge_width=merge_width, fit_cache=EdgeFitCache())   # rebuilds refit changed edges only
    mosaic, ginfo = build(part.labels)
    seconds["graph"] = time.perf_counter() - t
    t = time.perf_counter()
    mosaic, ginfo, network, net_stages, net_report, coverage, untraced = _network_stage(
        mosaic, ginfo, build, cm, evidence, roi_w, scale=(sx * factor, sy * factor), network=network)
    seconds["network"] = time.perf_counter() - t
    _require_interior(mosaic, im.source)
    if polarity_note is not None:
        cm.stages["polarity"] = polarity_note
    stages = {"scene": packing_note, "working_scale": why, **cm.stages, **part.stages,
              **net_stages, **_graph_stages(ginfo, refine=cfg["refine"])}
    info = {
        "source": im.source,
        "preset": preset,
        "scene": "cracks",
        "polarity": cm.polarity,
        # thin cracks are measured best at full resolution, when that was done
        "crack_width_px": float(cm.crack_width * sx if fine_crack is None else fine_crack * FW / W),
        "cell_size_px": float(part.cell_size * sx),
        "resolution_px": float(merge_width * sx),
        "node_sigma_px": float(ginfo.node_sigma * sx),
        "image_size": [int(FW), int(FH)],
        "working_scale": float(1.0 / sx),
        "scale": factor,
        "units": units,
        "roi": im.roi is not None,
        "stages": stages,
        "seconds": {k: round(v, 4) for k, v in seconds.items()},
    }
    info["crack_network"] = network
    info["generations"] = net_report
    info["untraced_evidence"] = untraced
    # without the ridge stage (fast), the evidence is the pilot's: how much of the
    # thresholded crack lies near line evidence
    share = _evidence_share(mosaic, network, evidence) if evidence is not None else pilot_support
    _finish_info(info, mosaic, evidence_share=share, cnr=contrast_to_noise(cm.dark, cm.mask, roi_w), coverage=coverage)
    return mosaic, info


def _check_options(*, preset, cracks, network, scene) -> None:
    """ParameterError for a preset, crack polarity, network or scene option that is not one of the choices."""
    if preset not in PRESETS:
        raise ParameterError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    if cracks not in ("auto", "dark", "light"):
        raise ParameterError(f"cracks must be 'auto', 'dark' or 'light', got {cracks!r}")
    _network_option(network)
    if scene not in SCENES:
        raise ParameterError(f"scene must be one of {', '.join(SCENES)}, got {scene!r}")


def _loaded(image, *, preset, roi, max_pixels) -> LoadedImage:
    """The photo loaded (or as given), with the region of interest `roi` combined with its own."""
    if isinstance(image, LoadedImage):
        im = image
    else:
        # the fast preset reads large photos at half size (it works below 2 MP anyway)
        reduce = 2 if preset == "fast" and roi is None and _header_pixels(image) > 4 * PRESETS[preset]["max_pixels"] else 1
        im = load_image(image, max_pixels=max_pixels, reduce=reduce)
    user_roi = load_roi(roi, im.grey.shape)
    if user_roi is not None:
        combined = user_roi if im.roi is None else (user_roi & im.roi)
        im = LoadedImage(im.grey, combined, im.source, im.mode, im.full_size)
    if im.roi is not None and not im.roi.any():
        raise InputFileError(f"{im.source}: the region of interest is empty (fully transparent or blank mask)")
    return im


def _segment(g, roi_w, *, cracks, bridge, seconds):
    """The crack mask of the working image `g`, the ridge evidence (with `bridge`) and the cell partition.

    Adds the times of the stages to `seconds`.
    """
    t = time.perf_counter()
    cm = crack_mask(g, cracks=cracks, roi=roi_w)
    seconds["mask"] = time.perf_counter() - t
    t = time.perf_counter()
    evidence = None
    if bridge:
        t_r = time.perf_counter()
        ridge = ridge_response(cm.dark, cm.crack_width, contrast=crack_contrast(cm.dark, cm.mask, roi_w),
                               roi=roi_w)
        mask, evidence, note = _with_ridge_evidence(cm, ridge, roi_w)
        # straight joint sets: each joint's whole line, across the texture that breaks it
        joints = joint_sets(ridge, mask, cm.crack_width, roi_w, threshold_support=evidence.threshold_support)
        if joints.is_joints and evidence.threshold_support >= 0.5:
            # joint sets whose threshold read texture too: the line evidence alone, as over texture
            mask, evidence, note = _with_ridge_evidence(cm, ridge, roi_w, over_texture=True)
            joints = joint_sets(ridge, mask, cm.crack_width, roi_w, threshold_support=evidence.threshold_support)
        if joints.is_joints:
            # a joint's line is evidence of its crack where lichen hides it: its edges are not texture
            on_line = cv2.dilate(joints.lines.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
            line = dataclasses.replace(evidence.line, strength=np.where(on_line, np.maximum(evidence.line.strength, 1.0),
                                                                        evidence.line.strength).astype(np.float32))
            evidence = dataclasses.replace(evidence, line=line)
        cm = dataclasses.replace(cm, mask=mask | joints.lines,
                                 stages={**cm.stages, "ridge": note, "joints": joints.note()})
        seconds["ridge"] = time.perf_counter() - t_r
    part = partition_cells(cm.mask, crack_width=cm.crack_width, roi=roi_w, bridge=bridge,
                           ridge=None if evidence is None else evidence.gap_strength,
                           support=None if evidence is None else evidence.gap_support)
    if not bridge:
        part.stages["bridge_gaps"] = "skipped: fast preset (the closing alone joins gaps up to ~1.5 w)"
    seconds["cells"] = time.perf_counter() - t
    return cm, evidence, part


def _graph_stages(ginfo, *, refine: bool) -> dict:
    """The stage notes of the image graph stage: junctions merged, nodes refined and pulled back."""
    return {"merge_junctions": (f"run (merged {ginfo.n_nodes_merged} close junction pairs < w)"
                                if ginfo.n_nodes_merged else "skipped: no junctions closer than w"),
            "refine": (f"run ({ginfo.n_nodes_refined} nodes moved to line-fit intersections"
                       + (f"; {ginfo.n_nodes_untangled} nodes pulled back, where their cells crossed themselves or did "
                          "not tile the frame)"
                          if ginfo.n_nodes_untangled else ")")
                       if refine else "skipped: fast preset")}


def _require_interior(mosaic, source: str) -> None:
    """NoInteriorCellsError naming `source` when no cell of the mosaic is interior."""
    if not mosaic.interior.any():
        raise NoInteriorCellsError(
            f"{source}: no interior cell (every cell touches the image border or the ROI edge); "
            "use a photo that shows several whole cells")


def _finish_info(info: dict, mosaic, *, evidence_share, cnr, lattice_share=None, regularity=None,
                 coverage=None) -> None:
    """Add the resolution, the near-limit share and the confidence (contrast-to-noise `cnr`) to a photo's report."""
    info["resolution_crack_widths"] = info["resolution_px"] / info["crack_width_px"]
    info["r_min"] = info["resolution_px"] * info["scale"]
    info["node_sigma"] = info["node_sigma_px"] * info["scale"]
    info["near_limit_fraction"] = near_limit_fraction(mosaic, info["crack_width_px"] * info["scale"])
    info["confidence"] = photo_confidence(mosaic, evidence_share=evidence_share, contrast_to_noise=cnr,
                                          near_limit_fraction=info["near_limit_fraction"], lattice_share=lattice_share,
                                          packing_regularity=regularity, coverage=coverage)


def _evidence_share(mosaic, network, evidence) -> float | None:
    """Share of the inner crack length (edges long enough to judge) whose line evidence reaches clear cracks'."""
    if evidence is None:
        return None
    inner = (network.edge_cells >= 0).all(axis=1) & np.isfinite(network.ridge)
    length = np.asarray(mosaic.edge_lengths)
    total = float(length[inner].sum())
    if total <= 0:
        return None
    return float(length[inner & (network.ridge >= evidence.edge_clear)].sum() / total)


def near_limit_fraction(mosaic, crack_width: float) -> float:
    """Share of interior cells whose inscribed circle is less than 3.5 crack widths across.

    Cells narrower than about 2.5 crack widths are not resolved (their ground holds no
    disk 1.5 w across, and the gap closing fills it), so a photo with many measured cells
    just above that width has probably lost some just below it: its cell count is then
    low and λ high (docs/image.md, "Resolution limit").

    Parameters
    ----------
    mosaic : Mosaic
    crack_width : float
        In the mosaic's units.

    Examples
    --------
    >>> from crackvision.synth import brick_wall
    >>> near_limit_fraction(brick_wall(6, 6, width=64, height=12), 4.0)   # bricks 12 = 3 w high
    1.0
    >>> near_limit_fraction(brick_wall(6, 6, width=64, height=32), 4.0)
    0.0
    """
    import shapely

    inside = np.flatnonzero(mosaic.interior)
    if len(inside) == 0 or not crack_width > 0:
        return 0.0
    limit = NEAR_LIMIT_WIDTHS * crack_width
    # a convex cell's inscribed radius is at least area / perimeter: cells with 2A/P above
    # the limit are wider than it, and only the others need their inscribed circle
    area, perim = mosaic.cell_areas[inside], mosaic.cell_perimeters[inside]
    cand = inside[2.0 * area / np.maximum(perim, 1e-300) < limit]
    if len(cand) == 0:
        return 0.0
    radius = shapely.length(shapely.maximum_inscribed_circle(mosaic.to_polygons()[cand], 0.1 * crack_width))
    return float(np.sum(2.0 * radius < limit) / len(inside))
