"""Topology changes of a mosaic: the T2 event (a vanishing cell) and its replay.

A T2 event removes a cell that shrinks to nothing: its nodes merge into one
node and its neighbours close over the place it held. The merged node is at
the cell's area centroid for a cell inside the domain, and on the domain
boundary for a cell that touches it (at the domain vertex the cell holds, or
at the mean of its boundary nodes on one straight side), so that the cells
still tile the same domain. A neighbour left with only two nodes (a triangle
that shared an edge with the removed cell) is removed with it: its two sides
have become one edge.

:func:`absorb_cell` removes a cell by joining it to a neighbour instead (the
crack between them closes), for a long thin cell whose many nodes would merge
into one node of many springs.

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

__all__ = ["TopologyEvent", "merge_cell", "absorb_cell", "t2_point", "replay"]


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
    kind : {"T2", "absorb"}
        ``"T2"``: the cell's nodes merged at `point` (:func:`merge_cell`);
        ``"absorb"``: the cell joined its neighbour (:func:`absorb_cell`;
        `point` is then the cell's centroid, for the record).
    """

    cycle: int
    cell: int
    point: tuple
    removed: int = 1
    kind: str = "T2"

    def to_dict(self) -> dict:
        return {"cycle": int(self.cycle), "cell": int(self.cell), "point": [float(self.point[0]),
                                                                            float(self.point[1])],
                "removed": int(self.removed), "kind": self.kind}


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
    The middle square of a 3 x 3 block vanishes; its eight neighbours meet at
    its centroid and the block's area is unchanged:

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


def absorb_cell(mosaic: Mosaic, cell: int) -> tuple[Mosaic, int]:
    """Remove `cell` by joining it to the neighbour it shares the longest boundary with.

    The crack between them closes: the shared edges and the nodes only they
    held are dropped, and the two rings become one. Unlike :func:`merge_cell`
    no node gains edges, so a long thin cell with many nodes can vanish without
    making a node of many springs.

    Returns
    -------
    mosaic : Mosaic
        The joined cell in the neighbour's place, the other cells in their order,
        unused nodes dropped (the others in their order). The joined cell is
        interior only if both were.
    removed : int
        1.

    Raises
    ------
    MosaicError
        If the cell has no neighbour, or shares with it more than one stretch
        of boundary (the union would have a hole).

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(3, 1)
    >>> after, _ = absorb_cell(m, 1)
    >>> after.n_cells, sorted(after.cell_areas.tolist()), after.n_nodes  # the shared edge's ends stay, straight
    (2, [1.0, 2.0], 8)
    >>> after.validate() is after
    True
    """
    F = mosaic.n_cells
    if not 0 <= int(cell) < F:
        raise MosaicError(f"cell {cell} is not a cell of the mosaic (0..{F - 1})")
    cell = int(cell)
    ec = mosaic.edge_cells
    lengths = mosaic.edge_lengths
    shared: dict[int, float] = {}
    for e in np.flatnonzero((ec == cell).any(axis=1)):
        other = int(ec[e, 1] if ec[e, 0] == cell else ec[e, 0])
        if other >= 0:
            shared[other] = shared.get(other, 0.0) + float(lengths[e])
    if not shared:
        raise MosaicError(f"cell {cell} has no neighbouring cell to join")
    g = max(shared, key=lambda k: (shared[k], -k))
    rf, rg = list(mosaic.cell(cell)), list(mosaic.cell(g))
    in_g = set(rg)
    # f's ring, rotated to start just after its stretch shared with g: f's own part, then g's
    n = len(rf)
    is_shared = [rf[i] in in_g and rf[(i + 1) % n] in in_g and _has_edge(rg, rf[(i + 1) % n], rf[i])
                 for i in range(n)]
    if sum(1 for i in range(n) if is_shared[i] and not is_shared[i - 1]) != 1:
        raise MosaicError(f"cell {cell} shares more than one stretch of boundary with cell {g}")
    last = next(i for i in range(n) if is_shared[i] and not is_shared[(i + 1) % n])
    start = (last + 1) % n          # rf[start] is the end of the shared stretch
    own_f = []
    i = start
    while True:
        own_f.append(rf[i])
        if is_shared[i]:
            break
        i = (i + 1) % n
    # own_f runs from the stretch's end to its start along f; g continues from the start to the end
    a, b = own_f[-1], own_f[0]
    m = len(rg)
    j = rg.index(a)
    own_g = []
    while rg[j] != b:
        j = (j + 1) % m
        own_g.append(rg[j])
    ring = own_f + own_g[:-1]
    rings, keep = [], []
    for f in range(F):
        if f == cell:
            continue
        rings.append(np.asarray(ring) if f == g else mosaic.cell(f))
        keep.append(f)
    interior = np.asarray(mosaic.interior)[keep].copy()
    interior[keep.index(g)] = bool(mosaic.interior[g] and mosaic.interior[cell])
    used = np.zeros(mosaic.n_nodes, bool)
    for r in rings:
        used[r] = True
    index = np.cumsum(used) - 1
    cell_nodes = index[np.concatenate(rings)]
    offsets = np.r_[0, np.cumsum([len(r) for r in rings])]
    out = Mosaic(mosaic.nodes[used], cell_nodes, offsets, domain=mosaic.domain, units=mosaic.units,
                 interior=interior)
    return out, 1


def _has_edge(ring: list, u: int, v: int) -> bool:
    """Whether the ring goes from node u straight to node v."""
    k = len(ring)
    return any(ring[i] == u and ring[(i + 1) % k] == v for i in range(k))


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
                              removed=int(e.get("removed", 1)), kind=str(e.get("kind", "T2")))
        if e.kind == "absorb":
            m, _ = absorb_cell(m, e.cell)
        elif e.kind == "T2":
            m, _ = merge_cell(m, e.cell, e.point)
        else:
            raise MosaicError(f"unknown topology event {e.kind!r} (T2 or absorb)")
    return m
