"""The metrics of a crack mosaic, the same for photos and simulations.

Definitions (``docs/metrics.md``): corners with tolerance τ; the node and cell
corner degrees and the topology–geometry tuple (n, v, D, λ); the Delaunay
emptiness p of the centroid triangulation; the Hausdorff distance d_H between
the crack network and the centroidal Voronoi diagram; T/Y/X junctions and the
junction-angle histogram; the crack energy E = γΣA + ηL and the geometrical
energy ε; bootstrap confidence intervals.

All cell statistics are over interior cells, all node statistics over interior
nodes (:attr:`Mosaic.interior`, :attr:`Mosaic.interior_nodes`).

:func:`compute_metrics` computes everything and returns a :class:`MosaicMetrics`;
the functions it calls are public for those who need one quantity.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from .errors import MosaicError, ParameterError
from .hausdorff import (DEFAULT_DELTA_REL, DEFAULT_MEAN_SPACING_REL, HausdorffResult, hausdorff_to_voronoi,
                        segment_hausdorff)
from .mosaic import Mosaic, interior_frame
from .resolution import Resolved, at_resolution
from .schema import MOSAIC, SCHEMA_VERSION, json_metrics, metric_record, unit_of

__all__ = [
    "DEFAULT_TAU",
    "compute_metrics",
    "MosaicMetrics",
    "corner_mask",
    "node_corner_degree",
    "cell_corner_degree",
    "cell_regularity",
    "cell_regularity_bound",
    "cell_roundness",
    "cell_roundness_bias",
    "junction_types",
    "junction_angles",
    "junction_angle_histogram",
    "delaunay_emptiness",
    "DelaunayEmptiness",
    "hausdorff_to_voronoi",
    "HausdorffResult",
    "segment_hausdorff",
    "crack_length",
    "crack_energy",
    "geometric_energy",
    "hexagon_energy_constant",
    "fit_energy_power_law",
    "fit_energy",
    "PowerLawFit",
    "bootstrap_ci",
    "cell_table",
    "node_table",
]

DEFAULT_TAU = 10.0  # degrees
DEFAULT_EPS_P = 0.01  # p: a centroid is inside a circumcircle when closer than r (1 - ε_p)
DEFAULT_ANGLE_BIN = 5.0  # degrees


def _check_mosaic(mosaic, function: str) -> None:
    """Refuse anything but a Mosaic as the data argument, with the package's error."""
    if not isinstance(mosaic, Mosaic):
        raise ParameterError(f"{function} needs a Mosaic, got {type(mosaic).__name__}; build one with "
                             "Mosaic.from_polygons, Mosaic.from_segments or crackvision.io.read_mosaic")


def _is_real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _real(name: str, x, *, lo: float = -np.inf, hi: float = np.inf, lo_open: bool = False, hi_open: bool = False,
          what: str = "a finite number") -> float:
    """`x` as a float if it is a real number (not a bool or string) in the range; else a ParameterError."""
    ok = _is_real(x) and np.isfinite(x)
    if ok:
        x = float(x)
        ok = (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi)
    if not ok:
        raise ParameterError(f"{name} must be {what}, got {x!r}")
    return x


def _tau_rad(tau: float) -> float:
    _real("tau", tau, lo=0, hi=180, hi_open=True, what="an angle in degrees in [0, 180)")
    return np.deg2rad(float(tau))


def _check_eps_p(eps_p) -> None:
    _real("eps_p", eps_p, lo=0, hi=1, hi_open=True, what="a relative tolerance in [0, 1)")


# Resamples above this are refused: no interval needs them, and they cost memory and time.
MAX_N_BOOT = 10**7


def _check_options(*, r_min, delta, mean_spacing, n_boot, ci_level, rng, gamma, eta, angle_bin, hausdorff,
                   ci_method) -> None:
    """The options of :func:`compute_metrics`, checked at the door."""
    _real("r_min", r_min, lo=0, what="a length >= 0 in mosaic units")
    for name, x in (("delta", delta), ("mean_spacing", mean_spacing)):
        if x is not None:
            _real(name, x, lo=0, lo_open=True, what="a positive length in mosaic units, or None")
    if isinstance(n_boot, (bool, np.bool_)) or not isinstance(n_boot, numbers.Integral) or not (
            n_boot == 0 or 2 <= n_boot <= MAX_N_BOOT):
        raise ParameterError(f"n_boot must be an integer: 0 (no intervals) or 2 to {MAX_N_BOOT:.0e}, got {n_boot!r}")
    _real("ci_level", ci_level, lo=0, hi=1, lo_open=True, hi_open=True, what="a confidence level in (0, 1)")
    if not (rng is None or isinstance(rng, np.random.Generator)
            or (isinstance(rng, numbers.Integral) and not isinstance(rng, (bool, np.bool_)) and rng >= 0)):
        raise ParameterError(f"rng must be None, an integer >= 0 or a numpy.random.Generator, got {rng!r}")
    _real("gamma", gamma)
    _real("eta", eta)
    _real("angle_bin", angle_bin, lo=0, hi=360, lo_open=True, what="a bin width in (0, 360] degrees")
    if not isinstance(hausdorff, (bool, np.bool_)):
        raise ParameterError(f"hausdorff must be True or False, got {hausdorff!r}")
    if ci_method not in ("auto", "bootstrap", "normal"):
        raise ParameterError(f"ci_method must be 'auto', 'bootstrap' or 'normal', got {ci_method!r}")


# ---------------------------------------------------------------------------
# corners and (n, v, D, λ)


def corner_mask(mosaic: Mosaic, *, tau: float = DEFAULT_TAU) -> np.ndarray:
    """Whether each ring entry is a corner of its cell: interior angle < 180° − τ.

    Parameters
    ----------
    mosaic : Mosaic
    tau : float
        Tolerance in degrees (default 10).

    Returns
    -------
    (K,) bool, aligned with ``mosaic.cell_nodes``.

    Examples
    --------
    >>> from crackvision.synth import brick_wall
    >>> m = brick_wall(4, 3)
    >>> int(corner_mask(m)[m.cell_offsets[5]:m.cell_offsets[6]].sum())   # an interior brick
    4
    """
    _check_mosaic(mosaic, 'corner_mask')
    return mosaic.corner_angles < np.pi - _tau_rad(tau)


def node_corner_degree(mosaic: Mosaic, *, tau: float = DEFAULT_TAU) -> np.ndarray:
    """(V,) int: for each node, the number of incident cells of which it is a corner (n_k)."""
    _check_mosaic(mosaic, 'node_corner_degree')
    corner = corner_mask(mosaic, tau=tau)
    return np.bincount(mosaic.cell_nodes[corner], minlength=mosaic.n_nodes)


