"""Exact synthetic mosaics with known metrics.

Lattices (regular hexagons, squares, equilateral triangles, running-bond bricks)
of any size, rotation and offset, and random mosaics (Poisson–Voronoi and
Lloyd-converged centroidal Voronoi in a box). Each function returns a
:class:`~crackvision.mosaic.Mosaic`. The tests compare their metrics with the
values that mathematics gives (``docs/metrics.md``); the image module renders them
into photo-like images with a known answer.

Two ways to size a lattice:

- ``nx, ny`` given, ``domain`` not: ``nx × ny`` whole cells, the domain being
  their union; the outer ring of cells touches the domain boundary and is not
  interior.
- ``domain`` given: the lattice, rotated by ``rotation`` degrees about the
  origin and then shifted by ``offset``, covers the domain and is clipped to it.
"""

from __future__ import annotations

import itertools
import numbers

import numpy as np
import shapely
from scipy.spatial import Voronoi
from shapely.geometry import Polygon

from .errors import ParameterError
from .mosaic import Mosaic, as_domain, check_units
from .planar import clean_flat_rings

__all__ = [
    "hexagon_lattice",
    "square_lattice",
    "triangle_lattice",
    "brick_wall",
    "poisson_voronoi",
    "centroidal_voronoi",
    "voronoi_mosaic",
    "MAX_CELLS",
]

# Synthetic mosaics with more cells than this are refused (they would take minutes and gigabytes).
MAX_CELLS = 10**7

SQ3 = np.sqrt(3.0)


def _rng(rng) -> np.random.Generator:
    if not (rng is None or isinstance(rng, np.random.Generator)
            or (isinstance(rng, numbers.Integral) and not isinstance(rng, (bool, np.bool_)) and rng >= 0)):
        raise ParameterError(f"rng must be None, an integer >= 0 or a numpy.random.Generator, got {rng!r}")
    return np.random.default_rng(rng)


