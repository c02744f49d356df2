"""The `Mosaic` type: a planar graph of polygonal cells inside a domain.

A mosaic is stored as a struct of arrays (see ``docs/mosaic.md``):

- ``nodes``: ``(V, 2)`` float64 positions, x = column and y = row for photos;
- ``cell_nodes`` and ``cell_offsets``: the cells as counter-clockwise rings of node
  indices, flat, cell ``f`` being ``cell_nodes[cell_offsets[f]:cell_offsets[f + 1]]``;
- ``domain``: a shapely polygon (the image frame, a region of interest, the
  simulation box) that the cells tile;
- ``units``: the length unit of the coordinates (``"px"`` for photos);
- ``interior``: ``(F,)`` bool, whether a cell's boundary stays clear of the domain
  boundary.

Edges are the straight chords between consecutive nodes of a cell ring and are
derived from the cells. A mosaic is immutable: its arrays are read-only, derived
values are cached, and changes return a new mosaic (:meth:`Mosaic.with_nodes`).
"""

from __future__ import annotations

import numbers
import warnings
from functools import cached_property
from typing import Iterable, Sequence

import numpy as np
import shapely
import shapely.affinity
import shapely.errors
from scipy import sparse
from scipy.sparse import csgraph
from shapely.geometry import Polygon, box

from .errors import MosaicError, NoInteriorCellsError, ParameterError
from .planar import cells_of_graph, clean_rings, insert_hanging_nodes, snap_points

__all__ = ["Mosaic", "as_domain", "check_units", "interior_frame", "MAX_COORDINATE", "MIN_EXTENT"]

# Relative tolerance (times the domain's size) under which two points are one.
SNAP_RTOL = 1e-9
# Coordinates beyond this magnitude are refused: areas (products of two coordinates) and
# distances must stay far from float overflow, and positions keep a resolution below 1e-3.
MAX_COORDINATE = 1e12
# A domain whose size (square root of its area) is below this is refused: areas of its cells
# would underflow.
MIN_EXTENT = 1e-100

# Cached values that depend on the rings alone, not on node positions (shared by with_nodes).
_TOPOLOGY_CACHE = ("cell_sizes", "corner_cell", "ring_next", "ring_prev", "_ring_first", "_edge_index", "edges",
                   "corner_edge", "edge_cells", "node_cell_counts", "cell_adjacency", "_node_graph")


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


def _readonly_csr(m: sparse.csr_matrix) -> sparse.csr_matrix:
    for a in (m.data, m.indices, m.indptr):
        a.flags.writeable = False
    return m


def as_domain(domain) -> Polygon:
    """Return `domain` as a valid shapely polygon.

    Parameters
    ----------
    domain : shapely.Polygon, (K, 2) array_like or (xmin, ymin, xmax, ymax)
        A polygon, the vertices of its outer ring, or the bounds of a box.

    Examples
    --------
    >>> as_domain((0, 0, 2, 1)).area
    2.0
    """
    if isinstance(domain, Polygon):
        poly = domain
    elif isinstance(domain, shapely.Geometry):
        raise MosaicError(f"domain must be a Polygon, got a {domain.geom_type}; give one polygon (its holes are allowed)")
    else:
        arr = _float_array(domain, "domain")
        if arr.shape == (4,):
            if not (arr[2] > arr[0] and arr[3] > arr[1]):
                raise MosaicError(f"domain bounds {tuple(arr)} must satisfy xmin < xmax and ymin < ymax")
            poly = box(*arr)
        elif arr.ndim == 2 and arr.shape[1] == 2 and len(arr) >= 3 and np.isfinite(arr).all():
            poly = Polygon(arr)
        elif arr.ndim == 2 and arr.shape[1] == 2 and len(arr) >= 3:
            raise MosaicError("domain has non-finite coordinates; remove NaN/inf vertices")
        else:
            raise MosaicError(
                "domain must be a shapely Polygon, a (K, 2) ring of vertices or (xmin, ymin, xmax, ymax)"
            )
    if poly.is_empty or not np.isfinite(poly.bounds).all():
        raise MosaicError("domain is empty or not finite: give a polygon of positive area")
    _check_magnitude(np.asarray(poly.bounds).reshape(2, 2), "domain")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # GEOS warns on degenerate input; the reason below says what is wrong
        valid = bool(shapely.is_valid(poly))
        reason = None if valid else shapely.is_valid_reason(poly)
    if not valid:
        raise MosaicError(f"domain polygon is invalid ({reason}); fix or simplify it")
    if not poly.area > 0:
        raise MosaicError("domain has zero area: give a polygon of positive area")
    if np.sqrt(poly.area) < MIN_EXTENT:
        raise MosaicError(f"domain is too small (area {poly.area:.3g}); give coordinates in a unit where cells "
                          f"are larger than {MIN_EXTENT:g}")
    return poly


