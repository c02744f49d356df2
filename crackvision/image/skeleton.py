"""From the crack mask to the cells and their shared boundaries (the skeleton).

The cells are the regions the crack network separates: the connected components
of the ground after small gaps in the cracks are closed (ground the closing filled
at the tip of a wedge goes back to its cell). Every crack pixel is then
given to the nearest cell, so the cell labels tile the region of interest and the
lines where two labels meet are the medial axis of the cracks, a one-pixel
skeleton. Dead-end cracks (spurs) separate nothing, so they make no cell and no
boundary, and no node later.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import NoInteriorCellsError

# A cell must hold a disk this many crack widths across (its inscribed radius >= this * w / 2).
INSCRIBED_WIDTHS = 1.5
# A region smaller than 1 % of the median cell is a cell if it holds a disk this many crack widths across.
COMPACT_WIDTHS = 2.0
# The closing's disk radius, in crack widths.
CLOSE_WIDTHS = 0.75

__all__ = ["CellPartition", "partition_cells", "count_closed_cells", "labels_touching_zero"]


@dataclass
class CellPartition:
    """Result of :func:`partition_cells`.

    Attributes
    ----------
    labels : (H, W) int32
        Cell label of every pixel, 1..n_cells; 0 outside the region of interest.
    n_cells : int
    cell_size : float
        Square root of the median cell area, pixels.
    stages : dict
    ground_areas : (n_cells,) float
        Pixels of each cell's own ground (before the cracks are shared out).
    """

    labels: np.ndarray
    n_cells: int
    cell_size: float
    stages: dict = field(default_factory=dict)
    ground_areas: np.ndarray | None = None


def partition_cells(mask: np.ndarray, *, crack_width: float, roi: np.ndarray | None = None,
                    bridge: bool = True, ridge: np.ndarray | None = None,
                    cell_size: float | None = None, support: float | None = None) -> CellPartition:
    """Label the cells separated by a crack mask and give every pixel to one.

    Gaps in the cracks up to about 1.5 crack widths are closed by a morphological
    closing with a disk of radius 3w/4; ground components smaller than
    max(w², 1 % of the median component) unless they hold a disk 2 w across (a
    small compact cell), or that hold no disk 1.5 w across (tested for regions
    smaller than 16 such disks), are not cells (islands in wide cracks and
    junctions, noise) and are absorbed by their neighbours. Ground the closing filled that the unclosed ground joins to
    one cell alone (the tip of an acute wedge, a rounded corner) goes back to that
    cell; ground that joins two cells through a gap in a crack is shared out with
    the cracks.

    Parameters
    ----------
    mask : (H, W) bool
        Crack pixels.
    crack_width : float
        Measured crack width w, pixels.
    roi : (H, W) bool, optional
    bridge : bool
        Join dead-end cracks to the network first: along supported minimum-cost paths
        through `ridge` when it is given (:func:`~crackvision.image.gaps.join_dead_ends`),
        else by straight strokes to the crack ahead (:func:`~crackvision.image.mask.bridge_gaps`).
    ridge : (H, W) float, optional
        Ridge strength (:func:`~crackvision.image.ridge.ridge_response`).
    cell_size : float, optional
        Typical cell size in pixels, for the reach of the joins (default: the square
        root of the median ground region between the cracks as they are).
    support : float, optional
        The `ridge` value above which a pixel is crack evidence (default: its texture level).

    Returns
    -------
    CellPartition

    Raises
    ------
    NoInteriorCellsError
        If the cracks enclose no cell.

    Examples
    --------
    >>> m = np.zeros((50, 50), bool); m[24:27, :] = True; m[:, 24:27] = True
    >>> p = partition_cells(m, crack_width=3.0)
    >>> p.n_cells, int((p.labels == 0).sum())
    (4, 0)
    """
    stages: dict[str, str] = {}
    w = float(crack_width)
    r = max(0, int(round(CLOSE_WIDTHS * w)))
    if bridge:
        mask, stages["bridge_gaps"] = _bridged(mask, w, ridge=ridge, support=support, cell_size=cell_size, roi=roi)
    m, stages["close_gaps"] = _closed(mask, r)
    ground = m == 0
    if roi is not None:
        ground &= roi
    _, lab, stats, _ = cv2.connectedComponentsWithStats(ground.astype(np.uint8), connectivity=4)
    areas = stats[1:, cv2.CC_STAT_AREA].astype(np.float64)
    if len(areas) == 0:
        raise NoInteriorCellsError("the cracks enclose no cell: no closed polygon was found in the image")
    H, W = mask.shape
    x, y = stats[1:, cv2.CC_STAT_LEFT], stats[1:, cv2.CC_STAT_TOP]
    at_frame = (x == 0) | (y == 0) | (x + stats[1:, cv2.CC_STAT_WIDTH] == W) | (y + stats[1:, cv2.CC_STAT_HEIGHT] == H)
    med = float(np.median(areas)) if len(areas) else 0.0
    min_area = max(w * w, 0.01 * med)
    # a cell must hold a disk as wide as a crack: smaller blobs are islands in wide cracks and
    # junctions, or texture, not cells the photo resolves
    resolved = areas >= min_area
    # only small regions can fail the disk test (a region of 16 disk areas or more is kept), and
    # a region below 1 % of the median is still a cell if it holds a disk 2 w across (a small
    # compact cell, not a fragment of a thin strip or an island): look at those regions alone
    radius = INSCRIBED_WIDTHS * w / 2
    small = np.flatnonzero(resolved & (areas < 16 * np.pi * radius**2))
    tiny = np.flatnonzero(~resolved & (areas >= np.pi * w * w))   # could hold a disk 2 w across
    if len(small) or len(tiny):
        depth = cv2.distanceTransform(ground.astype(np.uint8), cv2.DIST_L2, 5)
        inscribed = _deepest(depth, lab, stats, np.concatenate([small, tiny]) + 1)
        resolved[small] = inscribed[small + 1] >= radius
        resolved[tiny] = inscribed[tiny + 1] >= COMPACT_WIDTHS * w / 2
    # regions cut by the frame may be thin slivers of real cells; keep them unless tiny
    keep = np.concatenate([[False], resolved | (at_frame & (areas >= 2 * w))])
    new_id = np.cumsum(keep).astype(np.int32)
    new_id[~keep] = 0
    cells = new_id[lab]
    n_cells = int(keep.sum())
    dropped = len(areas) - n_cells
    stages["small_regions"] = (f"run (absorbed {dropped} regions < {min_area:.0f} px or holding no disk "
                               f"{INSCRIBED_WIDTHS:g} crack widths across)" if dropped
                               else "skipped: none below the cell-size floor")
    if r >= 1:
        cells = _wedge_tips_returned(cells, n_cells, mask, m, roi)
    # give every other pixel to the nearest cell (approximate Euclidean, 5x5 mask)
    src = (cells == 0).astype(np.uint8)
    _, nearest = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    seeds = np.concatenate([[0], cells.ravel()[np.flatnonzero(src.ravel() == 0)]]).astype(np.int32)
    labels = seeds[nearest]
    if roi is not None:
        labels[~roi] = 0
    cell_areas = np.bincount(labels.ravel(), minlength=n_cells + 1)[1:]
    cell_areas = cell_areas[cell_areas > 0]
    if len(cell_areas) == 0:
        raise NoInteriorCellsError("the cracks enclose no cell inside the region of interest")
    ground_areas = areas[keep[1:]]
    return CellPartition(labels, n_cells, float(np.sqrt(np.median(cell_areas))), stages, ground_areas)


def _deepest(depth: np.ndarray, lab: np.ndarray, stats: np.ndarray, regions: np.ndarray) -> np.ndarray:
    """(n,) the largest `depth` inside each of the labelled `regions` (0 elsewhere), each read on its bounding box."""
    inscribed = np.zeros(len(stats))
    for k in np.unique(regions).tolist():
        x, y, wd, ht = stats[k, :4]
        box = lab[y:y + ht, x:x + wd] == k
        inscribed[k] = max(0.0, float(depth[y:y + ht, x:x + wd][box].max()))
    return inscribed


def _bridged(mask, w, *, ridge, support, cell_size, roi) -> tuple[np.ndarray, str]:
    """The mask with crack ends bridged to the crack ahead (and, with `ridge`, dead ends joined), and the note."""
    from .mask import bridge_gaps

    if ridge is not None:
        from .gaps import join_dead_ends

        if cell_size is None:
            cell_size = _ground_cell_size(mask, w, roi)
        mask, n_bridges = bridge_gaps(mask, w)
        joins = join_dead_ends(mask, ridge, w, cell_size=cell_size, roi=roi, support=support)
        return joins.mask, (f"run (joined {n_bridges} crack ends to the crack ahead across gaps up to ~2.5 w, "
                            f"then {len(joins.paths)} of {joins.n_ends} dead ends along "
                            f"minimum-cost paths of crack evidence, reach {joins.reach:.0f} px; "
                            f"support above evidence {joins.support:.2f})")
    mask, n_bridges = bridge_gaps(mask, w)
    return mask, (f"run (joined {n_bridges} crack ends to the crack ahead: gaps up to ~2.5 w)"
                  if n_bridges else "skipped: no crack end points at another crack")


def _closed(mask, r: int) -> tuple[np.ndarray, str]:
    """The mask (uint8) closed by a disk of radius `r` px, and the note."""
    m = mask.astype(np.uint8)
    if r < 1:
        return m, "skipped: cracks thinner than 2 px"
    # closing joins crack ends up to ~2r apart; padding with ground first keeps
    # thin cells along the frame from being filled
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    pad = r + 1
    mp = cv2.copyMakeBorder(m, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
    m = cv2.morphologyEx(mp, cv2.MORPH_CLOSE, kernel)[pad:-pad, pad:-pad]
    return m, f"run (closing by a disk of radius {r} px = 3w/4: gaps up to ~1.5 w closed)"


def _wedge_tips_returned(cells, n_cells: int, mask, closed, roi) -> np.ndarray:
    """The cells with the wedge tips the closing filled given back to the one cell they belong to.

    The closing also fills the tip of every acute wedge of ground (back to where the
    wedge is 1.5 w wide); ground it filled that unclosed ground joins to one cell alone
    is that cell's, so the boundaries follow the cracks to the tip (ground that joins
    two cells through a gap in a crack stays shared out).
    """
    ground0 = mask == 0
    if roi is not None:
        ground0 &= roi
    n0, lab0 = cv2.connectedComponents(ground0.astype(np.uint8), connectivity=4)
    # each cell lies in one unclosed component, so plain assignment maps cell -> component
    sel = cells > 0
    comp = np.zeros(n_cells + 1, np.int64)
    comp[cells[sel]] = lab0[sel]
    single = np.bincount(comp[1:], minlength=n0) == 1
    comp_cell = np.zeros(n0, np.int32)
    own = np.flatnonzero(single[comp[1:]]) + 1
    comp_cell[comp[own]] = own
    comp_cell[0] = 0
    filled = ground0 & (closed > 0)
    cells = cells.copy()
    cells[filled] = comp_cell[lab0[filled]]
    return cells


def _ground_cell_size(mask: np.ndarray, w: float, roi: np.ndarray | None) -> float:
    """Square root of the area-weighted median ground region between the cracks, at most 50 w.

    Weighting by area (the region a typical ground pixel lies in) keeps the many
    islands of a textured or broken mask from making the cells look small; cells
    merged by gaps make them look large, hence the cap.
    """
    ground = ~mask if roi is None else (~mask & roi)
    _, _, stats, _ = cv2.connectedComponentsWithStats(ground.astype(np.uint8), connectivity=4)
    areas = np.sort(stats[1:, cv2.CC_STAT_AREA].astype(np.float64))
    if len(areas) == 0:
        return 50.0 * w
    c = np.cumsum(areas)
    return float(min(np.sqrt(areas[np.searchsorted(c, 0.5 * c[-1])]), 50.0 * w))


def labels_touching_zero(labels: np.ndarray, n_labels: int) -> np.ndarray:
    """(n_labels,) bool: the labels with a pixel 4-adjacent to label 0 or to the image's frame.

    Examples
    --------
    >>> lab = np.array([[1, 1, 2, 2], [1, 3, 3, 2], [1, 3, 3, 2], [0, 1, 2, 2]])
    >>> labels_touching_zero(lab, 4).tolist()
    [True, True, True, False]
    """
    lp = np.pad(labels, 1)
    near0 = (lp[1:-1, :-2] == 0) | (lp[1:-1, 2:] == 0) | (lp[:-2, 1:-1] == 0) | (lp[2:, 1:-1] == 0)
    touching = np.zeros(n_labels, bool)
    touching[labels[near0]] = True
    return touching


def count_closed_cells(part: CellPartition) -> tuple[int, float]:
    """Cells that touch neither the frame nor the outside of the ROI: their number and ground area (pixels)."""
    closed = ~labels_touching_zero(part.labels, part.n_cells + 1)[1:]
    area = float(part.ground_areas[closed].sum()) if part.ground_areas is not None else float("nan")
    return int(closed.sum()), area
