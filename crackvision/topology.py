"""Topology changes of a mosaic: the T2 event (a vanishing cell) and its replay.

A T2 event removes a cell that shrinks to nothing: its nodes merge into one
node and its neighbours close over the place it held. The merged node is at
the cell's area centroid for a cell inside the domain, and on the domain
boundary for a cell that touches it (at the domain vertex the cell holds, or
at the mean of its boundary nodes on one straight side), so that the cells
still tile the same domain. A neighbour left with only two nodes (a triangle
that shared an edge with the removed cell) is removed with it: its two sides
have become one edge.

The simulator (:mod:`sim.run`) removes a cell this way when a cycle would turn
it inside out, and records each event as a :class:`TopologyEvent`;
:func:`replay` repeats the events on the run's initial mosaic, so that the
mosaic of any recorded cycle can be rebuilt from the node history.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import MosaicError
from .mosaic import SNAP_RTOL, Mosaic

__all__ = ["TopologyEvent", "merge_cell", "t2_point", "replay"]


@dataclass(frozen=True)
class TopologyEvent:
    """One T2 event of a run.

    Attributes
    ----------
    cycle : int
        The cycle at whose start the cell was removed (its positions are those
        of the end of cycle ``cycle - 1``).
    cell : int
        The cell removed, indexed in the mosaic just before the event.
    point : (float, float)
        Where its nodes merged.
    removed : int
        Cells removed in all (the cell, and neighbours left with two nodes).
    """

    cycle: int
    cell: int
    point: tuple
    removed: int = 1

    def to_dict(self) -> dict:
        return {"cycle": int(self.cycle), "cell": int(self.cell), "point": [float(self.point[0]),
                                                                            float(self.point[1])],
                "removed": int(self.removed)}


def _domain_vertices(mosaic: Mosaic) -> np.ndarray:
    """The vertices where the domain boundary turns (points on a straight side are not vertices)."""
    dom = mosaic.domain.simplify(0.0)
    rings = [np.asarray(dom.exterior.coords)[:-1]]
    rings += [np.asarray(r.coords)[:-1] for r in dom.interiors]
    return np.concatenate(rings)[:, :2]


def t2_point(mosaic: Mosaic, cell: int) -> np.ndarray:
    """Where the nodes of `cell` merge in a T2 event.

    The cell's area centroid if it does not touch the domain boundary; the
    domain vertex it holds if it holds one; otherwise the mean of its nodes on
    the boundary when they lie on one straight side, else the boundary node
    nearest to that mean.

    Raises
    ------
    MosaicError
        If the cell holds two or more domain vertices (removing it would remove
        a side of the domain).

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(3, 3)
    >>> t2_point(m, 4).tolist(), t2_point(m, 0).tolist(), t2_point(m, 1).tolist()
    ([1.5, 1.5], [0.0, 0.0], [0.0, 1.5])
    """
    ring = mosaic.cell(cell)
    on = mosaic.node_on_boundary[ring]
    if not on.any():
        return np.array(mosaic.cell_centroids[cell], dtype=float)
    x = mosaic.nodes[ring[on]]
    tol = SNAP_RTOL * np.sqrt(mosaic.domain.area)
    verts = _domain_vertices(mosaic)
    d = np.hypot(*(x[:, None, :] - verts[None]).transpose(2, 0, 1))
    held = np.flatnonzero((d <= tol).any(axis=1))
    if len(held) > 1:
        raise MosaicError(f"cell {cell} holds {len(held)} vertices of the domain; removing it would remove a side "
                          "of the domain")
    if len(held) == 1:
        return np.array(x[held[0]], dtype=float)
    mean = x.mean(axis=0)
    boundary = mosaic.domain.boundary
    import shapely

    if shapely.distance(shapely.points(mean), boundary) <= tol:
        return np.array(mean, dtype=float)
    return np.array(x[np.argmin(np.hypot(*(x - mean).T))], dtype=float)


def merge_cell(mosaic: Mosaic, cell: int, point=None) -> tuple[Mosaic, int]:
    """Remove `cell` by a T2 event: its nodes merge into one node at `point`.

    Parameters
    ----------
    mosaic : Mosaic
    cell : int
    point : (2,) array_like, optional
        Where the nodes merge; :func:`t2_point` by default.

    Returns
    -------
    mosaic : Mosaic
        The cells but `cell` (and neighbours left with two nodes), in their
        order, with the merged node last and the other nodes in their order
        (nodes no cell uses any more are dropped). Interior flags are kept,
        except that a cell that now touches the boundary at the merged node is
        a border cell.
    removed : int
        The number of cells removed.

    Raises
    ------
    MosaicError
        If `cell` is out of range, holds two domain vertices, or a neighbour
        would touch itself at the merged node (it met the cell at two places).

    Examples
    --------
    The middle square of a 3 x 3 block vanishes; its four side neighbours meet
    at its centroid (an X junction) and the block's area is unchanged:

    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(3, 3)
    >>> after, removed = merge_cell(m, 4)
    >>> after.n_cells, removed, after.n_nodes, after.nodes[-1].tolist()
    (8, 1, 13, [1.5, 1.5])
    >>> bool(np.isclose(after.cell_areas.sum(), 9.0))
    True
    """
    F = mosaic.n_cells
    if not 0 <= int(cell) < F:
        raise MosaicError(f"cell {cell} is not a cell of the mosaic (0..{F - 1})")
    cell = int(cell)
    p = t2_point(mosaic, cell) if point is None else np.asarray(point, dtype=float).reshape(2)
    V = mosaic.n_nodes
    merged = np.zeros(V, bool)
    merged[mosaic.cell(cell)] = True
    new_id = V  # provisional index of the merged node
    rings, keep = [], []
    offsets = mosaic.cell_offsets
    flat = np.where(merged[mosaic.cell_nodes], new_id, mosaic.cell_nodes)
    removed = 1
    for f in range(F):
        if f == cell:
            continue
        r = flat[offsets[f]:offsets[f + 1]]
        if (r == new_id).any():
            # drop consecutive repeats (cyclically): the edges the cell shared collapse to the merged node
            r = r[r != np.roll(r, 1)] if len(r) > 1 else r
            if len(r) < 3:
                removed += 1
                continue
            if (r == new_id).sum() > 1:
                raise MosaicError(f"cell {f} met cell {cell} at two places; merging the cell would make cell {f} "
                                  "touch itself")
        rings.append(r)
        keep.append(f)
    if not rings:
        raise MosaicError("removing the cell would leave no cell")
    used = np.zeros(V + 1, bool)
    for r in rings:
        used[r] = True
    used[new_id] = True
    order = np.r_[np.flatnonzero(used[:V]), new_id]
    index = np.full(V + 1, -1, dtype=np.int64)
    index[order] = np.arange(len(order))
    nodes = np.vstack([mosaic.nodes, p[None]])[order]
    sizes = np.array([len(r) for r in rings])
    cell_nodes = index[np.concatenate(rings)]
    cell_offsets = np.r_[0, np.cumsum(sizes)]
    interior = np.asarray(mosaic.interior)[keep].copy()
    tol = SNAP_RTOL * np.sqrt(mosaic.domain.area)
    import shapely

    if shapely.distance(shapely.points(p), mosaic.domain.boundary) <= tol:
        touches = np.array([(r == new_id).any() for r in rings])
        interior &= ~touches
    out = Mosaic(nodes, cell_nodes, cell_offsets, domain=mosaic.domain, units=mosaic.units, interior=interior)
    return out, removed


def replay(initial: Mosaic, events) -> Mosaic:
    """The topology after `events` (:class:`TopologyEvent` or their dicts), applied in order to `initial`.

    Only the topology is meaningful: set the node positions of the cycle with
    :meth:`Mosaic.with_nodes`.

    Raises
    ------
    MosaicError
        If an event does not apply (a cell out of range): the events are not
        those of this mosaic.
    """
    m = initial
    for e in events:
        if isinstance(e, dict):
            e = TopologyEvent(cycle=int(e["cycle"]), cell=int(e["cell"]), point=tuple(e["point"]),
                              removed=int(e.get("removed", 1)))
        m, _ = merge_cell(m, e.cell, e.point)
    return m