def _count(name: str, value, *, least: int = 1) -> int:
    """A whole number of cells: an integer (or a float equal to one), at least `least`, at most MAX_CELLS."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    if ok and not isinstance(value, numbers.Integral):
        ok = bool(np.isfinite(value)) and float(value).is_integer()
    if not ok:
        raise ParameterError(f"{name} must be a whole number, got {value!r}")
    value = int(value)
    if not least <= value <= MAX_CELLS:
        raise ParameterError(f"{name} must be from {least} to {MAX_CELLS:.0e}, got {value}")
    return value


def _finite(name: str, value) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)) or not np.isfinite(value):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _offset(offset) -> np.ndarray:
    try:
        b = np.asarray(offset, dtype=float)
    except (TypeError, ValueError):
        b = None
    if b is None or b.shape != (2,) or not np.isfinite(b).all() or isinstance(offset, str):
        raise ParameterError(f"offset must be a finite (dx, dy) pair, got {offset!r}")
    return b


def _rotation(deg: float) -> np.ndarray:
    t = np.deg2rad(deg)
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def _check_counts(nx, ny):
    nx = None if nx is None else _count("nx", nx)
    ny = None if ny is None else _count("ny", ny)
    if nx is None or ny is None:
        raise ParameterError("give both nx and ny (whole cells), or a domain to cover")
    if nx * ny > MAX_CELLS:
        raise ParameterError(f"nx * ny = {nx * ny:.3g} cells, more than {MAX_CELLS:.0e}")
    return nx, ny


def _positive(name, value):
    ok = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    if not (ok and np.isfinite(value) and value > 0):
        raise ParameterError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def _index_range(domain: Polygon, rotation: float, offset, cell_w: float, cell_h: float):
    """Index ranges of a lattice (pitch cell_w × cell_h) that cover a domain in lattice coordinates."""
    corners = np.asarray(domain.exterior.coords) - _offset(offset)
    local = corners @ _rotation(_finite("rotation", rotation))  # rotate back: R^T applied to row vectors
    lo, hi = local.min(axis=0), local.max(axis=0)
    n = (hi[0] - lo[0]) / cell_w * (hi[1] - lo[1]) / cell_h
    if not n <= MAX_CELLS:
        raise ParameterError(f"the domain holds about {n:.3g} cells of this size, more than {MAX_CELLS:.0e}; "
                             "use larger cells or a smaller domain")
    i0, i1 = int(np.floor(lo[0] / cell_w)) - 2, int(np.ceil(hi[0] / cell_w)) + 2
    j0, j1 = int(np.floor(lo[1] / cell_h)) - 2, int(np.ceil(hi[1] / cell_h)) + 2
    return range(i0, i1 + 1), range(j0, j1 + 1)


def _place(rings: list[np.ndarray], *, rotation: float, offset, domain, units: str) -> Mosaic:
    """Rotate and shift lattice cells, clip them to the domain if given, build the mosaic."""
    R = _rotation(_finite("rotation", rotation))
    b = _offset(offset)
    check_units(units)
    rings = [r @ R.T + b for r in rings]
    if domain is None:
        return Mosaic.from_polygons(rings, units=units)
    dom = as_domain(domain)
    polys = shapely.polygons(rings)
    keep = shapely.intersects(polys, dom)
    clipped = shapely.intersection(polys[keep], dom, grid_size=None)
    cells = [p for p in shapely.get_parts(clipped) if isinstance(p, Polygon) and p.area > 0]
    return Mosaic.from_polygons(cells, domain=dom, units=units)


def hexagon_lattice(nx: int | None = None, ny: int | None = None, *, side: float = 1.0, rotation: float = 0.0,
                    offset=(0.0, 0.0), domain=None, units: str = "1") -> Mosaic:
    """A honeycomb of regular hexagons (flat-topped before rotation).

    Parameters
    ----------
    nx, ny : int, optional
        Columns and rows of whole hexagons (when `domain` is not given).
    side : float
        Side length; a hexagon's area is ``3√3/2 side²``.
    rotation : float
        Degrees, counter-clockwise, about the origin.
    offset : (2,) float
        Shift applied after the rotation.
    domain : optional
        Region to cover and clip to (shapely polygon, ring or bounds).
    units : str

    Examples
    --------
    >>> m = hexagon_lattice(5, 4)
    >>> m.n_cells, int(m.interior.sum())
    (20, 6)
    >>> round(float(m.cell_areas[0]), 6) == round(1.5 * 3 ** 0.5, 6)
    True
    """
    side = _positive("side", side)
    ang = np.deg2rad(np.arange(6) * 60.0)
    hexagon = side * np.column_stack([np.cos(ang), np.sin(ang)])
    dx, dy = 1.5 * side, SQ3 * side
    if domain is None:
        nx, ny = _check_counts(nx, ny)
        ii, jj = range(nx), range(ny)
    else:
        ii, jj = _index_range(as_domain(domain), rotation, offset, dx, dy)
    rings = [hexagon + [dx * i, dy * (j + 0.5 * (i % 2))] for i in ii for j in jj]
    return _place(rings, rotation=rotation, offset=offset, domain=domain, units=units)


def square_lattice(nx: int | None = None, ny: int | None = None, *, side: float = 1.0, rotation: float = 0.0,
                   offset=(0.0, 0.0), domain=None, units: str = "1") -> Mosaic:
    """A grid of squares.

    Examples
    --------
    >>> m = square_lattice(4, 3, side=2.0)
    >>> m.n_cells, int(m.interior.sum()), float(m.cell_areas.sum())
    (12, 2, 48.0)
    """
    side = _positive("side", side)
    sq = side * np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    if domain is None:
        nx, ny = _check_counts(nx, ny)
        ii, jj = range(nx), range(ny)
    else:
        ii, jj = _index_range(as_domain(domain), rotation, offset, side, side)
    rings = [sq + [side * i, side * j] for i in ii for j in jj]
    return _place(rings, rotation=rotation, offset=offset, domain=domain, units=units)


def triangle_lattice(nx: int | None = None, ny: int | None = None, *, side: float = 1.0, rotation: float = 0.0,
                     offset=(0.0, 0.0), domain=None, units: str = "1") -> Mosaic:
    """Equilateral triangles, six around each node; `nx` triangles per row (up and down alternate).

    Examples
    --------
    >>> m = triangle_lattice(8, 4)
    >>> m.n_cells
    32
    """
    side = _positive("side", side)
    h = SQ3 / 2 * side
    if domain is None:
        nx, ny = _check_counts(nx, ny)
        cells = [(k // 2, j, k % 2) for j in range(ny) for k in range(nx)]
    else:
        ii, jj = _index_range(as_domain(domain), rotation, offset, side, h)
        cells = [(i, j, kind) for j in jj for i in ii for kind in (0, 1)]
    rings = []
    for i, j, kind in cells:
        a = side * (i + 0.5 * (j % 2))
        y0, y1 = h * j, h * (j + 1)  # each row's heights computed once, so rows meet exactly
        if kind == 0:
            rings.append(np.array([[a, y0], [a + side, y0], [a + 0.5 * side, y1]]))
        else:
            rings.append(np.array([[a + 0.5 * side, y1], [a + side, y0], [a + 1.5 * side, y1]]))
    return _place(rings, rotation=rotation, offset=offset, domain=domain, units=units)


def brick_wall(nx: int | None = None, ny: int | None = None, *, width: float = 2.0, height: float = 1.0,
               rotation: float = 0.0, offset=(0.0, 0.0), domain=None, units: str = "1") -> Mosaic:
    """Running-bond bricks ``width × height``; odd rows shifted by half a brick.

    With `nx`, `ny`: a rectangle ``nx·width × ny·height``, odd rows closed by half
    bricks at both ends. Every node is a T; interior bricks have
    λ = π·w·h / (w + h)².

    Examples
    --------
    >>> m = brick_wall(4, 3)
    >>> m.n_cells, float(m.cell_areas.sum())
    (13, 24.0)
    """
    w = _positive("width", width)
    h = _positive("height", height)
    if domain is None:
        nx, ny = _check_counts(nx, ny)
        rings = []
        for j in range(ny):
            y0, y1 = h * j, h * (j + 1)
            if j % 2 == 0:
                xs = w * np.arange(nx + 1)
            else:
                xs = np.concatenate([[0.0], w * (np.arange(nx) + 0.5), [w * nx]])
            for a, b_ in zip(xs[:-1], xs[1:]):
                rings.append(np.array([[a, y0], [b_, y0], [b_, y1], [a, y1]]))
        return _place(rings, rotation=rotation, offset=offset, domain=None, units=units)
    ii, jj = _index_range(as_domain(domain), rotation, offset, w, h)
    rings = []
    for j in jj:
        shift = 0.5 * w * (j % 2)
        for i in ii:
            a = w * i + shift
            rings.append(np.array([[a, h * j], [a + w, h * j], [a + w, h * (j + 1)], [a, h * (j + 1)]]))
    return _place(rings, rotation=rotation, offset=offset, domain=domain, units=units)


# ---------------------------------------------------------------------------
# Voronoi mosaics in a box


def voronoi_mosaic(points, *, domain, units: str = "1") -> Mosaic:
    """The Voronoi mosaic of `points` clipped exactly to a rectangular `domain`.

    The points are mirrored across the four sides of the box, so every cell of
    an original point is finite and the box sides are Voronoi edges.

    Parameters
    ----------
    points : (M, 2) array_like
        Generators strictly inside the box.
    domain : (xmin, ymin, xmax, ymax) or a rectangular shapely polygon

    Examples
    --------
    >>> m = voronoi_mosaic([[1, 1], [3, 1], [1, 3], [3, 3]], domain=(0, 0, 4, 4))
    >>> m.cell_areas.tolist()
    [4.0, 4.0, 4.0, 4.0]
    """
    dom = as_domain(domain)
    if not np.isclose(dom.area, shapely.envelope(dom).area, rtol=1e-12):
        raise ParameterError("voronoi_mosaic needs a rectangular (axis-aligned) domain")
    x0, y0, x1, y1 = dom.bounds
    check_units(units)
    try:
        p = np.asarray(points, dtype=float) if not isinstance(points, (str, bytes)) else np.zeros(0)
    except (TypeError, ValueError):
        p = np.zeros(0)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ParameterError("points must be an (M, 2) array of numbers with M >= 2")
    if len(p) > MAX_CELLS:
        raise ParameterError(f"{len(p)} generators, more than {MAX_CELLS:.0e}")
    inside = (p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1)
    if not inside.all():
        raise ParameterError("every generator must lie strictly inside the box")
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    tol = 1e-9 * max(x1 - x0, y1 - y0)
    # Mirror the generators across the four sides, so that the sides are Voronoi
    # edges. Mirroring only those near a side is enough when every cell stays in
    # the box; otherwise mirror all of them.
    spacing = np.sqrt((x1 - x0) * (y1 - y0) / len(p))
    for reach in (6.0 * spacing, np.inf):
        parts = [p]
        for k, val in ((0, x0), (0, x1), (1, y0), (1, y1)):
            near = p[np.abs(p[:, k] - val) < reach].copy()
            near[:, k] = 2 * val - near[:, k]
            parts.append(near)
        # work in coordinates centred on the box, for qhull's precision
        vor = Voronoi(np.concatenate(parts) - c)
        verts = vor.vertices + c
        regions = [vor.regions[r] for r in vor.point_region[: len(p)]]
        sizes = np.fromiter(map(len, regions), dtype=np.int64, count=len(regions))
        flat = np.fromiter(itertools.chain.from_iterable(regions), dtype=np.int64, count=int(sizes.sum()))
        if (flat >= 0).all():
            v = verts[flat]
            if ((v[:, 0] > x0 - tol) & (v[:, 0] < x1 + tol) & (v[:, 1] > y0 - tol) & (v[:, 1] < y1 + tol)).all():
                break
    else:  # pragma: no cover - full mirroring always bounds the cells
        raise ParameterError("a Voronoi cell is unbounded; are two generators identical?")
    # snap vertices that lie on the box sides onto them exactly
    for k, val in ((0, x0), (0, x1), (1, y0), (1, y1)):
        verts[np.abs(verts[:, k] - val) < tol, k] = val
    cell_nodes, cell_offsets = clean_flat_rings(verts, flat, sizes)
    used = np.zeros(len(verts), bool)
    used[cell_nodes] = True
    remap = np.cumsum(used) - 1
    return Mosaic(verts[used], remap[cell_nodes], cell_offsets, domain=dom, units=units)


def _box(size) -> tuple[float, float, float, float]:
    if isinstance(size, numbers.Real) or (isinstance(size, np.ndarray) and size.ndim == 0):
        L = _positive("size", size if isinstance(size, numbers.Real) else size.item())
        return (0.0, 0.0, L, L)
    try:
        b = np.asarray(size, dtype=float) if not isinstance(size, (str, bytes)) else None
    except (TypeError, ValueError):
        b = None
    if b is not None and b.shape == (2,):
        return (0.0, 0.0, _positive("size[0]", b[0]), _positive("size[1]", b[1]))
    if b is not None and b.shape == (4,):
        if not (np.isfinite(b).all() and b[2] > b[0] and b[3] > b[1]):
            raise ParameterError(f"size (xmin, ymin, xmax, ymax) must be finite with xmin < xmax, ymin < ymax, "
                                 f"got {tuple(b.tolist())}")
        return tuple(b.tolist())
    raise ParameterError(f"size must be L, (Lx, Ly) or (xmin, ymin, xmax, ymax), got {size!r}")


def poisson_voronoi(n_cells: int, *, size=1.0, rng=None, units: str = "1") -> Mosaic:
    """The Voronoi mosaic of `n_cells` uniform random points in a box.

    Parameters
    ----------
    n_cells : int
    size : float, (Lx, Ly) or (xmin, ymin, xmax, ymax)
        The box; a float L means ``[0, L]²``.
    rng : None, int or numpy.random.Generator

    Examples
    --------
    >>> m = poisson_voronoi(200, size=10.0, rng=1)
    >>> m.n_cells, round(float(m.cell_areas.sum()), 9)
    (200, 100.0)
    """
    n_cells = _count("n_cells", n_cells, least=2)
    x0, y0, x1, y1 = _box(size)
    check_units(units)
    g = _rng(rng)
    pts = np.column_stack([g.uniform(x0, x1, n_cells), g.uniform(y0, y1, n_cells)])
    return voronoi_mosaic(pts, domain=(x0, y0, x1, y1), units=units)


def centroidal_voronoi(n_cells: int, *, size=1.0, rng=None, tol: float = 1e-10, max_iter: int = 20000,
                       relaxation: float = 1.8, units: str = "1") -> Mosaic:
    """A centroidal Voronoi mosaic (CVT) by over-relaxed Lloyd iteration from random points.

    Each step moves every generator x towards its cell's centroid c:
    x ← x + ω (c − x). ω = 1 is Lloyd's method; ω ≈ 1.8 reaches the same fixed
    point (x = c) in about a quarter of the steps. Iterates until every
    generator moves less than ``tol · sqrt(area / n_cells)`` in one step, so the
    returned cells' centroids coincide with their generators to that tolerance.

    Parameters
    ----------
    n_cells : int
    size : float, (Lx, Ly) or (xmin, ymin, xmax, ymax)
    rng : None, int or numpy.random.Generator
    tol : float
        Relative convergence tolerance.
    max_iter : int
    relaxation : float
        ω in (0, 2).

    Examples
    --------
    >>> m = centroidal_voronoi(30, size=1.0, rng=0, tol=1e-8)
    >>> m.n_cells
    30
    """
    x0, y0, x1, y1 = _box(size)
    box_ = (x0, y0, x1, y1)
    g = _rng(rng)
    n = _count("n_cells", n_cells, least=2)
    check_units(units)
    if not (0 < _finite("relaxation", relaxation) < 2):
        raise ParameterError(f"relaxation must be in (0, 2), got {relaxation}")
    if not _positive("tol", tol) < 1:
        raise ParameterError(f"tol must be a relative tolerance in (0, 1), got {tol}")
    max_iter = _count("max_iter", max_iter)
    spacing = np.sqrt((x1 - x0) * (y1 - y0) / n)
    step_tol = tol * spacing
    margin = 1e-9 * spacing
    pts = np.column_stack([g.uniform(x0, x1, n), g.uniform(y0, y1, n)])
    for _ in range(int(max_iter)):
        c = np.array(voronoi_mosaic(pts, domain=box_, units=units).cell_centroids)
        if np.abs(c - pts).max() < step_tol:
            break
        pts = pts + relaxation * (c - pts)
        pts[:, 0] = np.clip(pts[:, 0], x0 + margin, x1 - margin)
        pts[:, 1] = np.clip(pts[:, 1], y0 + margin, y1 - margin)
    return voronoi_mosaic(pts, domain=box_, units=units)