def _float_array(data, name: str) -> np.ndarray:
    """`data` as a new float64 array, or a MosaicError naming `name` (never numpy's own error)."""
    if isinstance(data, (str, bytes)) or data is None:
        raise MosaicError(f"{name} must be an array of numbers, got {type(data).__name__}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # complex numbers and the like: refused, not silently truncated
            arr = np.array(data, dtype=np.float64)
    except (TypeError, ValueError, OverflowError, Warning) as exc:
        raise MosaicError(f"{name} must be an array of numbers ({type(exc).__name__}: {exc})") from None
    return arr


def _check_magnitude(xy: np.ndarray, name: str) -> None:
    """Refuse coordinates beyond :data:`MAX_COORDINATE` (finite ones; NaN/inf are checked elsewhere)."""
    if xy.size:
        big = np.abs(xy) > MAX_COORDINATE
        if big.any():
            k = int(np.flatnonzero(big.reshape(len(xy), -1).any(axis=1))[0])
            raise MosaicError(
                f"{name} has a coordinate of magnitude {float(np.abs(xy).max()):.3g} (first at {_xy(xy[k])}), beyond "
                f"{MAX_COORDINATE:g}; shift the coordinates to an origin near the mosaic or use a larger unit"
            )


def _xy(p) -> str:
    """A point as ``(x, y)`` with 6 significant digits, for messages."""
    return f"({float(p[0]):.6g}, {float(p[1]):.6g})"


def _index_array(data, name: str) -> np.ndarray:
    """`data` as an int64 array; refuses anything that is not integers (floats, strings, booleans, objects)."""
    if isinstance(data, (str, bytes)) or data is None:
        raise MosaicError(f"{name} must be an integer array, got {type(data).__name__}")
    try:
        arr = np.asarray(data)
    except (TypeError, ValueError) as exc:
        raise MosaicError(f"{name} must be an integer array ({type(exc).__name__}: {exc})") from None
    if arr.size == 0:
        return np.zeros(arr.shape, np.int64).ravel()
    if arr.dtype.kind not in "iu":
        raise MosaicError(f"cell_nodes and cell_offsets must be integer arrays; {name} holds {arr.dtype}")
    if arr.dtype.kind == "u" and arr.max() > np.iinfo(np.int64).max:
        raise MosaicError(f"{name} holds an index too large for int64")
    return arr.astype(np.int64)


def check_units(units) -> str:
    """`units` if it is a non-empty printable string (``"px"``, ``"mm"``, ``"1"``), else a ParameterError.

    Examples
    --------
    >>> check_units("mm")
    'mm'
    >>> check_units("")
    Traceback (most recent call last):
    ...
    crackvision.errors.ParameterError: units must be a non-empty string such as 'px', 'mm' or '1' (unitless), got ''
    """
    if not isinstance(units, str) or not units.strip() or not units.isprintable():
        raise ParameterError(f"units must be a non-empty string such as 'px', 'mm' or '1' (unitless), got {units!r}")
    return units


def _flags(interior, n_cells: int) -> np.ndarray:
    """Interior flags as a bool array: booleans, or integers 0 and 1; anything else is refused."""
    if isinstance(interior, (str, bytes)):
        raise ParameterError(f"interior must be an array of booleans, one per cell, got {interior!r}")
    arr = np.asarray(interior)
    if arr.dtype != bool:
        if arr.dtype.kind not in "iu" or not np.isin(arr, (0, 1)).all():
            raise ParameterError(f"interior must be an array of booleans, one per cell, got {arr.dtype} values")
        arr = arr.astype(bool)
    arr = arr.ravel()
    if arr.shape != (n_cells,):
        raise MosaicError(f"interior must have one flag per cell ({n_cells}), got {arr.shape}")
    return arr


def _point_reason(reason: str) -> str:
    """GEOS's validity reason with its point written as ``(x, y)``: 'Self-intersection[0.5 0.5]' -> '... at (0.5, 0.5)'."""
    head, sep, rest = reason.partition("[")
    if not sep:
        return reason
    try:
        x, y = map(float, rest.rstrip("]").split()[:2])
    except ValueError:
        return reason
    return f"{head} at {_xy((x, y))}"


def _snap_distance(snap) -> float | None:
    if snap is None:
        return None
    if isinstance(snap, bool) or not isinstance(snap, numbers.Real) or not (np.isfinite(snap) and snap >= 0):
        raise ParameterError(f"snap must be a finite distance >= 0 or None, got {snap!r}")
    return float(snap)


def interior_frame(mosaic: "Mosaic") -> tuple[np.ndarray, float]:
    """Origin and length scale of a mosaic's interior: the interior centroids' mean and sqrt(mean interior-cell area).

    The metrics work in coordinates centred and scaled by these, so that where a mosaic
    sits and its units change nothing.

    Raises
    ------
    NoInteriorCellsError
        If no cell is interior.
    MosaicError
        If the interior cells have zero total area.

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> origin, scale = interior_frame(square_lattice(3, 3, side=2.0))
    >>> origin.tolist(), scale
    ([3.0, 3.0], 2.0)
    """
    inner = mosaic.interior
    if not inner.any():
        raise NoInteriorCellsError(
            f"the mosaic has no interior cell (all {mosaic.n_cells} cells touch the domain boundary); "
            "use a larger region, or a photo showing whole cells"
        )
    origin = mosaic.cell_centroids[inner].mean(axis=0)
    scale = float(np.sqrt(mosaic.cell_areas[inner].mean()))
    if not scale > 0:
        raise MosaicError("the interior cells have zero total area")
    return origin, scale


class Mosaic:
    """A planar mosaic of polygonal cells.

    Parameters
    ----------
    nodes : (V, 2) array_like of float
        Node positions.
    cell_nodes : (K,) array_like of int
        Node indices of all cell rings, concatenated. Rings are counter-clockwise
        (positive area) and not closed (the first node is not repeated).
    cell_offsets : (F + 1,) array_like of int
        Start of each ring in `cell_nodes`; ``cell_offsets[-1] == len(cell_nodes)``.
    domain : shapely.Polygon, (K, 2) array_like or bounds
        The region the cells tile.
    units : str, optional
        Length unit of the coordinates, e.g. ``"px"``, ``"mm"``. Default ``"1"``.
    interior : (F,) array_like of bool, optional
        Which cells are interior. By default a cell is interior when none of its
        nodes lies on the domain boundary (within 1e-9 of the domain's size).

    Raises
    ------
    MosaicError
        If the arrays are malformed: not numbers, wrong shapes, non-finite
        coordinates or beyond :data:`MAX_COORDINATE`, indices out of range, a
        ring with fewer than three nodes, no cell at all, an invalid domain.
        The geometric invariants are checked by :meth:`validate` (this
        constructor is the raw one, also used for mosaics that are checked
        otherwise, such as a simulation step); :meth:`from_polygons`,
        :meth:`from_segments` and :func:`crackvision.io.read_mosaic` return only
        mosaics that pass it.
    ParameterError
        If `units` is not a non-empty string, or `interior` not booleans (or 0/1).

    Examples
    --------
    A 2 x 1 block of unit squares:

    >>> m = Mosaic([[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]],
    ...            [0, 1, 4, 5, 1, 2, 3, 4], [0, 4, 8], domain=(0, 0, 2, 1))
    >>> m.n_cells, m.n_edges, m.cell_areas.tolist()
    (2, 7, [1.0, 1.0])
    """

    def __init__(self, nodes, cell_nodes, cell_offsets, *, domain, units: str = "1", interior=None):
        nodes = _float_array(nodes, "nodes")  # a copy: the caller's array is never frozen or changed
        if nodes.size == 0 and nodes.ndim < 2:
            nodes = nodes.reshape(0, 2)
        if nodes.ndim != 2 or nodes.shape[1] != 2:
            raise MosaicError(f"nodes must have shape (V, 2), got {nodes.shape}")
        if not np.isfinite(nodes).all():
            bad = np.flatnonzero(~np.isfinite(nodes).all(axis=1))
            raise MosaicError(
                f"{len(bad)} node(s) have non-finite coordinates (first: node {bad[0]}); "
                "remove NaN/inf points before building a mosaic"
            )
        _check_magnitude(nodes.reshape(-1, 2) if nodes.ndim == 2 and nodes.shape[1] == 2 else nodes.reshape(-1, 1),
                         "nodes")
        cell_nodes = _index_array(cell_nodes, "cell_nodes").ravel()
        cell_offsets = _index_array(cell_offsets, "cell_offsets").ravel()
        if cell_nodes.size == 0 or cell_offsets.size < 2:
            raise MosaicError("the mosaic is empty: it has no cell; give at least one polygon")
        if cell_offsets[0] != 0 or cell_offsets[-1] != len(cell_nodes):
            raise MosaicError("cell_offsets must start at 0 and end at len(cell_nodes)")
        sizes = np.diff(cell_offsets)
        if (sizes < 3).any():
            f = int(np.flatnonzero(sizes < 3)[0])
            raise MosaicError(f"cell {f} has {sizes[f]} node(s); every cell needs at least 3")
        if cell_nodes.min() < 0 or cell_nodes.max() >= len(nodes):
            raise MosaicError(f"cell_nodes refer to nodes outside 0..{len(nodes) - 1}")
        self._units = check_units(units)
        if interior is not None:
            interior = _flags(interior, len(sizes))
        self._nodes = _readonly(nodes)
        self._cell_nodes = _readonly(cell_nodes)
        self._cell_offsets = _readonly(cell_offsets)
        self._domain = as_domain(domain)
        if interior is not None:
            self.__dict__["interior"] = _readonly(interior)
        self._explicit_interior = interior is not None

    # ------------------------------------------------------------------ basics
    @property
    def nodes(self) -> np.ndarray:
        """(V, 2) float64 node positions (read-only)."""
        return self._nodes

    @property
    def cell_nodes(self) -> np.ndarray:
        """(K,) int64 node indices of all cell rings, concatenated (read-only)."""
        return self._cell_nodes

    @property
    def cell_offsets(self) -> np.ndarray:
        """(F + 1,) int64 start of each ring in :attr:`cell_nodes` (read-only)."""
        return self._cell_offsets

    @property
    def domain(self) -> Polygon:
        """The shapely polygon the cells tile."""
        return self._domain

    @property
    def units(self) -> str:
        """Length unit of the coordinates."""
        return self._units

    @property
    def interior_explicit(self) -> bool:
        """Whether the interior flags were given (kept by :meth:`with_nodes`), not computed from the domain.

        Examples
        --------
        >>> from crackvision.synth import square_lattice
        >>> m = square_lattice(2, 2)
        >>> m.interior_explicit, m.with_interior([True, False, False, False]).interior_explicit
        (False, True)
        """
        return self._explicit_interior

    @property
    def n_nodes(self) -> int:
        return len(self._nodes)

    @property
    def n_cells(self) -> int:
        return len(self._cell_offsets) - 1

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    def __repr__(self) -> str:
        return (
            f"Mosaic({self.n_cells} cells, {int(self.interior.sum())} interior, {self.n_nodes} nodes, "
            f"{self.n_edges} edges, units={self.units!r})"
        )

    def cell(self, f: int) -> np.ndarray:
        """Node indices of cell `f`, counter-clockwise."""
        return self._cell_nodes[self._cell_offsets[f] : self._cell_offsets[f + 1]]

    # --------------------------------------------------------- flat cell rings
    @cached_property
    def cell_sizes(self) -> np.ndarray:
        """(F,) number of nodes of each cell ring."""
        return _readonly(np.diff(self._cell_offsets))

    @cached_property
    def corner_cell(self) -> np.ndarray:
        """(K,) the cell of each entry of :attr:`cell_nodes`."""
        return _readonly(np.repeat(np.arange(self.n_cells), self.cell_sizes))

    @cached_property
    def ring_next(self) -> np.ndarray:
        """(K,) flat index of the next entry of the same ring.

        ``cell_nodes[ring_next]`` is the node after each ring entry (the last entry
        of a ring wraps to its first), so the edge vectors of every cell at once are
        ``nodes[cell_nodes[ring_next]] - nodes[cell_nodes]``.

        Examples
        --------
        >>> from crackvision.synth import square_lattice
        >>> square_lattice(2, 1).ring_next.tolist()
        [1, 2, 3, 0, 5, 6, 7, 4]
        """
        k = np.arange(len(self._cell_nodes))
        nxt = k + 1
        ends = self._cell_offsets[1:] - 1
        nxt[ends] = self._cell_offsets[:-1]
        return _readonly(nxt)

    @cached_property
    def ring_prev(self) -> np.ndarray:
        """(K,) flat index of the previous entry of the same ring (the inverse of :attr:`ring_next`).

        Examples
        --------
        >>> from crackvision.synth import square_lattice
        >>> square_lattice(2, 1).ring_prev.tolist()
        [3, 0, 1, 2, 7, 4, 5, 6]
        """
        prv = np.empty(len(self._cell_nodes), dtype=np.int64)
        prv[self.ring_next] = np.arange(len(self._cell_nodes))
        return _readonly(prv)

    @cached_property
    def _ring_local(self) -> np.ndarray:
        """(K, 2) float64 positions of the ring entries relative to the first node of their ring.

        Working relative to a node of the cell keeps areas and centroids accurate
        to rounding however far the mosaic is from the coordinate origin, and for
        slivers far smaller than the mosaic.
        """
        return _readonly(self._nodes[self._cell_nodes] - self._nodes[self._ring_first])

    @cached_property
    def _ring_first(self) -> np.ndarray:
        """(K,) the first node of each entry's ring."""
        return _readonly(np.repeat(self._cell_nodes[self._cell_offsets[:-1]], self.cell_sizes))

    @cached_property
    def _shoelace(self) -> np.ndarray:
        """(F, 3) per-cell sums of the shoelace terms: 2A, 6A·cx, 6A·cy (relative to the ring's first node)."""
        p = self._ring_local
        q = p[self.ring_next]
        cross = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
        terms = np.column_stack([cross, (p[:, 0] + q[:, 0]) * cross, (p[:, 1] + q[:, 1]) * cross])
        return np.add.reduceat(terms, self._cell_offsets[:-1], axis=0)

    # --------------------------------------------------------- cell geometry
    @cached_property
    def cell_signed_areas(self) -> np.ndarray:
        """(F,) signed area of each ring: positive for counter-clockwise."""
        return _readonly(0.5 * self._shoelace[:, 0])

    @cached_property
    def cell_areas(self) -> np.ndarray:
        """(F,) area of each cell's chord polygon, in units²."""
        return _readonly(np.abs(self.cell_signed_areas))

    @cached_property
    def edge_vectors(self) -> np.ndarray:
        """(K,) vector from each ring entry to the next node of its ring."""
        return _readonly(self._ring_local[self.ring_next] - self._ring_local)

    @cached_property
    def cell_perimeters(self) -> np.ndarray:
        """(F,) perimeter of each cell's chord polygon, in units."""
        seg = np.hypot(self.edge_vectors[:, 0], self.edge_vectors[:, 1])
        return _readonly(np.add.reduceat(seg, self._cell_offsets[:-1]))

    @cached_property
    def cell_centroids(self) -> np.ndarray:
        """(F, 2) area centroid of each cell."""
        sums = self._shoelace
        with np.errstate(divide="ignore", invalid="ignore"):
            local = sums[:, 1:] / (3.0 * sums[:, :1])
        # a zero-area cell (degenerate) falls back to the mean of its nodes
        bad = ~np.isfinite(local).all(axis=1)
        if bad.any():
            mean = np.add.reduceat(self._ring_local, self._cell_offsets[:-1], axis=0) / self.cell_sizes[:, None]
            local[bad] = mean[bad]
        return _readonly(self._nodes[self._cell_nodes[self._cell_offsets[:-1]]] + local)

    @cached_property
    def corner_angles(self) -> np.ndarray:
        """(K,) interior angle (radians, in [0, 2π)) of each cell at each of its nodes.

        For a counter-clockwise ring the interior angle at node u turns
        counter-clockwise from the direction to the next node to the direction to
        the previous node. A node on a straight side has angle π exactly when its
        neighbours are exactly collinear with it.
        """
        a = self.edge_vectors
        b = -self.edge_vectors[self.ring_prev]
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        dot = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]
        theta = np.arctan2(cross, dot)
        return _readonly(np.mod(theta, 2 * np.pi))

    # --------------------------------------------------------- edges
    @cached_property
    def _edge_index(self) -> tuple[np.ndarray, np.ndarray]:
        u = self._cell_nodes
        v = self._cell_nodes[self.ring_next]
        lo = np.minimum(u, v)
        hi = np.maximum(u, v)
        key = lo * np.int64(self.n_nodes) + hi
        uniq, inverse = np.unique(key, return_inverse=True)
        edges = np.column_stack([uniq // self.n_nodes, uniq % self.n_nodes])
        return edges, inverse

    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) int64 node pairs (lower index first) of the straight edges."""
        return _readonly(self._edge_index[0])

    @cached_property
    def corner_edge(self) -> np.ndarray:
        """(K,) the edge from each ring entry to the next node of its ring."""
        return _readonly(self._edge_index[1])

    @cached_property
    def edge_cells(self) -> np.ndarray:
        """(E, 2) the cells on the two sides of each edge; -1 where there is none.

        Column 0 is the cell that traverses the edge from its lower to its higher
        node index (the cell on the left of that direction).
        """
        e = self.corner_edge
        u = self._cell_nodes
        forward = u == self.edges[e, 0]
        out = np.full((self.n_edges, 2), -1, dtype=np.int64)
        out[e[forward], 0] = self.corner_cell[forward]
        out[e[~forward], 1] = self.corner_cell[~forward]
        return _readonly(out)

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        """(E,) length of each edge."""
        d = self._nodes[self.edges[:, 1]] - self._nodes[self.edges[:, 0]]
        return _readonly(np.hypot(d[:, 0], d[:, 1]))

    # --------------------------------------------------------- around nodes
    @cached_property
    def node_corner_order(self) -> tuple[np.ndarray, np.ndarray]:
        """Ring entries grouped by node, in counter-clockwise order around it.

        Returns
        -------
        order : (K,) int64
            Flat indices into :attr:`cell_nodes`; the entries of node ``u`` are
            ``order[offsets[u]:offsets[u + 1]]``, sorted by the direction of
            their ring's next node, i.e. the incident cells counter-clockwise.
        offsets : (V + 1,) int64
        """
        a = self.edge_vectors
        ang = np.arctan2(a[:, 1], a[:, 0])
        order = np.lexsort((ang, self._cell_nodes))
        counts = np.bincount(self._cell_nodes, minlength=self.n_nodes)
        offsets = np.concatenate([[0], np.cumsum(counts)])
        return _readonly(order), _readonly(offsets)

    @cached_property
    def node_cell_counts(self) -> np.ndarray:
        """(V,) number of cells incident on each node."""
        return _readonly(np.bincount(self._cell_nodes, minlength=self.n_nodes))

    @cached_property
    def node_on_boundary(self) -> np.ndarray:
        """(V,) whether a node lies on the domain boundary (within 1e-9 of its size)."""
        tol = SNAP_RTOL * np.sqrt(self._domain.area)
        # against the boundary's sides through a tree: a long boundary (a union of traced cells) costs little
        rings = [np.asarray(r.coords) for r in (self._domain.exterior, *self._domain.interiors)]
        ends = np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in rings])[:, :, :2]
        sides = shapely.linestrings(ends.reshape(-1, 2), indices=np.repeat(np.arange(len(ends)), 2))
        near = shapely.STRtree(sides).query(shapely.points(self._nodes), predicate="dwithin", distance=tol)[0]
        out = np.zeros(self.n_nodes, bool)
        out[near] = True
        return _readonly(out)

    @cached_property
    def interior(self) -> np.ndarray:
        """(F,) whether each cell is interior (its boundary does not touch the domain boundary)."""
        touch = self.node_on_boundary[self._cell_nodes].astype(np.int64)
        return _readonly(np.add.reduceat(touch, self._cell_offsets[:-1]) == 0)

    @cached_property
    def interior_nodes(self) -> np.ndarray:
        """(V,) whether each node is interior: three or more incident cells, all interior."""
        border = (~self.interior[self.corner_cell]).astype(np.int64)
        n_border = np.bincount(self._cell_nodes, weights=border, minlength=self.n_nodes)
        return _readonly((self.node_cell_counts >= 3) & (n_border == 0))

    @cached_property
    def cell_adjacency(self) -> sparse.csr_matrix:
        """(F, F) sparse symmetric matrix: 1 where two cells share an edge."""
        ec = self.edge_cells
        both = (ec >= 0).all(axis=1)
        i, j = ec[both, 0], ec[both, 1]
        data = np.ones(2 * len(i))
        adj = sparse.coo_matrix((data, (np.r_[i, j], np.r_[j, i])), shape=(self.n_cells,) * 2).tocsr()
        adj.data[:] = 1.0
        return _readonly_csr(adj)

    # --------------------------------------------------------- changes
    def with_nodes(self, nodes) -> "Mosaic":
        """A mosaic with the same cells and new node positions.

        The interior flags are kept when they were given explicitly, and
        recomputed from the domain otherwise. The geometry is not checked (a
        simulation step checks its own cells); call :meth:`validate` for that.
        """
        interior = self.interior if self.interior_explicit else None
        out = Mosaic(nodes, self._cell_nodes, self._cell_offsets, domain=self._domain, units=self._units,
                     interior=interior)
        if out.n_nodes == self.n_nodes:  # same rings: the values that depend on topology alone carry over
            for name in _TOPOLOGY_CACHE:
                if name in self.__dict__:
                    out.__dict__[name] = self.__dict__[name]
        return out

    def with_interior(self, interior) -> "Mosaic":
        """A mosaic with the given interior flags."""
        return Mosaic(self._nodes, self._cell_nodes, self._cell_offsets, domain=self._domain,
                      units=self._units, interior=interior)

    def with_domain(self, domain) -> "Mosaic":
        """A mosaic with a new domain (interior flags recomputed)."""
        return Mosaic(self._nodes, self._cell_nodes, self._cell_offsets, domain=domain, units=self._units)

    def transformed(self, matrix=None, offset=(0.0, 0.0), *, units: str | None = None) -> "Mosaic":
        """Apply ``x -> matrix @ x + offset`` to nodes and domain.

        Parameters
        ----------
        matrix : (2, 2) array_like, optional
            A linear map; its determinant must be positive (orientation kept).
        offset : (2,) array_like
        units : str, optional
            New units (for example after scaling pixels to millimetres).

        Examples
        --------
        >>> from crackvision.synth import square_lattice
        >>> m = square_lattice(3, 3)
        >>> float(m.transformed(2 * np.eye(2)).cell_areas.sum())
        36.0
        """
        A = np.eye(2) if matrix is None else _float_array(matrix, "matrix")
        b = _float_array(offset, "offset")
        if A.shape != (2, 2) or b.shape != (2,) or not (np.isfinite(A).all() and np.isfinite(b).all()):
            raise MosaicError(f"transformed() needs a finite (2, 2) matrix and (2,) offset, got shapes {A.shape} and "
                              f"{b.shape}")
        if not np.linalg.det(A) > 0:
            raise MosaicError("transformed() needs a matrix with a positive determinant")
        nodes = self._nodes @ A.T + b
        dom = shapely.affinity.affine_transform(self._domain, [A[0, 0], A[0, 1], A[1, 0], A[1, 1], b[0], b[1]])
        interior = self.interior if self.interior_explicit else None
        return Mosaic(nodes, self._cell_nodes, self._cell_offsets, domain=dom,
                      units=self._units if units is None else units, interior=interior)

    def to_junctions(self) -> "Mosaic":
        """The mosaic whose edges are the straight chords between consecutive junctions.

        Nodes inside the domain where fewer than three cells meet (the vertices
        of a crack traced as a curve, by hand or by a tracer) are dropped from
        every ring, so that each cell becomes the chord polygon of the spec.
        Nodes on the domain boundary stay (the domain is not a crack), and so do
        the nodes of a cell that would otherwise keep fewer than three nodes.

        Examples
        --------
        A unit-square grid traced with a bent vertex in the middle of a side:

        >>> m = Mosaic.from_polygons([[[0, 0], [1, 0], [1.1, 0.5], [1, 1], [0, 1]],
        ...                           [[1, 0], [2, 0], [2, 1], [1, 1], [1.1, 0.5]]])
        >>> m.n_nodes, m.to_junctions().n_nodes   # the bent vertex goes, the box corners stay
        (7, 6)
        >>> m.to_junctions().cell_areas.tolist()
        [1.0, 1.0]
        """
        drop = (self.node_cell_counts < 3) & ~self.node_on_boundary
        if not drop.any():
            return self
        for _ in range(2):
            left = np.add.reduceat((~drop[self._cell_nodes]).astype(np.int64), self._cell_offsets[:-1])
            short = np.flatnonzero(left < 3)
            if not len(short):
                break
            keep_nodes = self._cell_nodes[np.isin(self.corner_cell, short)]
            drop[keep_nodes] = False
        keep = ~drop[self._cell_nodes]
        sizes = np.bincount(self.corner_cell[keep], minlength=self.n_cells)
        used = np.zeros(self.n_nodes, bool)
        used[self._cell_nodes[keep]] = True
        remap = np.cumsum(used) - 1
        interior = self.interior if self.interior_explicit else None
        return Mosaic(self._nodes[used], remap[self._cell_nodes[keep]], np.concatenate([[0], np.cumsum(sizes)]),
                      domain=self._domain, units=self._units, interior=interior)

    def to_polygons(self) -> np.ndarray:
        """(F,) array of shapely polygons, one per cell."""
        ring_xy = self._nodes[self._cell_nodes]
        return shapely.polygons(shapely.linearrings(ring_xy, indices=self.corner_cell))

    def to_networkx(self, *, tau: float = 10.0):
        """The crack network as a ``networkx.Graph``: :func:`crackvision.graphs.crack_graph` of this mosaic.

        Nodes carry ``pos``, ``junction`` (T/Y/X at corner tolerance `tau`, degrees),
        ``corner_degree``, ``interior`` and ``on_boundary``; edges carry ``length`` and
        ``cells``. The dual (cells joined where they share an edge) is
        :func:`crackvision.graphs.cell_graph`.

        Examples
        --------
        A 3 x 3 grid of unit squares: 16 junctions, 24 edges, the 4 inner ones X's.

        >>> from crackvision.synth import square_lattice
        >>> g = square_lattice(3, 3).to_networkx()
        >>> g.number_of_nodes(), g.number_of_edges(), sum(j == "X" for _, j in g.nodes(data="junction"))
        (16, 24, 4)
        """
        from .graphs import crack_graph

        return crack_graph(self, tau=tau)

    # --------------------------------------------------------- invariants
    def validate(self) -> "Mosaic":
        """Check the invariants of a planar mosaic; return self or raise.

        Checks: every cell counter-clockwise with positive area and a simple
        polygon (its ring does not touch or cross itself, and visits no node
        twice); every edge bounds one or two cells, traversed in opposite
        directions, and an edge with a single cell lies on the domain boundary;
        the cell areas sum to the domain area; no node outside every cell; Euler's
        formula V - E + F = 1 holds for the connected mosaic (1 − h for a domain
        with h holes). Together these imply that no two edges cross or overlap
        (every point of the domain is then inside exactly one cell); when a check
        fails, crossing edges are counted too.

        Raises
        ------
        MosaicError
            Listing every broken invariant, where (the first cell or point), and how
            to fix it.

        Examples
        --------
        >>> from crackvision.synth import hexagon_lattice
        >>> hexagon_lattice(4, 4).validate().n_cells
        16
        >>> Mosaic([[0, 0], [1, 0], [1, 1], [0, 1]], [0, 2, 1, 3], [0, 4], domain=(0, 0, 1, 1)).validate()
        Traceback (most recent call last):
        ...
        crackvision.errors.MosaicError: invalid mosaic: ...cell 0 is not a simple polygon (Self-intersection at (0.5, 0.5))...
        """
        problems = self.problems()
        if problems:
            raise MosaicError("invalid mosaic: " + "; ".join(problems))
        return self

    def problems(self, names=None) -> list[str]:
        """What :meth:`validate` finds wrong, one message per broken invariant (empty if none).

        `names`, if given, is a function from a cell index to how messages call it
        (for example the polygon or file feature it came from).

        Examples
        --------
        A unit square traced clockwise:

        >>> m = Mosaic([[0, 0], [1, 0], [1, 1], [0, 1]], [0, 3, 2, 1], [0, 4], domain=(0, 0, 1, 1))
        >>> m.problems(names=lambda f: f"field {f + 1}")
        ['1 cell(s) are clockwise or have zero area (first: field 1, at (0, 0)); rings must be counter-clockwise with positive area']
        """
        name = names or (lambda f: f"cell {f}")
        problems: list[str] = []
        nodes, cn, corner_cell = self._nodes, self._cell_nodes, self.corner_cell
        sa = self.cell_signed_areas
        bad = np.flatnonzero(~(sa > 0))
        if len(bad):
            f = int(bad[0])
            problems.append(
                f"{len(bad)} cell(s) are clockwise or have zero area (first: {name(f)}, at {_xy(nodes[self.cell(f)[0]])}); "
                "rings must be counter-clockwise with positive area"
            )
        order = np.lexsort((cn, corner_cell))
        sc = cn[order]
        dup = (sc[1:] == sc[:-1]) & (corner_cell[order][1:] == corner_cell[order][:-1])
        if dup.any():
            k = int(np.flatnonzero(dup)[0])
            problems.append(f"{name(int(corner_cell[order][k]))} visits the node at {_xy(nodes[sc[k]])} twice; "
                            "split it into simple polygons")
        twice, e, forward, n_fwd = self._sided_twice()
        if len(twice):
            k = int(twice[0])
            cells = np.unique(corner_cell[(e == k) & (forward == (n_fwd[k] > 1))])
            u, v = self.edges[k]
            problems.append(
                f"{len(twice)} edge(s) are bounded on the same side by two or more cells, so the cells overlap "
                f"(first: the edge {_xy(nodes[u])}-{_xy(nodes[v])} of {' and '.join(name(int(c)) for c in cells[:2])}"
                f"{'; the same cell twice?' if self._same_rings(cells[:2]) else ''})"
            )
        off = self._one_sided_inner_edges()
        if len(off):
            u, v = self.edges[off[0]]
            problems.append(
                f"{len(off)} edge(s) bound only one cell but are not on the domain boundary (first: "
                f"{_xy(nodes[u])}-{_xy(nodes[v])} of {name(int(self.edge_cells[off[0]].max()))}): the cells leave "
                "gaps, reach outside the domain, or a node lies on a neighbour's side without being in its ring"
            )
        not_simple = self._non_simple_cells()
        if not_simple:
            f, reason = not_simple[0]
            problems.append(f"{name(f)} is not a simple polygon ({reason}); "
                            "its ring must not cross or touch itself")
        total = float(self.cell_areas.sum())
        if not np.isclose(total, self._domain.area, rtol=1e-7, atol=0):
            problems.append(
                f"cell areas sum to {total:.9g} but the domain area is {self._domain.area:.9g}: "
                "cells overlap, leave gaps or do not fill the domain"
            )
        n_comp = csgraph.connected_components(self._node_graph, directed=False)[0]
        euler = self.n_nodes - self.n_edges + self.n_cells
        used = np.zeros(self.n_nodes, bool)
        used[cn] = True
        if not used.all():
            problems.append(f"{int((~used).sum())} node(s) belong to no cell (first: {_xy(nodes[np.argmin(used)])}); "
                            "drop them")
        elif euler != n_comp - len(self._domain.interiors):  # each hole of the domain is a face, not a cell
            problems.append(f"Euler's formula fails: V - E + F = {euler}, "
                            f"expected {n_comp - len(self._domain.interiors)}")
        if problems:
            crossing = self._crossing_edges()
            if crossing:
                problems.append(
                    f"{crossing} pair(s) of edges cross or overlap away from a shared node; "
                    "node the segments at their intersections (Mosaic.from_segments does this)"
                )
        return problems

    _problems = problems   # kept for crackvision/io.py, which calls it by this name

    def _same_rings(self, cells) -> bool:
        """Whether the given cells have the same set of nodes."""
        sets = [frozenset(self.cell(int(c)).tolist()) for c in cells]
        return len(sets) > 1 and all(x == sets[0] for x in sets)

    def _non_simple_cells(self) -> list[tuple[int, str]]:
        """Cells whose ring is not a simple polygon, with GEOS's reason (it gives the point).

        A ring whose interior angles all lie in (0, π] and sum to (n − 2)π turns
        once round, so it is convex and simple: only the other cells go to GEOS.
        """
        theta = self.corner_angles
        convex_corner = (theta > 0) & (theta <= np.pi + 1e-9)
        n_convex = np.add.reduceat(convex_corner.astype(np.int64), self._cell_offsets[:-1])
        turning = np.add.reduceat(theta, self._cell_offsets[:-1]) - (self.cell_sizes - 2) * np.pi
        check = np.flatnonzero((n_convex < self.cell_sizes) | ~(np.abs(turning) < 1e-6))
        if not len(check):
            return []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            polys = self.to_polygons()[check]
            ok = shapely.is_valid(polys)
            return [(int(f), _point_reason(shapely.is_valid_reason(p))) for f, p in zip(check[~ok], polys[~ok])]

    @cached_property
    def _node_graph(self) -> sparse.csr_matrix:
        e = self.edges
        g = sparse.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(self.n_nodes,) * 2).tocsr()
        return _readonly_csr(g)

    def _sided_twice(self):
        """Edges bounded on the same side by two or more cells; with each corner's edge, direction and the forward counts."""
        e = self.corner_edge
        forward = self._cell_nodes == self.edges[e, 0]
        n_fwd = np.bincount(e[forward], minlength=self.n_edges)
        n_bwd = np.bincount(e[~forward], minlength=self.n_edges)
        return np.flatnonzero((n_fwd > 1) | (n_bwd > 1)), e, forward, n_fwd

    def _one_sided_inner_edges(self) -> np.ndarray:
        """Edges with a cell on one side only that do not lie on the domain boundary."""
        ec = self.edge_cells
        single = np.flatnonzero((ec < 0).any(axis=1))
        if len(single) == 0:
            return single
        cand = single[~self.node_on_boundary[self.edges[single]].all(axis=1)]
        mid = 0.5 * (self._nodes[self.edges[cand, 0]] + self._nodes[self.edges[cand, 1]])
        return cand[~shapely.dwithin(shapely.points(mid), self._domain.boundary, SNAP_RTOL * np.sqrt(self._domain.area))]

    def broken_nodes(self) -> np.ndarray:
        """The nodes where the mosaic does not tile its domain.

        The end nodes of every edge bounded twice on one side (cells overlap), every edge
        with a cell on one side only away from the domain boundary (a gap or a fold),
        every pair of edges that cross, touch or overlap away from a shared node, and
        every node outside the domain. Empty for a mosaic that passes :meth:`validate`;
        what an image pipeline moved there can be moved back.

        Returns
        -------
        (K,) int64 ndarray
            Sorted node indices.

        Examples
        --------
        >>> from crackvision.synth import square_lattice
        >>> m = square_lattice(3, 3)
        >>> m.broken_nodes().tolist()
        []
        >>> x = m.nodes.copy(); x[5] += (1.5, 0.0)   # an inner crossing pushed past its neighbour
        >>> len(m.with_nodes(x).broken_nodes()) > 0
        True
        """
        twice = self._sided_twice()[0]
        off = self._one_sided_inner_edges()
        i, j = self._crossing_pairs()
        tol = SNAP_RTOL * np.sqrt(self._domain.area)
        outside = np.flatnonzero(~shapely.covers(self._domain.buffer(tol), shapely.points(self._nodes)))
        E = self.edges
        return np.unique(np.concatenate([E[twice].ravel(), E[off].ravel(), E[i].ravel(), E[j].ravel(),
                                         outside])).astype(np.int64)

    def _crossing_edges(self) -> int:
        """Number of edge pairs that cross, touch away from a shared node, or overlap."""
        return len(self._crossing_pairs()[0])

    def _crossing_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """The edge pairs (i, j) that cross, touch away from a shared node, or overlap."""
        e = self.edges
        lines = shapely.linestrings(self._nodes[e.ravel()], indices=np.repeat(np.arange(self.n_edges), 2))
        i, j = shapely.STRtree(lines).query(lines, predicate="intersects")
        keep = i < j
        i, j = i[keep], j[keep]
        a0, a1, b0, b1 = e[i, 0], e[i, 1], e[j, 0], e[j, 1]
        shared = np.where((a0 == b0) | (a0 == b1), a0, np.where((a1 == b0) | (a1 == b1), a1, -1))
        # two edges that share a node touch there; they overlap only if they leave it in one direction
        s = shared >= 0
        u = shared[s]
        pa = np.where(a0[s] == u, a1[s], a0[s])
        pb = np.where(b0[s] == u, b1[s], b0[s])
        da = self._nodes[pa] - self._nodes[u]
        db = self._nodes[pb] - self._nodes[u]
        cross = da[:, 0] * db[:, 1] - da[:, 1] * db[:, 0]
        dot = (da * db).sum(axis=1)
        norm = np.hypot(*da.T) * np.hypot(*db.T)
        bad = ~s
        bad[s] = (np.abs(cross) <= 1e-12 * norm) & (dot > 0)
        return i[bad], j[bad]

    # --------------------------------------------------------- constructors
    @classmethod
    def from_polygons(cls, polygons: Iterable, *, domain=None, units: str = "1", interior=None,
                      snap: float | None = None, labels: Sequence[str] | None = None) -> "Mosaic":
        """Build a mosaic from polygons that tile a region.

        Vertices closer than `snap` are merged into one node, and a node lying on
        another polygon's side is inserted into that polygon's ring, so polygons
        whose neighbours meet them in T-junctions (bricks) are handled.

        Every polygon becomes a cell, or the mosaic is refused: a polygon that is
        not simple (a bow-tie, a ring through one point twice), of zero
        area, a duplicate of another, overlapping another or reaching outside the
        domain, and cells that leave a gap in the domain, raise
        :class:`~crackvision.errors.MosaicError` naming the polygon and a point.
        The one exception is a sliver thinner than `snap` (area at most `snap`
        times its perimeter, as clipping a lattice to a domain leaves), which is
        below the mosaic's resolution and merges away with its vertices; empty
        polygons (as clipping cells to a frame leaves) are skipped. The
        mosaic returned passes :meth:`validate`.

        Parameters
        ----------
        polygons : iterable of shapely.Polygon or (k, 2) array_like
            The cells. Holes are not allowed.
        domain : optional
            The region tiled; by default the union of the polygons.
        units : str
        interior : (F,) bool, optional
            Interior flags; by default computed from the domain.
        snap : float, optional
            Merge distance; default 1e-9 times the square root of the total area.
        labels : sequence of str, optional
            How error messages name each polygon (default ``"polygon k"``), e.g.
            the feature of a file it came from.

        Raises
        ------
        MosaicError
            If the polygons do not tile the domain as simple cells (see above).
        ParameterError
            If `units`, `interior` or `snap` are not of the documented types.

        Examples
        --------
        >>> from shapely.geometry import box
        >>> m = Mosaic.from_polygons([box(0, 0, 2, 1), box(0, 1, 1, 2), box(1, 1, 2, 2)])
        >>> m.cell_sizes.tolist()   # the lower box gains the node (1, 1)
        [5, 4, 4]
        >>> Mosaic.from_polygons([box(0, 0, 1, 1), box(0, 0, 1, 1)])
        Traceback (most recent call last):
        ...
        crackvision.errors.MosaicError: polygon 0 and polygon 1 are the same cell (duplicate polygons at (0.5, 0.5)); remove one
        """
        units = check_units(units)
        snap = _snap_distance(snap)
        rings, label = _polygon_rings(polygons, labels)
        sizes = np.array([len(r) for r in rings])
        pts = np.concatenate(rings)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # GEOS's warnings on degenerate input: the checks below say what is wrong
            if domain is not None:
                domain = as_domain(domain)
            if snap is None:
                extent = np.ptp(pts, axis=0).max() if domain is None else np.sqrt(domain.area)
                snap = SNAP_RTOL * extent
            nodes, index = snap_points(pts, snap)
            offsets = np.concatenate([[0], np.cumsum(sizes)])
            ring_lists = [index[offsets[k] : offsets[k + 1]] for k in range(len(rings))]
            ring_lists = insert_hanging_nodes(nodes, ring_lists, snap)
            cell_nodes, cell_offsets, kept = clean_rings(nodes, ring_lists, return_kept=True)
            source = np.flatnonzero(kept)  # the input polygon of each cell
            if len(source) < len(rings):
                _refuse_collapsed(rings, ~kept, snap, label)
            cell_label = lambda f: label(int(source[f]))  # noqa: E731
            if domain is None:
                ring_of = np.repeat(np.arange(len(cell_offsets) - 1), np.diff(cell_offsets))
                cells = shapely.polygons(shapely.linearrings(nodes[cell_nodes], indices=ring_of))
                try:
                    union = shapely.coverage_union_all(cells)
                except shapely.errors.GEOSException:
                    try:
                        union = shapely.union_all(cells)
                    except shapely.errors.GEOSException:
                        raise _polygon_error([rings[k] for k in source], None, cell_label) or MosaicError(
                            "the polygons cannot be merged into one region (GEOS failed); check them for "
                            "self-intersections") from None
                if not isinstance(union, Polygon) or not union.is_valid:
                    raise _polygon_error([rings[k] for k in source], None, cell_label) or MosaicError(
                        "the polygons do not form one connected region; pass domain= explicitly")
                domain = as_domain(union)
            mosaic = cls(nodes, cell_nodes, cell_offsets, domain=domain, units=units, interior=interior)
            problems = mosaic.problems(names=cell_label)
            if problems:
                raise _polygon_error([rings[k] for k in source], domain, cell_label) or MosaicError(
                    "the polygons do not make a valid mosaic: " + "; ".join(problems))
        return mosaic

    @classmethod
    def from_segments(cls, segments, *, domain, units: str = "1", interior=None,
                      snap: float | None = None) -> "Mosaic":
        """Build a mosaic from crack segments by noding them and walking the faces.

        The segments are clipped to the domain and noded together with the domain
        boundary (every intersection becomes a node, so crossing segments make an
        X); dead-end segments (spurs) and bridges (a crack with the same cell on
        both sides) are removed, since they bound no cell; the faces are then
        found by a half-edge walk. Faces in a hole of the domain are not cells.
        The mosaic returned passes :meth:`validate`.

        Parameters
        ----------
        segments : (S, 2, 2) array_like
            Segment end points ``[[x0, y0], [x1, y1]]``.
        domain : shapely.Polygon, (K, 2) array_like or bounds
        units : str
        interior : (F,) bool, optional
        snap : float, optional
            Merge distance for nodes; default 1e-9 times the domain's size.

        Raises
        ------
        MosaicError
            If a segment has zero length (not longer than `snap`) or non-finite
            coordinates, the segments enclose no cell, or the cells they make are
            not simple polygons (cracks that meet the domain boundary or each other
            at a single point, so that a cell touches itself there).

        Examples
        --------
        A box cut by a full-width crack and a half crack ending on it (a T):

        >>> m = Mosaic.from_segments([[[0, 1], [2, 1]], [[1, 1], [1, 2]]], domain=(0, 0, 2, 2))
        >>> sorted(m.cell_areas.tolist())
        [1.0, 1.0, 2.0]
        """
        units = check_units(units)
        snap = _snap_distance(snap)
        domain = as_domain(domain)
        seg = _float_array(segments, "segments")
        if seg.size == 0:
            seg = seg.reshape(0, 2, 2)
        if seg.ndim != 3 or seg.shape[1:] != (2, 2):
            raise MosaicError(f"segments must have shape (S, 2, 2), got {seg.shape}")
        finite = np.isfinite(seg).all(axis=(1, 2))
        if not finite.all():
            raise MosaicError(f"segment {int(np.argmin(finite))} has non-finite coordinates; remove NaN/inf segments")
        _check_magnitude(seg.reshape(-1, 2), "segments")
        if snap is None:
            snap = SNAP_RTOL * np.sqrt(domain.area)
        length = np.hypot(*(seg[:, 1] - seg[:, 0]).T)
        short = np.flatnonzero(~(length > snap))
        if len(short):
            k = int(short[0])
            raise MosaicError(
                f"{len(short)} segment(s) have zero length (first: segment {k}, from {_xy(seg[k, 0])} to "
                f"{_xy(seg[k, 1])}); remove them (a crack needs two distinct ends)"
            )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                lines = shapely.linestrings(seg.reshape(-1, 2), indices=np.repeat(np.arange(len(seg)), 2))
                boundary = domain.boundary
                clipped = shapely.intersection(lines, domain) if len(lines) else lines
                noded = shapely.union_all(np.concatenate([clipped, [boundary]]))
            except shapely.errors.GEOSException as exc:
                raise MosaicError(f"the segments cannot be noded ({exc}); check for nearly coincident cracks") from None
            parts = shapely.get_parts(noded)
            coords, idx = shapely.get_coordinates(parts, return_index=True)
            # every noded part is a polyline; take its consecutive pairs as edges
            same = idx[1:] == idx[:-1]
            a = coords[:-1][same]
            b = coords[1:][same]
            pts = np.concatenate([a, b])
            nodes, index = snap_points(pts, snap)
            ea, eb = index[: len(a)], index[len(a) :]
            keep = ea != eb
            edges = np.unique(np.sort(np.column_stack([ea[keep], eb[keep]]), axis=1), axis=0)
            cell_nodes, cell_offsets, nodes = cells_of_graph(nodes, edges, domain)
            mosaic = cls(nodes, cell_nodes, cell_offsets, domain=domain, units=units, interior=interior)
            problems = mosaic.problems()
            if problems:
                raise MosaicError(
                    "the segments do not make a valid mosaic (cracks that meet each other or the domain boundary at "
                    "a single point make a cell that touches itself there): " + "; ".join(problems)
                )
        return mosaic


# ---------------------------------------------------------------------------
# input checks of from_polygons (which polygon is wrong, and where)


def _polygon_rings(polygons, labels) -> tuple[list[np.ndarray], object]:
    """The vertex rings of the non-empty input polygons, and ``label(i)``, the caller's name of ring `i`.

    Refuses (MosaicError naming the polygon) what is no list of polygons, a polygon
    that is not one, fewer than three vertices, non-finite or too large coordinates.
    """
    if labels is not None:
        labels = [str(x) for x in labels]
    named = (lambda k: labels[k] if k < len(labels) else f"polygon {k}") if labels else (lambda k: f"polygon {k}")
    if polygons is None or isinstance(polygons, (str, bytes, shapely.Geometry, np.ndarray)) and (
            not isinstance(polygons, np.ndarray) or polygons.ndim == 0):
        raise MosaicError(f"polygons must be a list of polygons, got {type(polygons).__name__}")
    try:
        polygons = list(polygons)
    except TypeError:
        raise MosaicError(f"polygons must be a list of polygons, got {type(polygons).__name__}") from None
    # empty polygons (as clipping cells to a frame leaves) hold no cell and are skipped
    given = [k for k, poly in enumerate(polygons) if not (isinstance(poly, Polygon) and poly.is_empty)]
    label = lambda i: named(given[i])  # noqa: E731  (messages name the polygon as the caller numbered it)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # complex numbers and the like: refused, not silently truncated
        rings = [_polygon_ring(polygons[k], label, i) for i, k in enumerate(given)]
    if not rings:
        raise MosaicError("the mosaic is empty: no polygon was given")
    sizes = np.array([len(r) for r in rings])
    if (sizes < 3).any():
        k = int(np.argmax(sizes < 3))
        raise MosaicError(f"{label(k)} has {sizes[k]} vertices; a cell needs at least 3")
    pts = np.concatenate(rings)
    finite = np.isfinite(pts).all(axis=1)
    if not finite.all():
        k = int(np.searchsorted(np.cumsum(sizes), np.argmin(finite), side="right"))
        raise MosaicError(f"{label(k)} has non-finite coordinates; remove NaN/inf vertices")
    big = np.abs(pts).max(axis=1) > MAX_COORDINATE
    if big.any():
        k = int(np.searchsorted(np.cumsum(sizes), np.argmax(big), side="right"))
        _check_magnitude(rings[k], label(k))
    return rings, label


def _refuse_collapsed(rings: list[np.ndarray], lost: np.ndarray, snap: float, label) -> None:
    """MosaicError for a polygon that collapsed once snapped, unless it is a sliver thinner than `snap`.

    A polygon thinner than snap collapses and is merged away (`lost`: the rings that
    collapsed); anything else that collapses is refused.
    """
    lost = np.flatnonzero(lost)
    sizes = np.array([len(rings[k]) for k in lost])
    polys = shapely.polygons(shapely.linearrings(np.concatenate([rings[k] for k in lost]),
                                                 indices=np.repeat(np.arange(len(lost)), sizes)))
    valid = shapely.is_valid(polys)
    thin = valid & (shapely.area(polys) > 0) & (shapely.area(polys) <= snap * shapely.length(polys))
    if not thin.all():
        i = int(np.argmin(thin))
        k = int(lost[i])
        if not valid[i]:
            raise MosaicError(
                f"{label(k)} is not a simple polygon ({_point_reason(shapely.is_valid_reason(polys[i]))}); "
                "its outline must not cross or touch itself: fix the vertex order or split it")
        raise MosaicError(f"{label(k)} has zero area once vertices closer than {snap:.3g} are merged "
                          f"(at {_xy(rings[k][0])}); remove it or fix its vertices")


def _polygon_ring(poly, label, k: int) -> np.ndarray:
    """The (n, 2) vertices of input polygon `k` (not closed), or a MosaicError naming it by ``label(k)``.

    Called once per polygon: only what cannot be checked on all polygons at once is checked here.
    """
    if isinstance(poly, Polygon):
        if len(poly.interiors):
            raise MosaicError(f"{label(k)} has a hole; a cell must be a simple polygon")
        return np.asarray(poly.exterior.coords, dtype=float)[:-1, :2]
    if isinstance(poly, (shapely.Geometry, str, bytes)) or poly is None:
        kind = poly.geom_type if isinstance(poly, shapely.Geometry) else type(poly).__name__
        raise MosaicError(f"{label(k)} is a {kind}; a cell must be a Polygon or a (n, 2) array of vertices")
    try:
        xy = np.array(poly, dtype=np.float64)
    except (TypeError, ValueError, OverflowError, Warning) as exc:
        raise MosaicError(f"{label(k)} must be an array of numbers ({type(exc).__name__}: {exc})") from None
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise MosaicError(f"{label(k)} must be a shapely Polygon or a (n, 2) array, got shape {xy.shape}")
    if len(xy) > 1 and (xy[0] == xy[-1]).all():
        xy = xy[:-1]
    return xy


def _polygon_error(rings: list[np.ndarray], domain, label) -> MosaicError | None:
    """Why polygons do not tile `domain` (or their union), naming the first culprit and a point; None if not found.

    In order: a polygon that is not simple; two polygons that are the same cell or
    overlap; a polygon reaching outside the domain; a gap the cells leave. Only run
    once a mosaic has failed, so its cost does not matter.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        polys = shapely.polygons(shapely.linearrings(np.concatenate(rings), indices=np.repeat(
            np.arange(len(rings)), [len(r) for r in rings])))
        ok = shapely.is_valid(polys)
        if not ok.all():
            k = int(np.argmin(ok))
            return MosaicError(f"{label(k)} is not a simple polygon ({_point_reason(shapely.is_valid_reason(polys[k]))}); "
                               "its outline must not cross or touch itself: fix the vertex order or split it")
        area = shapely.area(polys)
        scale = np.sqrt(area.sum()) if domain is None else np.sqrt(domain.area)
        tiny = 1e-9 * scale**2
        i, j = shapely.STRtree(polys).query(polys, predicate="intersects")
        keep = i < j
        i, j = i[keep], j[keep]
        if len(i):
            both = shapely.intersection(polys[i], polys[j])
            over = np.flatnonzero(shapely.area(both) > tiny)
            if len(over):
                a, b = int(i[over[0]]), int(j[over[0]])
                where = _xy(shapely.get_coordinates(shapely.point_on_surface(both[over[0]]))[0])
                if shapely.equals(polys[a], polys[b]):
                    return MosaicError(f"{label(a)} and {label(b)} are the same cell (duplicate polygons at {where}); "
                                       "remove one")
                return MosaicError(f"{label(a)} and {label(b)} overlap (area {float(shapely.area(both[over[0]])):.3g} "
                                   f"at {where}); cells must meet only along their sides")
        if domain is not None:
            out = shapely.difference(polys, domain)
            far = np.flatnonzero(shapely.area(out) > tiny)
            if len(far):
                k = int(far[0])
                where = _xy(shapely.get_coordinates(shapely.point_on_surface(out[k]))[0])
                return MosaicError(f"{label(k)} is not inside the domain (it reaches out at {where}); give a domain "
                                   "that contains every cell, or none (the union of the cells is then the domain)")
            gap = shapely.difference(domain, shapely.union_all(polys))
            if gap.area > tiny:
                parts = shapely.get_parts(gap)
                big = parts[int(np.argmax(shapely.area(parts)))]
                where = _xy(shapely.get_coordinates(shapely.point_on_surface(big))[0])
                return MosaicError(f"the cells do not fill the domain: a gap of area {gap.area:.3g} at {where}; "
                                   "trace every cell of the domain, or give no domain (the union of the cells is "
                                   "then the domain)")
    return None


