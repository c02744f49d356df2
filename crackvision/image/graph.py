"""From the cell labels to the Mosaic: the image graph stage, assembled from its rooms.

- :mod:`crackvision.image.junctions`: label topology, junction nodes and the ring
  of each cell (:func:`~crackvision.image.junctions.label_graph`);
- :mod:`crackvision.image.refine`: sub-pixel refinement of the nodes by line fits
  (:func:`~crackvision.image.refine.refine_nodes`);
- :mod:`crackvision.image.repair`: rings made valid again after refinement
  (:func:`~crackvision.image.repair.repair_refined`);
- here: the Mosaic of the rings (oriented by :func:`crackvision.planar.clean_flat_rings`),
  and the nodes whose refined positions keep the cells from tiling the frame put back
  at their pixel positions.

Without refinement, close junctions are merged on the pixel corners (within the
merge width, no chaining); with refinement the decision is taken after it, on the
sub-pixel positions: every edge then shorter than the merge width is contracted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from ..mosaic import Mosaic
from ..planar import clean_flat_rings
from .junctions import Rings, corner_xy, junction_corners, label_graph, label_sides
from .refine import EdgeFitCache, refine_nodes
from .repair import repair_refined
from .skeleton import labels_touching_zero

__all__ = ["corner_xy", "junction_corners", "label_sides", "mosaic_from_labels", "GraphInfo"]


@dataclass
class GraphInfo:
    """What the image graph stage did: counts, the label image and the label of each cell."""

    n_junction_corners: int = 0
    n_nodes_merged: int = 0
    n_cells_absorbed: int = 0
    n_rings_traced: int = 0
    n_nodes_refined: int = 0
    n_nodes_untangled: int = 0
    node_sigma: float = float("nan")        # the refined nodes' localisation error per axis, pixels (NaN: untold)
    stages: dict = field(default_factory=dict)
    labels: np.ndarray | None = None        # the label image the mosaic was built from (after absorptions)
    cell_labels: np.ndarray | None = None   # (F,) the label of each cell of the mosaic
    sides: tuple | None = None              # label_sides(labels) when the refinement computed it, for the tracing


def _assemble(pos, labels, rings: Rings, *, scale, roi_used, units):
    """The Mosaic of the rings at node positions `pos` (pixels): rings oriented, unused nodes dropped.

    Returns the mosaic, which rings were kept, and which of `pos` it uses.
    """
    H, W = labels.shape
    # cells touching label 0 (the frame or the ROI edge) are not interior
    interior = ~labels_touching_zero(labels, int(labels.max()) + 1)[rings.cell]
    flat, offsets, good = clean_flat_rings(pos, rings.nodes, rings.sizes, return_kept=True)
    used = np.zeros(len(pos), bool)
    used[flat] = True
    remap = np.cumsum(used) - 1
    sxy = np.broadcast_to(np.asarray(scale, dtype=np.float64), (2,))
    nodes = pos[used] * sxy
    cell_nodes = remap[flat]
    if roi_used:
        sizes = np.diff(offsets)
        polys = shapely.polygons(shapely.linearrings(nodes[cell_nodes], indices=np.repeat(np.arange(len(sizes)), sizes)))
        union = shapely.union_all(shapely.make_valid(polys))
        if not isinstance(union, Polygon):
            parts = [p for p in shapely.get_parts(union) if isinstance(p, Polygon)]
            union = max(parts, key=lambda p: p.area)
        domain = Polygon(union.exterior)
    else:
        domain = box(0.0, 0.0, W * sxy[0], H * sxy[1])
    mosaic = Mosaic(nodes, cell_nodes, offsets, domain=domain, units=units, interior=interior[good])
    return mosaic, good, used


def _pull_back_broken(pos, pos_px, labels, rings: Rings, *, rounds: int = 4, **assembly):
    """Assemble, putting back at `pos_px` the nodes whose refined positions keep the cells from tiling.

    Refinement moves each node on its own; where the cells it leaves overlap, leave
    gaps or cross (a node pushed past a neighbour's edge, or out of the frame), the
    nodes involved (:meth:`Mosaic.broken_nodes`) go back to their pixel positions,
    which tile the frame; up to `rounds` times. Returns the mosaic, the rings kept,
    the nodes used and how many nodes went back.
    """
    mosaic, good, used = _assemble(pos, labels, rings, **assembly)
    reverted = np.zeros(len(pos), bool)
    for _ in range(rounds):
        bad = np.flatnonzero(used)[mosaic.broken_nodes()]
        bad = bad[np.any(pos[bad] != pos_px[bad], axis=1)]
        if len(bad) == 0:
            break
        pos = pos.copy()
        pos[bad] = pos_px[bad]
        reverted[bad] = True
        mosaic, good, used = _assemble(pos, labels, rings, **assembly)
    return mosaic, good, used, int(reverted.sum())


def mosaic_from_labels(labels: np.ndarray, *, crack_width: float, refine: bool = True, scale=1.0,
                       units: str = "px", roi_used: bool = False, grey: np.ndarray | None = None,
                       merge_width: float | None = None,
                       fit_cache: EdgeFitCache | None = None,
                       wall_photo: np.ndarray | None = None) -> tuple[Mosaic, GraphInfo]:
    """Build the chord-polygon Mosaic of a cell label image.

    Parameters
    ----------
    labels : (H, W) int32
        Cell labels 1..F, 0 outside the region of interest.
    crack_width : float
        Crack width w in pixels of `labels` as the mask shows it (sets the fit
        window, and the merge radius unless `merge_width` is given).
    refine : bool
        Sub-pixel refinement of interior nodes by line fits; close junctions are
        then merged on the refined positions (edges shorter than w contracted)
        instead of on the pixel corners.
    scale : float or (sx, sy)
        Multiply coordinates by this (working scale back to the photo's pixels,
        times units per pixel); two factors when the resized image's aspect ratio
        differs slightly from the photo's.
    units : str
    roi_used : bool
        If true the domain is the union of the cells, else the image box.
    grey : (H, W) float, optional
        The photo with cracks dark, for sub-pixel centre lines in the refinement.
    merge_width : float, optional
        Junctions closer than this (pixels of `labels`) are one; default `crack_width`.
        The pipeline passes the width measured at full resolution when the cracks
        are so thin at the working scale that the mask shows them wider.
    fit_cache : EdgeFitCache, optional
        Shared by the builds of one photo's label images: the refinement fits again
        only the edges that changed since an earlier build (the result is the same).
    wall_photo : (H, W) float, optional
        The photo of a packing of walled cells (walls light or dark; instead of
        `grey`): the refinement fits one line per straight wall to the wall's centre
        (:func:`~crackvision.image.refine.refine_nodes`).

    Returns
    -------
    mosaic : Mosaic
        Cells touching label 0 (the ROI edge or the frame) are not interior.
    info : GraphInfo

    Raises
    ------
    NoInteriorCellsError
        If no cell has three or more junctions.

    Examples
    --------
    >>> lab = np.ones((40, 40), np.int32); lab[:, 20:] = 2; lab[20:, :] = 3
    >>> m, _ = mosaic_from_labels(lab, crack_width=2.0)
    >>> m.n_cells, sorted(m.cell_areas.tolist())
    (3, [400.0, 400.0, 800.0])
    """
    labels = np.ascontiguousarray(labels, dtype=np.int32)
    w = float(crack_width)
    wm = w if merge_width is None else float(merge_width)
    g = label_graph(labels, merge_radius=0.0 if refine else wm)
    info = GraphInfo(n_junction_corners=g.n_junction_corners, n_nodes_merged=g.n_nodes_merged,
                     n_cells_absorbed=g.n_cells_absorbed, n_rings_traced=g.n_rings_traced)
    assembly = dict(scale=scale, roi_used=roi_used, units=units)
    if refine:
        kind = g.node_kind
        info.sides = label_sides(g.labels)
        pos, info.n_nodes_refined, info.node_sigma = refine_nodes(
            g.pos, g.rings, g.node_sets, g.labels, crack_width=w, movable=kind == 0, grey=grey, cache=fit_cache,
            sides=info.sides, wall_photo=wall_photo)
        rings, pos, pos_px, n_merged, info.n_nodes_untangled = repair_refined(pos, g.pos, g.rings, kind, limit=wm)
        info.n_nodes_merged += n_merged
        mosaic, good, _, n_back = _pull_back_broken(pos, pos_px, g.labels, rings, **assembly)
        info.n_nodes_untangled += n_back
    else:
        rings = g.rings
        mosaic, good, _ = _assemble(g.pos, g.labels, rings, **assembly)
    info.labels = g.labels
    info.cell_labels = np.asarray(rings.cell)[good]
    return mosaic, info