def cell_corner_degree(mosaic: Mosaic, *, tau: float = DEFAULT_TAU) -> np.ndarray:
    """(F,) int: for each cell, its number of corners (v_N)."""
    _check_mosaic(mosaic, 'cell_corner_degree')
    corner = corner_mask(mosaic, tau=tau).astype(np.int64)
    return np.add.reduceat(corner, mosaic.cell_offsets[:-1])


def cell_regularity(mosaic: Mosaic, *, tau: float = DEFAULT_TAU) -> np.ndarray:
    """(F,) D_N = 1 / (1 + Σ |θ_i − (v_N − 2)π / v_N|) over the cell's corners.

    1 for a regular polygon. A cell with no corner (possible only for a degenerate
    sliver at large τ) gets D_N = 1 / (1 + 0) = 1 rather than NaN.

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> m = hexagon_lattice(3, 3)
    >>> np.allclose(cell_regularity(m), 1.0)
    True
    """
    _check_mosaic(mosaic, 'cell_regularity')
    _, dev = _corner_deviations(mosaic, tau)
    return 1.0 / (1.0 + np.add.reduceat(dev, mosaic.cell_offsets[:-1]))


def _corner_deviations(mosaic: Mosaic, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(K,) bool corners and (K,) |θ − (v_N − 2)π / v_N| at each ring entry (0 where it is no corner)."""
    corner = corner_mask(mosaic, tau=tau)
    v = np.add.reduceat(corner.astype(np.int64), mosaic.cell_offsets[:-1])
    ideal = np.where(v > 0, (v - 2) * np.pi / np.maximum(v, 1), 0.0)
    return corner, np.where(corner, np.abs(mosaic.corner_angles - ideal[mosaic.corner_cell]), 0.0)


def _node_sigma(node_sigma) -> float:
    """`node_sigma` as a float if it is a finite length >= 0; else a ParameterError."""
    if not (_is_real(node_sigma) and np.isfinite(node_sigma) and node_sigma >= 0):
        raise ParameterError(f"node_sigma must be a finite length >= 0 (mosaic units), got {node_sigma!r}")
    return float(node_sigma)


#: Standard deviations of a cell's summed angle errors that :func:`cell_regularity_bound` allows beyond their mean.
BOUND_SDS = 3.0


def cell_regularity_bound(mosaic: Mosaic, node_sigma: float, *, tau: float = DEFAULT_TAU) -> np.ndarray:
    """(F,) the largest D_N that nodes placed with error `node_sigma` allow: D_N's value without that error, at most.

    A node error of σ per axis (independent, in mosaic units) turns the corner angle
    θ between ring edges of lengths l₁ (to the next node) and l₂ (from the previous
    one) by an error e of variance s² = σ² (2/l₁² + 2/l₂² − 2 cos θ / (l₁ l₂)) (the
    three nodes' displacements across the two edges). A measured deviation |δ + e|
    is at least the error-free |δ| less |e|, so a cell's error-free sum of angle
    deviations is at least the measured one less Σ|e|. For normal errors Σ|e| has
    mean Σ s √(2/π) and variance Σ s² (1 − 2/π) (taken as independent); the bound
    is D_N with the measured sum lowered by that mean and BOUND_SDS = 3 standard
    deviations (at least 0). A cell's angle errors are correlated through its shared
    nodes, so the error-free D_N exceeds the bound for 1-3 % of the cells of jittered
    lattices and Poisson-Voronoi mosaics (the tests), not the 0.1 % of independent errors.
    The error lowers D_N on average (E|δ + e| ≥ |δ|): the error-free D lies between
    the measured D and the bound's mean. σ = 0 gives D_N itself.

    Examples
    --------
    A square lattice, the nodes of its inner corners displaced by 0.05 of a side:
    D falls well below 1, and the bound recovers most of it.

    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(12, 12)
    >>> rng = np.random.default_rng(1)
    >>> inner = m.interior_nodes
    >>> nodes = m.nodes.copy(); nodes[inner] += rng.normal(0, 0.05, (inner.sum(), 2))
    >>> noisy = m.with_nodes(nodes)
    >>> inside = noisy.interior
    >>> d, bound = cell_regularity(noisy)[inside].mean(), cell_regularity_bound(noisy, 0.05)[inside].mean()
    >>> bool(d < 0.85 < 0.95 < bound <= 1.0)
    True
    """
    _check_mosaic(mosaic, 'cell_regularity_bound')
    sigma = _node_sigma(node_sigma)
    if sigma == 0:
        return cell_regularity(mosaic, tau=tau)
    corner, dev = _corner_deviations(mosaic, tau)
    theta = mosaic.corner_angles
    vec = mosaic.edge_vectors
    prev = mosaic.ring_prev
    tiny = np.finfo(float).tiny
    l1 = np.maximum(np.hypot(vec[:, 0], vec[:, 1]), tiny)
    l2 = l1[prev]
    with np.errstate(over="ignore", invalid="ignore"):
        s = sigma * np.sqrt(np.maximum(2 / l1**2 + 2 / l2**2 - 2 * np.cos(theta) / (l1 * l2), 0.0))
    s = np.where(corner, np.nan_to_num(s, nan=np.inf, posinf=np.inf), 0.0)
    offsets = mosaic.cell_offsets[:-1]
    mean = np.add.reduceat(s, offsets) * np.sqrt(2.0 / np.pi)
    with np.errstate(invalid="ignore"):
        sd = np.sqrt(np.add.reduceat(s * s, offsets) * (1.0 - 2.0 / np.pi))
    lowered = np.add.reduceat(dev, offsets) - mean - BOUND_SDS * sd
    return 1.0 / (1.0 + np.maximum(np.nan_to_num(lowered, nan=-np.inf), 0.0))


def cell_roundness(mosaic: Mosaic) -> np.ndarray:
    """(F,) λ_N = 4π A / l² of each cell's chord polygon (1 for a circle, π/4 for a square)."""
    _check_mosaic(mosaic, 'cell_roundness')
    return 4.0 * np.pi * mosaic.cell_areas / mosaic.cell_perimeters**2


def cell_roundness_bias(mosaic: Mosaic, node_sigma: float) -> np.ndarray:
    """(F,) the expected shift of each cell's λ_N from node errors of `node_sigma` per axis (second order; ≤ 0 mostly).

    For independent errors of variance σ² in every node coordinate the mean shift of
    a smooth function of the nodes is σ²/2 times its Laplacian, to second order in
    σ over the edge lengths. For λ = 4πA/P² the area's Laplacian is 0 (the shoelace
    sum is linear in each coordinate), the perimeter's is Σ 2/l over the edges, and

        Δλ = 4π (−4 ∇A·∇P / P³ − 2 A ΔP / P³ + 6 A |∇P|² / P⁴),

    with ∇ᵢP = u_{i−1} − u_i (the unit vectors of the edges into and out of node i)
    and ∇ᵢA half the vector from its previous to its next node turned outwards. Node
    errors lengthen the perimeter on average, so they lower λ: its error-free value
    is expected at λ_N less this shift. σ = 0 gives 0.

    Examples
    --------
    A unit square's λ = π/4 falls by σ²/2 · Δλ, with ∇A·∇P = 4 · (√2/2 · √2),
    |∇P|² = 4 · 2 and ΔP = 4 · 2: Δλ = 4π (−4·4/64 − 2·8/64 + 6·8/256) = −5π/4.

    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(3, 3)
    >>> bool(np.allclose(cell_roundness_bias(m, 0.01), 0.5 * 0.01**2 * -5 * np.pi / 4))
    True
    """
    _check_mosaic(mosaic, 'cell_roundness_bias')
    sigma = _node_sigma(node_sigma)
    if sigma == 0:
        return np.zeros(mosaic.n_cells)
    nodes, ring, nxt = mosaic.nodes, mosaic.cell_nodes, mosaic.ring_next
    prev = mosaic.ring_prev
    offsets = mosaic.cell_offsets[:-1]
    vec = mosaic.edge_vectors
    length = np.maximum(np.hypot(vec[:, 0], vec[:, 1]), np.finfo(float).tiny)
    unit = vec / length[:, None]
    grad_p = unit[prev] - unit
    after, before = nodes[ring[nxt]], nodes[ring[prev]]
    turn = np.sign(mosaic.cell_signed_areas)[mosaic.corner_cell]
    grad_a = 0.5 * turn[:, None] * np.column_stack([after[:, 1] - before[:, 1], before[:, 0] - after[:, 0]])
    area, perim = mosaic.cell_areas, mosaic.cell_perimeters
    dot = np.add.reduceat((grad_a * grad_p).sum(axis=1), offsets)
    grad_p2 = np.add.reduceat((grad_p * grad_p).sum(axis=1), offsets)
    lap_p = np.add.reduceat(2.0 / length, offsets)
    lap = 4.0 * np.pi * (-4.0 * dot / perim**3 - 2.0 * area * lap_p / perim**3 + 6.0 * area * grad_p2 / perim**4)
    return 0.5 * sigma**2 * lap


def junction_types(mosaic: Mosaic, *, tau: float = DEFAULT_TAU) -> np.ndarray:
    """(V,) str: ``'X'`` (four or more cells), ``'Y'`` (n_k = 3), ``'T'``, or ``''`` (fewer than three cells).

    Examples
    --------
    >>> from crackvision.synth import brick_wall, square_lattice
    >>> m = brick_wall(6, 6)
    >>> sorted(set(junction_types(m)[m.interior_nodes].tolist()))
    ['T']
    >>> s = square_lattice(4, 4)
    >>> sorted(set(junction_types(s)[s.interior_nodes].tolist()))
    ['X']
    """
    _check_mosaic(mosaic, 'junction_types')
    nk = node_corner_degree(mosaic, tau=tau)
    k = mosaic.node_cell_counts
    out = np.full(mosaic.n_nodes, "", dtype="<U1")
    out[k >= 3] = "T"
    out[(k == 3) & (nk == 3)] = "Y"
    out[k >= 4] = "X"
    return out


def junction_angles(mosaic: Mosaic) -> np.ndarray:
    """(J,) degrees: the angles of the incident cells at every interior node.

    A T-junction contributes 90°, 90° and 180° (for a perfect T); a Y three
    angles near 120°.
    """
    _check_mosaic(mosaic, 'junction_angles')
    entries = mosaic.interior_nodes[mosaic.cell_nodes]
    return np.rad2deg(mosaic.corner_angles[entries])


def junction_angle_histogram(mosaic: Mosaic, *, bin_width: float = DEFAULT_ANGLE_BIN) -> tuple[np.ndarray, np.ndarray]:
    """Histogram of :func:`junction_angles` on [0°, 360°].

    Returns
    -------
    counts : (B,) int
    bin_edges : (B + 1,) float, degrees

    Examples
    --------
    >>> from crackvision.synth import brick_wall
    >>> counts, edges = junction_angle_histogram(brick_wall(6, 6), bin_width=10)
    >>> [float(edges[i]) for i in np.flatnonzero(counts)]
    [90.0, 180.0]
    """
    _check_mosaic(mosaic, 'junction_angle_histogram')
    _real("bin_width", bin_width, lo=0, hi=360, lo_open=True, what="in (0, 360] degrees")
    edges = np.arange(0.0, 360.0 + bin_width / 2, bin_width)
    if edges[-1] < 360.0:  # a width that does not divide 360: the last bin is narrower
        edges = np.append(edges, 360.0)
    counts, edges = np.histogram(junction_angles(mosaic), bins=edges)
    return counts, edges


# ---------------------------------------------------------------------------
# p: emptiness of the centroid triangles


@dataclass(frozen=True)
class DelaunayEmptiness:
    """The centroid triangles of the interior nodes and whether their circumcircles are empty.

    Attributes
    ----------
    p : float
        Fraction of non-empty triangles (NaN if there is no triangle).
    triangles : (T, 3) int
        Cell indices of each triangle's vertices (counter-clockwise around the node).
    nodes : (T,) int
        The node each triangle belongs to.
    centers : (T, 2) float
        Circumcentres, in mosaic coordinates.
    radii : (T,) float
    nonempty : (T,) bool
        Whether another interior cell's centroid lies strictly inside.
    """

    p: float
    triangles: np.ndarray
    nodes: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    nonempty: np.ndarray

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)


def delaunay_emptiness(mosaic: Mosaic, *, eps_p: float = DEFAULT_EPS_P) -> DelaunayEmptiness:
    """p: the fraction of centroid triangles whose circumcircle holds another interior centroid.

    Each interior node gives the triangle(s) of its incident cells' centroids in
    cyclic order (a node of k > 3 cells is fan-triangulated into k − 2
    triangles from its lowest-numbered cell, so that p does not depend on the
    mosaic's orientation). A triangle is non-empty when some interior cell's
    centroid lies at distance < r (1 − ε_p) from its circumcentre. The
    tolerance makes p continuous: the four nearly cocircular centroids around an
    X-junction of a square grid do not flip it under a jitter far below any
    photo's precision; ε_p = 1e-9 gives the exact-arithmetic value. A
    degenerate triangle (collinear centroids, circumcircle a half-plane) counts
    as non-empty. Circumcircles are computed relative to a triangle vertex, in
    coordinates centred on the mosaic, so a far origin does not change p.

    Parameters
    ----------
    mosaic : Mosaic
    eps_p : float
        Relative tolerance ε_p, in [0, 1) (default 0.01).

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice, brick_wall
    >>> delaunay_emptiness(hexagon_lattice(6, 6)).p
    0.0
    >>> delaunay_emptiness(brick_wall(6, 6, width=3, height=1)).p > 0
    True
    """
    _check_mosaic(mosaic, 'delaunay_emptiness')
    _check_eps_p(eps_p)
    origin, scale = interior_frame(mosaic)
    order, offsets = mosaic.node_corner_order
    nodes = np.flatnonzero(mosaic.interior_nodes)
    k = mosaic.node_cell_counts[nodes]
    n_tri = k - 2
    tri_node = np.repeat(nodes, n_tri)
    # the fan of a node with k > 3 cells starts at its lowest-numbered cell, so that the
    # triangles do not depend on how the mosaic is rotated or shifted
    ring_cells = mosaic.corner_cell[order]
    entry_node = np.repeat(np.arange(mosaic.n_nodes), np.diff(offsets))
    pos = np.arange(len(order)) - offsets[entry_node]
    lowest = np.full(mosaic.n_nodes, np.iinfo(np.int64).max)
    np.minimum.at(lowest, entry_node, ring_cells)
    anchor = np.zeros(mosaic.n_nodes, dtype=np.int64)
    is_low = ring_cells == lowest[entry_node]
    anchor[entry_node[is_low]] = pos[is_low]
    first = np.repeat(offsets[nodes], n_tri)
    kk = np.repeat(k, n_tri)
    a0 = np.repeat(anchor[nodes], n_tri)
    i = np.arange(len(tri_node)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    local = np.column_stack([a0, a0 + 1 + i, a0 + 2 + i]) % kk[:, None]
    cells = ring_cells[first[:, None] + local]
    c = (mosaic.cell_centroids - origin) / scale
    a, b, d = c[cells[:, 0]], c[cells[:, 1]] - c[cells[:, 0]], c[cells[:, 2]] - c[cells[:, 0]]
    den = 2.0 * (b[:, 0] * d[:, 1] - b[:, 1] * d[:, 0])
    bb, dd = (b * b).sum(axis=1), (d * d).sum(axis=1)
    degenerate = np.abs(den) <= 1e-12 * np.sqrt(bb * dd)
    den = np.where(degenerate, 1.0, den)
    ux = (d[:, 1] * bb - b[:, 1] * dd) / den
    uy = (b[:, 0] * dd - d[:, 0] * bb) / den
    r = np.hypot(ux, uy)
    centers = a + np.column_stack([ux, uy])
    inner = c[mosaic.interior]
    nonempty = degenerate.copy()
    ok = ~degenerate
    if ok.any():
        counts = cKDTree(inner).query_ball_point(centers[ok], r[ok] * (1 - eps_p), return_length=True)
        nonempty[ok] = counts > 0
    p = float(nonempty.mean()) if len(nonempty) else float("nan")
    return DelaunayEmptiness(
        p=p,
        triangles=cells,
        nodes=tri_node,
        centers=centers * scale + origin,
        radii=np.where(degenerate, np.inf, r * scale),
        nonempty=nonempty,
    )


# ---------------------------------------------------------------------------
# energies


def crack_length(mosaic: Mosaic) -> float:
    """Total length L of the cracks: edges between two cells (the domain boundary is not a crack)."""
    _check_mosaic(mosaic, 'crack_length')
    inside = (mosaic.edge_cells >= 0).all(axis=1)
    return float(mosaic.edge_lengths[inside].sum())


def crack_energy(mosaic: Mosaic, *, gamma: float = 0.0, eta: float = 1.0) -> float:
    """E = γ Σ A_i + η L over all cells of the domain (per unit height).

    Σ A_i is the domain area, a constant along a simulation, so γ only adds a
    constant: the default γ = 0, η = 1 makes E the crack length L.

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> crack_energy(square_lattice(3, 3))                         # L = 12 inner unit edges
    12.0
    >>> crack_energy(square_lattice(3, 3), gamma=1.0, eta=2.0)   # 9 + 2 * 12
    33.0
    """
    _check_mosaic(mosaic, 'crack_energy')
    _real("gamma", gamma)
    _real("eta", eta)
    return float(gamma * mosaic.cell_areas.sum() + eta * crack_length(mosaic))


_GAUSS_T, _GAUSS_W = np.polynomial.legendre.leggauss(64)
_GAUSS_T = 0.5 * (_GAUSS_T + 1.0)
_GAUSS_W = 0.5 * _GAUSS_W


def _rho_moments(rho) -> tuple[np.ndarray, str]:
    """(M1, M2, M3) = ∫₀¹ ρ(t) t^k dt for k = 1, 2, 3, and a name for ρ."""
    if isinstance(rho, str):
        if rho == "constant":
            return np.array([1 / 2, 1 / 3, 1 / 4]), rho
        if rho == "linear":  # ρ = 1 − t
            return np.array([1 / 6, 1 / 12, 1 / 20]), rho
        raise ParameterError(f"rho must be 'constant', 'linear' or a function of t in [0, 1], got {rho!r}")
    if not callable(rho):
        raise ParameterError("rho must be 'constant', 'linear' or a function of t in [0, 1]")
    try:
        vals = np.asarray(rho(_GAUSS_T), dtype=float)
    except (TypeError, ValueError, ArithmeticError) as exc:
        raise ParameterError(f"rho(t) failed on an array of t in [0, 1] ({type(exc).__name__}: {exc})") from None
    if vals.shape != _GAUSS_T.shape or not np.isfinite(vals).all() or (vals < 0).any():
        raise ParameterError("rho(t) must return finite non-negative values for an array of t in [0, 1]")
    return np.array([np.sum(_GAUSS_W * vals * _GAUSS_T**k) for k in (1, 2, 3)]), getattr(rho, "__name__", "user")


def geometric_energy(mosaic: Mosaic, *, rho="constant") -> np.ndarray:
    """(F,) ε_i = ∫_{Ω_i} ρ(x) ‖x_i − x‖² dx for every cell, x_i the ρ-weighted centroid.

    ρ is a function of the ray coordinate t ∈ [0, 1] from the cell's area
    centroid (t = 0) to its boundary (t = 1), so it is integrated exactly on the
    triangles of the centroid fan: only ∫ρ t dt, ∫ρ t² dt and ∫ρ t³ dt enter.

    Parameters
    ----------
    rho : 'constant', 'linear' or callable
        ``'constant'``: ρ = 1. ``'linear'``: ρ = 1 − t. A callable ρ(t) taking an
        array is integrated by 64-point Gauss–Legendre quadrature (exact for
        polynomials up to degree 124).

    Examples
    --------
    A unit square has polar moment 1/6 about its centroid:

    >>> from crackvision.synth import square_lattice
    >>> float(geometric_energy(square_lattice(1, 1))[0]) == 1 / 6
    True
    """
    _check_mosaic(mosaic, 'geometric_energy')
    M1, M2, M3 = _rho_moments(rho)[0]
    c = mosaic.cell_centroids[mosaic.corner_cell]
    p = mosaic.nodes[mosaic.cell_nodes] - c
    q = p[mosaic.ring_next]
    a2 = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]  # twice the signed fan-triangle area
    starts = mosaic.cell_offsets[:-1]
    mass = np.add.reduceat(a2 * M1, starts)
    first = np.add.reduceat(a2[:, None] * M2 * 0.5 * (p + q), starts)
    second = np.add.reduceat(a2 * M3 * ((p * p).sum(1) + (p * q).sum(1) + (q * q).sum(1)) / 3.0, starts)
    with np.errstate(divide="ignore", invalid="ignore"):
        shift2 = np.where(mass > 0, (first * first).sum(1) / mass, 0.0)
    return second - shift2


@lru_cache(maxsize=8)
def _hexagon_energy_named(rho: str) -> float:
    from .synth import hexagon_lattice

    hexagon = hexagon_lattice(1, 1)
    return float(geometric_energy(hexagon, rho=rho)[0] / hexagon.cell_areas[0] ** 2)


def hexagon_energy_constant(rho="constant") -> float:
    """G_hex(ρ) = ε / A² of a regular hexagon (5 / (18√3) ≈ 0.16038 for constant ρ).

    Examples
    --------
    >>> round(hexagon_energy_constant(), 6) == round(5 / (18 * 3 ** 0.5), 6)
    True
    """
    if isinstance(rho, str):
        return _hexagon_energy_named(rho)
    from .synth import hexagon_lattice

    hexagon = hexagon_lattice(1, 1)
    return float(geometric_energy(hexagon, rho=rho)[0] / hexagon.cell_areas[0] ** 2)


@dataclass(frozen=True)
class PowerLawFit:
    """Q = α λ^(−β), fitted by least squares on log Q against log λ over a trajectory.

    Attributes
    ----------
    alpha, beta : float
        The prefactor α (units of Q) and the exponent β.
    r2 : float
        Coefficient of determination of the fit in log–log coordinates.
    n_points : int
        Number of points fitted (those with finite, positive λ and Q).
    cycles : tuple of int
        The cycles fitted, in input order (their positions in the input when
        no cycles were given).
    """

    alpha: float
    beta: float
    r2: float
    n_points: int
    cycles: tuple = ()

    @property
    def first_cycle(self) -> int | None:
        """The first cycle fitted (None if unknown)."""
        return int(self.cycles[0]) if self.cycles else None

    @property
    def last_cycle(self) -> int | None:
        """The last cycle fitted (None if unknown)."""
        return int(self.cycles[-1]) if self.cycles else None

    def to_dict(self) -> dict:
        """A JSON-ready dict: alpha, beta, r2, n_points, first_cycle, last_cycle and the list of cycles."""
        return {"alpha": self.alpha, "beta": self.beta, "r2": self.r2, "n_points": self.n_points,
                "first_cycle": self.first_cycle, "last_cycle": self.last_cycle,
                "cycles": [int(c) for c in self.cycles]}


def fit_energy_power_law(lambdas, energies, *, cycles=None) -> PowerLawFit:
    """Fit Q = α λ^(−β) over a trajectory: least squares on log Q against log λ.

    Q is any positive per-mosaic quantity: the crack energy E of
    :func:`crack_energy` (computed with the γ, η of the caller), the
    geometrical energy ε or its normalised ε̂. Points with a non-finite or
    non-positive λ or Q are left out; the fit reports which cycles it used.

    Parameters
    ----------
    lambdas, energies : (T,) array_like
        λ and Q of each mosaic of the trajectory.
    cycles : (T,) array_like of int, optional
        The cycle of each point (default 0, 1, …, T − 1: the positions).

    Returns
    -------
    PowerLawFit

    Raises
    ------
    ParameterError
        If the lengths differ, or fewer than two usable points with distinct λ remain.

    Examples
    --------
    >>> lam = np.linspace(0.5, 0.8, 10)
    >>> fit = fit_energy_power_law(lam, 3.0 * lam ** -1.13, cycles=np.arange(10, 20))
    >>> round(fit.alpha, 9), round(fit.beta, 9), round(fit.r2, 9), fit.n_points
    (3.0, 1.13, 1.0, 10)
    >>> fit.first_cycle, fit.last_cycle
    (10, 19)
    """
    lam = np.asarray(lambdas, dtype=float).ravel()
    E = np.asarray(energies, dtype=float).ravel()
    if lam.shape != E.shape:
        raise ParameterError(f"lambdas and energies must have the same length, got {lam.size} and {E.size}")
    if cycles is None:
        cyc = np.arange(lam.size, dtype=np.int64)
    else:
        raw = np.asarray(cycles).ravel()
        if raw.shape != lam.shape:
            raise ParameterError(f"cycles must give one cycle per point: {raw.size} cycles for {lam.size} points")
        if raw.size and (raw.dtype.kind not in "iuf" or not np.all(np.isfinite(raw)) or np.any(raw != np.round(raw))):
            raise ParameterError("cycles must be integers (the cycle number of each point)")
        cyc = raw.astype(np.int64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(lam) & np.isfinite(E) & (lam > 0) & (E > 0)
    if ok.sum() < 2 or np.ptp(np.log(lam[ok])) == 0:
        raise ParameterError("the power-law fit needs at least two positive points with different λ")
    x, y = np.log(lam[ok]), np.log(E[ok])
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    ss_tot = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - float((resid**2).sum()) / ss_tot if ss_tot > 0 else 1.0
    return PowerLawFit(alpha=float(np.exp(intercept)), beta=float(-slope), r2=r2, n_points=int(ok.sum()),
                       cycles=tuple(int(c) for c in cyc[ok]))


def fit_energy(mosaics, *, gamma: float = 0.0, eta: float = 1.0, cycles=None) -> PowerLawFit:
    """Fit E = α λ^(−β) over a sequence of mosaics (a trajectory).

    E is :func:`crack_energy` with the given γ and η, λ the mean roundness over
    interior cells. A mosaic without interior cells is left out.

    Parameters
    ----------
    mosaics : iterable of Mosaic
    gamma, eta : float
        Coefficients of E = γ Σ A + η L (default γ = 0, η = 1: E is the crack length).
    cycles : (T,) array_like of int, optional
        The cycle of each mosaic (default their positions 0, 1, …).

    Returns
    -------
    PowerLawFit

    Examples
    --------
    >>> from crackvision.synth import brick_wall
    >>> walls = [brick_wall(8, 8, width=w, height=1.0) for w in (1.5, 2.0, 3.0, 4.0)]
    >>> fit = fit_energy(walls, gamma=0.0, eta=1.0)
    >>> fit.n_points, fit.cycles
    (4, (0, 1, 2, 3))
    """
    mosaics = list(mosaics)
    lam = [float(cell_roundness(m)[m.interior].mean()) if m.interior.any() else np.nan for m in mosaics]
    E = [crack_energy(m, gamma=gamma, eta=eta) for m in mosaics]
    return fit_energy_power_law(lam, E, cycles=cycles)


# ---------------------------------------------------------------------------
# uncertainties


BOOTSTRAP_MAX_WORK = 5e7  # items × resamples above which 'auto' uses the normal limit for continuous values
DISCRETE_MAX_VALUES = 64  # columns with at most this many distinct values are resampled by value counts


def bootstrap_ci(samples, *, n_boot: int = 1000, level: float = 0.95, rng=None, method: str = "auto",
                 max_work: float = BOOTSTRAP_MAX_WORK) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Confidence intervals of the means of one or more per-item quantities.

    Parameters
    ----------
    samples : (N,) or (N, Q) array_like
        Per-item values (cells or nodes), one column per quantity.
    n_boot : int
        Number of bootstrap resamples.
    level : float
        Confidence level.
    rng : None, int or numpy.random.Generator
    method : {'auto', 'bootstrap', 'normal'}
        ``'bootstrap'``: percentile bootstrap, resampling the N items with
        replacement. A column with at most 64 distinct values (corner degrees)
        is resampled through multinomial counts of its values, which has
        exactly the same distribution at a cost independent of N.
        ``'normal'``: mean ± z·s/√N, the large-N limit of the bootstrap.
        ``'auto'``: the bootstrap, except for a continuous column with
        N · n_boot > `max_work`, which takes the normal limit (at N = 10⁵ the
        two intervals agree to a few per cent of their width: see
        ``docs/performance.md``).
    max_work : float
        The work bound of ``'auto'``.

    Returns
    -------
    low, high : (Q,) float
        The interval of each column.
    se : (Q,) float
        Standard error of each mean (bootstrap or analytic).
    methods : list of str
        The method used for each column.

    Examples
    --------
    >>> lo, hi, se, how = bootstrap_ci(np.arange(100.0), rng=0)
    >>> bool(lo[0] < 49.5 < hi[0]), how
    (True, ['bootstrap'])
    """
    from scipy.special import ndtri

    try:
        x = np.asarray(samples, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"samples must be an array of numbers ({type(exc).__name__}: {exc})") from None
    if x.ndim == 0 or x.ndim > 2:
        raise ParameterError(f"samples must be (N,) or (N, k), got shape {x.shape}")
    if x.ndim == 1:
        x = x[:, None]
    n = len(x)
    if n == 0:
        raise ParameterError("bootstrap_ci needs at least one sample")
    if isinstance(n_boot, (bool, np.bool_)) or not isinstance(n_boot, numbers.Integral) or not (
            2 <= n_boot <= MAX_N_BOOT):
        raise ParameterError(f"n_boot must be an integer from 2 to {MAX_N_BOOT:.0e}, got {n_boot!r}")
    _real("level", level, lo=0, hi=1, lo_open=True, hi_open=True, what="in (0, 1)")
    if method not in ("auto", "bootstrap", "normal"):
        raise ParameterError(f"method must be 'auto', 'bootstrap' or 'normal', got {method!r}")
    B = int(n_boot)
    g = np.random.default_rng(rng)
    alpha = (1 - level) / 2
    low, high, se = np.empty(x.shape[1]), np.empty(x.shape[1]), np.empty(x.shape[1])
    methods: list[str] = []
    gather = []
    for q in range(x.shape[1]):
        col = x[:, q]
        values, counts = np.unique(col, return_counts=True)
        discrete = len(values) <= DISCRETE_MAX_VALUES
        if method == "normal" or (method == "auto" and not discrete and n * B > max_work):
            s = col.std(ddof=1) / np.sqrt(n) if n > 1 else 0.0
            z = ndtri(1 - alpha)
            low[q], high[q], se[q] = col.mean() - z * s, col.mean() + z * s, s
            methods.append("normal")
        elif discrete:
            draws = g.multinomial(n, counts / n, size=B)
            means = draws @ values / n
            low[q], high[q] = np.quantile(means, [alpha, 1 - alpha])
            se[q] = means.std(ddof=1)
            methods.append("bootstrap")
        else:
            gather.append(q)
            methods.append("bootstrap")
    if gather:
        cols = x[:, gather]
        means = np.empty((B, len(gather)))
        itemtype = np.int32 if n < 2**31 else np.int64
        step = max(1, int(4e6 // n))
        for s0 in range(0, B, step):
            m = min(step, B - s0)
            idx = g.integers(0, n, size=(m, n), dtype=itemtype)
            for k in range(len(gather)):
                means[s0 : s0 + m, k] = cols[:, k][idx].mean(axis=1)
        lo, hi = np.quantile(means, [alpha, 1 - alpha], axis=0)
        low[gather], high[gather], se[gather] = lo, hi, means.std(axis=0, ddof=1)
    return low, high, se, methods


# ---------------------------------------------------------------------------
# tables


def cell_table(mosaic: Mosaic, *, tau: float = DEFAULT_TAU, rho="constant") -> dict[str, np.ndarray]:
    """One row per cell: id, interior, area, perimeter, centroid, v_N, D_N, λ_N, neighbours, ε.

    Returns a dict of equal-length arrays (e.g. ``pandas.DataFrame(cell_table(m))``).

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> t = cell_table(square_lattice(3, 3))
    >>> t["v_N"].tolist()
    [4, 4, 4, 4, 4, 4, 4, 4, 4]
    """
    _check_mosaic(mosaic, 'cell_table')
    return {
        "cell": np.arange(mosaic.n_cells),
        "interior": np.asarray(mosaic.interior),
        "area": np.asarray(mosaic.cell_areas),
        "perimeter": np.asarray(mosaic.cell_perimeters),
        "centroid_x": np.asarray(mosaic.cell_centroids[:, 0]),
        "centroid_y": np.asarray(mosaic.cell_centroids[:, 1]),
        "n_sides": np.asarray(mosaic.cell_sizes),
        "neighbours": np.diff(mosaic.cell_adjacency.indptr),
        "v_N": cell_corner_degree(mosaic, tau=tau),
        "D_N": cell_regularity(mosaic, tau=tau),
        "lambda_N": cell_roundness(mosaic),
        "epsilon": geometric_energy(mosaic, rho=rho),
    }


def node_table(mosaic: Mosaic, *, tau: float = DEFAULT_TAU) -> dict[str, np.ndarray]:
    """One row per node: id, x, y, incident cells, n_k, junction type, interior, on the domain boundary.

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> t = node_table(hexagon_lattice(4, 4))
    >>> sorted(set(t["type"][t["interior"]].tolist()))
    ['Y']
    """
    _check_mosaic(mosaic, 'node_table')
    return {
        "node": np.arange(mosaic.n_nodes),
        "x": np.asarray(mosaic.nodes[:, 0]),
        "y": np.asarray(mosaic.nodes[:, 1]),
        "cells": np.asarray(mosaic.node_cell_counts),
        "n_k": node_corner_degree(mosaic, tau=tau),
        "type": junction_types(mosaic, tau=tau),
        "interior": np.asarray(mosaic.interior_nodes),
        "on_boundary": np.asarray(mosaic.node_on_boundary),
    }


# ---------------------------------------------------------------------------
# everything at once


@dataclass(frozen=True)
class MosaicMetrics:
    """All metrics of one mosaic, with the parameters that produced them.

    Use :meth:`to_dict` for a JSON-ready dict whose first keys are ``n``, ``v``,
    ``D``, ``lambda``, ``p``, ``d_H``, ``d_H_rel``, ``d_M``, ``d_M_rel`` and ``cells``.
    The mosaic measured is the input at resolution ``r_min`` (:attr:`resolution`).
    """

    n: float
    v: float
    D: float
    lambda_: float
    p: float
    d_H: float
    d_H_rel: float
    d_H_error: float
    cells: int
    nodes: int
    junctions: dict
    crack_length: float
    E: float
    epsilon: float
    epsilon_hat: float
    angle_counts: np.ndarray
    angle_bin_edges: np.ndarray
    ci: dict
    se: dict
    params: dict
    units: str
    total_cells: int
    triangles: int = 0
    d_M: float = float("nan")
    d_M_rel: float = float("nan")
    d_H_at: np.ndarray | None = None
    d_H_window: str | None = None
    resolution: Resolved | None = None
    D_upper: float = float("nan")
    lambda_upper: float = float("nan")
    node_sigma: float = 0.0
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """A JSON-ready dict (plain floats, ints, lists): the metrics of :data:`crackvision.schema.MOSAIC` at
        their JSON paths, then the arrays, intervals, units (``metric_units``: the unit of every metric),
        ``schema_version``, the resolution and the parameters."""
        f = _json_float
        out = json_metrics(metric_record(self))
        out["d_H_at"] = None if self.d_H_at is None else [[f(v) for v in pt] for pt in self.d_H_at]
        out["angle_histogram"] = {"bin_edges_deg": [float(x) for x in self.angle_bin_edges],
                                  "counts": [int(x) for x in self.angle_counts]}
        out["ci"] = {k: [f(a), f(b)] for k, (a, b) in self.ci.items()}
        out["se"] = {k: f(v) for k, v in self.se.items()}
        out["units"] = self.units
        out["metric_units"] = {k: unit_of(k, self.units) for k in MOSAIC}
        out["schema_version"] = SCHEMA_VERSION
        out["resolution"] = None if self.resolution is None else self.resolution.to_dict()
        out["params"] = dict(self.params)
        out.update(self.extra)
        return out


def _seed_int(rng) -> int:
    """An integer seed derived from `rng`, so that each quantity gets its own reproducible stream."""
    if rng is None:
        return int(np.random.default_rng().integers(2**63))
    if isinstance(rng, np.random.Generator):
        return int(rng.integers(2**63))
    return int(rng)


def _json_float(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def compute_metrics(mosaic: Mosaic, *, tau: float = DEFAULT_TAU, r_min: float = 0.0, eps_p: float = DEFAULT_EPS_P,
                    delta: float | None = None, mean_spacing: float | None = None, n_boot: int = 1000,
                    ci_level: float = 0.95, rng=0, gamma: float = 0.0, eta: float = 1.0, rho="constant",
                    angle_bin: float = DEFAULT_ANGLE_BIN, hausdorff: bool = True,
                    ci_method: str = "auto", node_sigma: float = 0.0) -> MosaicMetrics:
    """Every metric of ``docs/metrics.md`` for one mosaic, measured at resolution `r_min`.

    Parameters
    ----------
    mosaic : Mosaic
    tau : float
        Corner tolerance in degrees (default 10).
    r_min : float
        Resolution in mosaic units (default 0: the mosaic as given). Before any
        metric, the ends of every edge shorter than r_min are merged
        (:func:`crackvision.resolution.at_resolution`).
    eps_p : float
        Relative tolerance of p (default 0.01; 1e-9 gives the exact-arithmetic value).
    delta : float, optional
        d_H accuracy in mosaic units; default 0.005 · sqrt(mean interior-cell area).
    mean_spacing : float, optional
        Longest quadrature piece of d_M in mosaic units; default 0.25 · sqrt(mean interior-cell area).
    n_boot : int
        Bootstrap resamples for the confidence intervals of n, v, D, λ (0 skips them).
    ci_level : float
        Confidence level (default 0.95).
    rng : None, int or numpy.random.Generator
        Randomness of the bootstrap (default 0, so results are reproducible).
    gamma, eta : float
        Coefficients of E = γ Σ A + η L (default γ = 0, η = 1: E is the crack length;
        Σ A is the constant domain area, so γ only adds a constant).
    rho : 'constant', 'linear' or callable
        Density of the geometrical energy ε.
    angle_bin : float
        Junction-angle histogram bin width, degrees.
    hausdorff : bool
        Compute d_H and d_M (the costliest metrics); False reports them as NaN.
    ci_method : {'auto', 'bootstrap', 'normal'}
        How the intervals are computed (:func:`bootstrap_ci`).
    node_sigma : float
        The nodes' localisation error per axis, mosaic units (default 0: exact
        nodes; NaN: not known). It gives ``D_upper``, the mean of
        :func:`cell_regularity_bound`: node errors only lower D, so the error-free
        D lies between D and D_upper; and ``lambda_upper``, λ less the mean of
        :func:`cell_roundness_bias`, where the error-free λ is expected (both NaN
        when `node_sigma` is NaN).

    Raises
    ------
    NoInteriorCellsError
        If no cell is interior.

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> r = compute_metrics(hexagon_lattice(10, 10), n_boot=100).to_dict()
    >>> r["n"], r["v"], round(r["D"], 12), round(r["lambda"], 4), r["p"]
    (3.0, 6.0, 1.0, 0.9069, 0.0)
    """
    _check_mosaic(mosaic, 'compute_metrics')
    _tau_rad(tau)
    _check_eps_p(eps_p)
    _check_options(r_min=r_min, delta=delta, mean_spacing=mean_spacing, n_boot=n_boot, ci_level=ci_level, rng=rng,
                   gamma=gamma, eta=eta, angle_bin=angle_bin, hausdorff=hausdorff, ci_method=ci_method)
    _rho_moments(rho)
    if not (_is_real(node_sigma) and (np.isnan(node_sigma) or (np.isfinite(node_sigma) and node_sigma >= 0))):
        raise ParameterError(f"node_sigma must be a length >= 0 in mosaic units, or NaN (not known); got {node_sigma!r}")
    resolved = at_resolution(mosaic, r_min)
    mosaic = resolved.mosaic
    _, scale = interior_frame(mosaic)
    inner = mosaic.interior
    inner_nodes = mosaic.interior_nodes
    nk = node_corner_degree(mosaic, tau=tau)
    vN = cell_corner_degree(mosaic, tau=tau)
    DN = cell_regularity(mosaic, tau=tau)
    lamN = cell_roundness(mosaic)
    n = float(nk[inner_nodes].mean()) if inner_nodes.any() else float("nan")
    v, D, lam = float(vN[inner].mean()), float(DN[inner].mean()), float(lamN[inner].mean())
    sigma = float(node_sigma)
    D_upper = lam_upper = float("nan")
    if np.isfinite(sigma):
        D_upper = float(cell_regularity_bound(mosaic, sigma, tau=tau)[inner].mean())
        lam_upper = lam - float(cell_roundness_bias(mosaic, sigma)[inner].mean())
    if inner_nodes.any():
        emptiness = delaunay_emptiness(mosaic, eps_p=eps_p)
        p, n_tri = emptiness.p, emptiness.n_triangles
    else:
        _check_eps_p(eps_p)
        p, n_tri = float("nan"), 0
    d_H = d_H_rel = d_err = d_M = d_M_rel = float("nan")
    d_H_at = window = None
    delta_used = DEFAULT_DELTA_REL * scale if delta is None else float(delta)
    spacing_used = DEFAULT_MEAN_SPACING_REL * scale if mean_spacing is None else float(mean_spacing)
    if hausdorff:
        try:
            h = hausdorff_to_voronoi(mosaic, delta=delta, mean_spacing=mean_spacing)
            d_H, d_H_rel, d_err, d_M, d_M_rel = h.d_H, h.d_H_rel, h.error_bound, h.d_M, h.d_M_rel
            d_H_at, window = h.location, h.window
        except MosaicError:  # interior cells exist (checked above) but too few for a window: d_H is null
            pass
    types = junction_types(mosaic, tau=tau)[inner_nodes]
    junctions = {t: int((types == t).sum()) for t in ("T", "Y", "X")}
    eps = geometric_energy(mosaic, rho=rho)
    rho_name = _rho_moments(rho)[1]
    g_hex = hexagon_energy_constant(rho)
    eps_in = float(eps[inner].sum())
    eps_hat = eps_in / float(g_hex * (mosaic.cell_areas[inner] ** 2).sum())
    counts, edges = junction_angle_histogram(mosaic, bin_width=angle_bin)
    cols = {"v": vN[inner], "D": DN[inner], "lambda": lamN[inner]}
    if inner_nodes.any():
        cols = {"n": nk[inner_nodes], **cols}
    ci, se, ci_methods = _intervals(cols, n_boot=n_boot, ci_level=ci_level, rng=rng, ci_method=ci_method)
    params = _params(tau=tau, r_min=r_min, scale=scale, eps_p=eps_p, delta=delta_used, mean_spacing=spacing_used,
                     window=window, n_boot=n_boot, ci_level=ci_level, ci_methods=ci_methods, rng=rng, gamma=gamma,
                     eta=eta, rho_name=rho_name, g_hex=g_hex, angle_bin=angle_bin)
    return MosaicMetrics(
        n=n, v=v, D=D, lambda_=lam, p=p, d_H=d_H, d_H_rel=d_H_rel, d_H_error=d_err,
        cells=int(inner.sum()), nodes=int(inner_nodes.sum()), junctions=junctions,
        crack_length=crack_length(mosaic), E=crack_energy(mosaic, gamma=gamma, eta=eta),
        epsilon=eps_in, epsilon_hat=eps_hat, angle_counts=counts, angle_bin_edges=edges,
        ci=ci, se=se, params=params, units=mosaic.units, total_cells=mosaic.n_cells, triangles=n_tri,
        d_M=d_M, d_M_rel=d_M_rel, d_H_at=d_H_at, d_H_window=window, resolution=resolved,
        D_upper=D_upper, lambda_upper=lam_upper, node_sigma=sigma,
    )


def _intervals(cols: dict, *, n_boot: int, ci_level: float, rng, ci_method: str) -> tuple[dict, dict, dict]:
    """Bootstrap intervals, standard errors and methods of each column of per-cell (or per-node) values.

    Each column gets its own stream, seeded from `rng` and the key's first letter, so
    that adding a column leaves the others' intervals unchanged. No intervals when
    `n_boot` is 0.
    """
    ci: dict = {}
    se: dict = {}
    ci_methods: dict = {}
    if n_boot:
        for k, vals in cols.items():
            lo, hi, s, how = bootstrap_ci(vals, n_boot=n_boot, level=ci_level, rng=np.random.default_rng(
                [_seed_int(rng), ord(k[0])]), method=ci_method)
            ci[k], se[k], ci_methods[k] = (lo[0], hi[0]), s[0], how[0]
    return ci, se, ci_methods


def _params(*, tau, r_min, scale, eps_p, delta, mean_spacing, window, n_boot, ci_level, ci_methods, rng, gamma, eta,
            rho_name, g_hex, angle_bin) -> dict:
    """The ``params`` record of :class:`MosaicMetrics`: the options used, with lengths also relative to `scale`."""
    return {
        "tau_deg": float(tau),
        "r_min": float(r_min),
        "r_min_rel": float(r_min) / scale,
        "eps_p": float(eps_p),
        "delta": float(delta),
        "delta_rel": float(delta / scale),
        "mean_spacing": float(mean_spacing),
        "mean_spacing_rel": float(mean_spacing / scale),
        "d_H_window": window,
        "n_boot": int(n_boot),
        "ci_level": float(ci_level),
        "ci_method": ci_methods,
        "ci_over": "interior cells (v, D, lambda), interior nodes (n)",
        "rng": rng if isinstance(rng, (int, type(None))) else "Generator",
        "gamma": float(gamma),
        "eta": float(eta),
        "rho": rho_name,
        "G_hex": g_hex,
        "angle_bin_deg": float(angle_bin),
    }
