r"""The wetting–drying spring model: one cycle, its parameters and its stable bound.

Every node of a mosaic is tied by a spring to the area centroid of every cell
incident on it (also a cell for which the node is a straight, 180° vertex). A
cycle takes the centroids :math:`C_f` once, at its start, then

1. dries in N steps, :math:`d_n = d_{n-1}(1 - a/b^n)`: each spring shrinks by
   :math:`\Delta d = s\,d_0` with :math:`s = 1 - \prod_{n=1}^{N}(1 - a/b^n)`, and the
   node moves by :math:`\kappa \sum \Delta d\,\hat n = \kappa s \sum_f (C_f - x)`,
   because :math:`d_0 \hat n = C_f - x`;
2. takes the natural lengths afresh from the moved nodes and wets in one step,
   :math:`d' = d_0 (1 + a/b)`: the node moves back by
   :math:`\kappa r \sum_f (C_f - x')` with :math:`r = a/b`.

A node with k springs and :math:`g = \sum_f (C_f - x)` therefore moves by
:math:`\Delta x = \kappa c_k g` with

.. math:: c_k = s - r\,(1 - k \kappa s),

(the spec's one-line form :math:`c = s - r` drops the last term, which comes from
taking the wetting lengths after the drying move). Nodes on a domain side keep
only the component of their move along that side; nodes at a corner of the
domain stay put. The fixed point :math:`g = 0` (every node at the mean of its
cells' centroids) does not depend on a, b, N or κ: they only set the speed.

The stable bound. With the centroids held fixed, one cycle maps g to
:math:`(1 - k\kappa c_k)\,g`. Writing :math:`z = k\kappa`, the gain is
:math:`G(z) = (s - r) z + r s z^2`, and the cycle is a contraction for
:math:`0 < G(z) < 2`. So the bound is :math:`\kappa < z^*/k` with :math:`z^*` the
positive root of :math:`r s z^2 + (s - r) z - 2 = 0`,

.. math:: z^* = \frac{4}{(s - r) + \sqrt{(s - r)^2 + 8 r s}},

taken for the largest k in the mosaic (runs refuse κ above it). When the
centroids move with the nodes, the modes in which neighbouring nodes move
against each other leave the centroids almost still and see this gain; the
measured linear bound is within about 2% of it (``docs/simulation.md``).

From a mosaic with thin cells (a Gilbert tessellation) the first, large steps
can turn a cell inside out well below that bound once they overshoot, i.e.
for G > 1: :func:`monotone_kappa_bound` (κ < 1.505 at the defaults) is the
no-overshoot bound. Every cycle of a run is therefore checked
(:func:`broken_cells`), and a cell that inverts or self-intersects stops the
run with an :class:`InstabilityError` naming κ and both bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from scipy import sparse

from crackvision.errors import ParameterError
from crackvision.mosaic import SNAP_RTOL, Mosaic

__all__ = [
    "SpringParameters",
    "SpringModel",
    "InstabilityError",
    "wetting_drying_cycle",
    "stable_kappa_bound",
    "monotone_kappa_bound",
    "broken_cells",
    "cycle_spectral_radius",
]


# a cell that breaks after shrinking below this fraction of its initial area collapsed gradually
COLLAPSE_FRACTION = 0.5

#: The eigenvalue mu of the cycle's linear operator whose decay defines the maturity time (see
#: :attr:`SpringParameters.maturity_step`): half a T-junction's largest, k = 3.
MATURITY_MODE = 1.5


class InstabilityError(ParameterError):
    """κ is beyond the stable bound, or a cycle turned a cell inside out or made it self-intersect.

    Raised by a run, it carries the run up to the last planar mosaic as ``result``.
    """


def _number(name: str, value, why: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number ({why}), got {value!r}") from None
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite ({why}), got {value!r}")
    return x


@dataclass(frozen=True)
class SpringParameters:
    """Parameters of one wetting–drying cycle, validated.

    Parameters
    ----------
    a : float
        Shrinkage amplitude, ``0 < a < b``. Default 0.05.
    b : float
        Decay base of the drying steps, ``b > 1``. Default 1.2.
    N : int
        Number of drying steps, ``N >= 1``. Default 25.
    kappa : float
        Spring constant (mobility), ``kappa > 0``. Default 1.

    Raises
    ------
    ParameterError
        Naming the parameter that is out of range and why.

    Examples
    --------
    >>> p = SpringParameters()
    >>> round(p.shrink, 4), round(p.swell, 4)
    (0.2214, 0.0417)
    >>> SpringParameters(a=2.0, b=1.5)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    crackvision.errors.ParameterError: a = 2.0 must be smaller than b = 1.5: otherwise ...
    """

    a: float = 0.05
    b: float = 1.2
    N: int = 25
    kappa: float = 1.0

    def __post_init__(self):
        a = _number("a", self.a, "the shrinkage amplitude")
        b = _number("b", self.b, "the decay base of the drying steps")
        kappa = _number("kappa", self.kappa, "the spring constant")
        if isinstance(self.N, (bool, np.bool_)) or not float(self.N).is_integer():
            raise ParameterError(f"N must be an integer number of drying steps, got {self.N!r}")
        N = int(self.N)
        if not a > 0:
            raise ParameterError(f"a = {a} must be positive: it is the fraction a spring shrinks in a step")
        if not b > 1:
            raise ParameterError(f"b = {b} must be greater than 1: the drying steps shrink as a/b^n")
        if not a < b:
            raise ParameterError(
                f"a = {a} must be smaller than b = {b}: otherwise the first drying step (1 - a/b) "
                "makes a spring length zero or negative"
            )
        if N < 1:
            raise ParameterError(f"N = {N} must be at least 1: a cycle needs one drying step or more")
        if not kappa > 0:
            raise ParameterError(f"kappa = {kappa} must be positive: it is the spring constant")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "N", N)
        object.__setattr__(self, "kappa", kappa)

    @cached_property
    def shrink(self) -> float:
        """s = 1 - Π_{n=1..N} (1 - a/b^n): the fraction a spring shrinks in the N drying steps."""
        n = np.arange(1, self.N + 1, dtype=float)
        # a / b^n as a·exp(-n log b): underflows quietly to 0 for large N instead of overflowing b^n
        log_prod = np.log1p(-self.a * np.exp(-n * math.log(self.b))).sum()
        return float(-math.expm1(log_prod))

    @property
    def swell(self) -> float:
        """r = a/b: the fraction a spring lengthens in the one wetting step."""
        return self.a / self.b

    def gain(self, k) -> np.ndarray | float:
        """κ c_k: the factor of Σ_f (C_f − x) by which a node with k springs moves in one cycle."""
        s, r = self.shrink, self.swell
        return self.kappa * (s - r * (1.0 - np.asarray(k, dtype=float) * self.kappa * s))

    @property
    def maturity_step(self) -> float:
        """The dimensionless maturity time of one cycle, ΔT = −ln[(1 − μκs)(1 + μκr)] / μ, μ = :data:`MATURITY_MODE`.

        A mode of the linearised cycle with eigenvalue μ (of ``K − ∂(A C)/∂x``,
        whose spectrum on T/Y mosaics is about [0.13, 3.05]) decays by the factor
        ``(1 − μκs)(1 + μκr)`` per cycle (drying, then wetting from the moved
        nodes), i.e. as ``exp(−μ T)`` in this time. For small gains
        ``ΔT ≈ κ (s − r)``, κ times the net shrink–swell factor. The maturity
        time of a run after t cycles is ``t · ΔT``: runs with different a, b, N
        and κ at equal T have equal metrics to within a few thousandths of λ
        (docs/simulation.md, "Maturity time"). μ = 3/2 keeps the factor positive
        for every κ within the stable bound of a T/Y mosaic.

        Examples
        --------
        >>> round(SpringParameters().maturity_step, 4)
        0.2287
        >>> p = SpringParameters(kappa=0.01)
        >>> round(p.maturity_step / (p.kappa * (p.shrink - p.swell)), 3)  # small gain: κ (s − r)
        1.002
        """
        mu, k = MATURITY_MODE, self.kappa
        if not mu * k * self.shrink < 1:
            return math.nan  # beyond the stable bound of a T/Y mosaic: the mode overshoots, no time is defined
        return -math.log1p(-mu * k * self.shrink) / mu - math.log1p(mu * k * self.swell) / mu

    def kappa_bound(self, k_max: int = 3) -> float:
        """The largest stable κ for nodes with up to `k_max` springs (see the module notes)."""
        return stable_kappa_bound(self.a, self.b, self.N, k_max=k_max)

    def kappa_bound_monotone(self, k_max: int = 3) -> float:
        """The largest κ for which no node overshoots the mean of its cells' centroids."""
        return monotone_kappa_bound(self.a, self.b, self.N, k_max=k_max)

    def as_dict(self) -> dict:
        """The parameters as plain Python numbers."""
        return {"a": self.a, "b": self.b, "N": self.N, "kappa": self.kappa}


def _kappa_at_gain(a, b, N, k_max, gain) -> float:
    """The κ at which a node with `k_max` springs has cycle gain G(k κ) = `gain`."""
    p = SpringParameters(a=a, b=b, N=N, kappa=1.0)
    if isinstance(k_max, (bool, np.bool_)) or int(k_max) != k_max or int(k_max) < 1:
        raise ParameterError(f"k_max = {k_max!r} must be an integer >= 1 (the most springs on one node)")
    s, r = p.shrink, p.swell
    d = s - r
    # positive root of r s z^2 + d z - gain = 0, in the form that stays accurate when r s -> 0
    z = 2.0 * gain / (d + math.sqrt(d * d + 4.0 * gain * r * s))
    return z / int(k_max)


def stable_kappa_bound(a: float = 0.05, b: float = 1.2, N: int = 25, *, k_max: int = 3) -> float:
    """The stable bound on κ: below it one cycle is a contraction towards the fixed point.

    Parameters
    ----------
    a, b, N : float, float, int
        Cycle parameters (validated as in :class:`SpringParameters`).
    k_max : int
        Largest number of springs on one node (3 for a mosaic of T and Y junctions).

    Returns
    -------
    float
        ``z* / k_max`` with ``z*`` the positive root of ``r s z² + (s − r) z = 2``
        (cycle gain G = 2, see the module notes).

    Examples
    --------
    >>> round(stable_kappa_bound(0.05, 1.2, 25, k_max=3), 3)
    2.638
    """
    return _kappa_at_gain(a, b, N, k_max, 2.0)


def monotone_kappa_bound(a: float = 0.05, b: float = 1.2, N: int = 25, *, k_max: int = 3) -> float:
    """The no-overshoot bound on κ: below it a cycle moves a node at most to the mean of its cells' centroids.

    The root of G(k κ) = 1 (module notes). Between this bound and
    :func:`stable_kappa_bound` the run still converges in theory, but steps
    overshoot, and from a mosaic with thin cells (a Gilbert tessellation) they
    can turn a cell inside out in the first cycles.

    Examples
    --------
    >>> round(monotone_kappa_bound(0.05, 1.2, 25, k_max=3), 3)
    1.505
    """
    return _kappa_at_gain(a, b, N, k_max, 1.0)


def _boundary_tangents(mosaic: Mosaic) -> tuple[np.ndarray, np.ndarray]:
    """Nodes on the domain boundary and the unit tangent of the side each lies on.

    Returns
    -------
    on_boundary : (V,) bool
    tangent : (V, 2) float
        Unit tangent of the domain side through each boundary node; zero at a
        domain vertex (a corner: the node stays put) and for interior nodes.
    side_start, side_vec : (V, 2) float
        The side each boundary node lies on, as start point and vector (zero elsewhere).
    """
    on = np.asarray(mosaic.node_on_boundary, dtype=bool)
    tangent = np.zeros((mosaic.n_nodes, 2))
    idx = np.flatnonzero(on)
    if len(idx) == 0:
        return on, tangent, np.zeros((mosaic.n_nodes, 2)), np.zeros((mosaic.n_nodes, 2))
    dom = mosaic.domain
    rings = [np.asarray(dom.exterior.coords)] + [np.asarray(r.coords) for r in dom.interiors]
    p0 = np.concatenate([r[:-1] for r in rings])
    p1 = np.concatenate([r[1:] for r in rings])
    tol = SNAP_RTOL * math.sqrt(dom.area)
    x = mosaic.nodes[idx]
    # distance of each boundary node to each side, and to each vertex
    d = p1 - p0
    dd = (d * d).sum(axis=1)
    keep = dd > 0
    p0, d, dd = p0[keep], d[keep], dd[keep]
    t = ((x[:, None, :] - p0[None]) * d[None]).sum(axis=2) / dd[None]
    foot = p0[None] + np.clip(t, 0.0, 1.0)[..., None] * d[None]
    dist = np.hypot(*(x[:, None, :] - foot).transpose(2, 0, 1))
    near_vertex = (np.hypot(*(x[:, None, :] - p0[None]).transpose(2, 0, 1)) <= tol).any(axis=1)
    side = np.argmin(dist, axis=1)
    u = d[side] / np.sqrt(dd[side])[:, None]
    # snap axis-aligned tangents exactly, so that a node on a box side keeps its coordinate exactly
    for ax in (0, 1):
        flat = np.abs(u[:, ax]) < 1e-12
        u[flat, ax] = 0.0
        u[flat, 1 - ax] = np.sign(u[flat, 1 - ax])
    u[near_vertex] = 0.0
    tangent[idx] = u
    side_start = np.zeros((mosaic.n_nodes, 2))
    side_vec = np.zeros((mosaic.n_nodes, 2))
    side_start[idx], side_vec[idx] = p0[side], d[side]
    return on, tangent, side_start, side_vec


class SpringModel:
    """The spring system of a mosaic's topology: one cycle as a few sparse products.

    The topology (which node is tied to which cell) is fixed; positions change.
    Building the model precomputes the node–cell incidence ``A`` (V × F, one
    entry per spring), the spring count k of each node and the boundary
    tangents; :meth:`step` then costs two sparse products.

    Parameters
    ----------
    mosaic : Mosaic
        Gives the topology, the domain and the initial positions.
    params : SpringParameters, optional
        Default parameters if not given.

    Raises
    ------
    InstabilityError
        If κ is at or above the stable bound for this mosaic's largest spring count.

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> m = hexagon_lattice(4, 4)
    >>> model = SpringModel(m)
    >>> bool(np.allclose(model.step(m.nodes, m.cell_centroids), m.nodes))  # the honeycomb is a fixed point
    True
    """

    def __init__(self, mosaic: Mosaic, params: SpringParameters | None = None):
        self.params = SpringParameters() if params is None else params
        V, F = mosaic.n_nodes, mosaic.n_cells
        rows = np.asarray(mosaic.cell_nodes)
        cols = np.asarray(mosaic.corner_cell)
        self.incidence = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(V, F))
        self.springs_per_node = np.bincount(rows, minlength=V).astype(float)
        self.on_boundary, self.tangent, side_start, side_vec = _boundary_tangents(mosaic)
        self._boundary_index = np.flatnonzero(self.on_boundary)
        self._boundary_tangent = self.tangent[self._boundary_index]
        self._side_start = side_start[self._boundary_index]
        self._side_vec = side_vec[self._boundary_index]
        self._k_column = self.springs_per_node[:, None]
        self.free = ~self.on_boundary
        self.k_max = int(self.springs_per_node.max())
        self.kappa_bound = self.params.kappa_bound(self.k_max)
        self.monotone_bound = self.params.kappa_bound_monotone(self.k_max)
        self._gain_dry = self.params.kappa * self.params.shrink
        self._gain_wet = self.params.kappa * self.params.swell
        if not self.params.kappa < self.kappa_bound:
            raise InstabilityError(self.unstable_message())

    def spectral_kappa_bound(self, mosaic: Mosaic) -> tuple[float, float]:
        """The stable bound of the cycle for `mosaic` with its centroids moving: ``z* / mu``, and mu.

        mu is the largest eigenvalue of the linearised cycle's operator
        ``K − ∂(A C)/∂x`` (:func:`cycle_spectral_radius`), which exceeds the
        spring count k when area centroids move against a vertex (3.03–3.46 on
        Gilbert mosaics against k = 3); ``z*`` is the root of G(z) = 2.
        """
        mu = cycle_spectral_radius(mosaic, self)
        z = _kappa_at_gain(self.params.a, self.params.b, self.params.N, 1, 2.0)
        return z / max(mu, 1e-12), mu

    def unstable_message(self, detail: str = "") -> str:
        p = self.params
        return (
            f"kappa = {p.kappa:g} is beyond the stable bound kappa < {self.kappa_bound:.4g} for a = {p.a:g}, "
            f"b = {p.b:g}, N = {p.N} and nodes with up to {self.k_max} springs{detail}; "
            f"use kappa below {self.kappa_bound:.4g} (the cycles then converge to the same mosaic)"
        )

    def project(self, g: np.ndarray) -> np.ndarray:
        """Keep only the along-side component of the move of boundary nodes (zero at corners), in place."""
        gb = g[self._boundary_index]
        t = self._boundary_tangent
        g[self._boundary_index] = (gb[:, 0] * t[:, 0] + gb[:, 1] * t[:, 1])[:, None] * t
        return g

    def residual(self, x: np.ndarray, centroids: np.ndarray) -> np.ndarray:
        """(V,) distance of each node from its fixed point, the mean of its cells' centroids.

        Along its side for a node on the domain boundary (up to the end of its
        side, where it stops), zero for a domain corner.
        """
        x = np.asarray(x, dtype=float)
        target = x + self.project(self.pull(x, centroids) / self._k_column)
        d = self._keep_on_sides(target) - x
        return np.hypot(d[:, 0], d[:, 1])

    def pull(self, x: np.ndarray, centroids: np.ndarray) -> np.ndarray:
        """(V, 2) Σ_f (C_f − x) over each node's springs."""
        return self.incidence @ centroids - self.springs_per_node[:, None] * x

    def step(self, x: np.ndarray, centroids: np.ndarray) -> np.ndarray:
        """New node positions after one cycle from positions `x` with cycle-start `centroids`.

        Parameters
        ----------
        x : (V, 2) float
        centroids : (F, 2) float
            The cells' area centroids at the start of the cycle.

        Returns
        -------
        (V, 2) float, a new array (`x` is not modified).
        """
        x = np.asarray(x, dtype=float)
        s_c = self.incidence @ centroids
        k = self._k_column
        # drying: every spring shrinks by s·d0 along n̂, i.e. pulls by s (C_f − x)
        x1 = x + self._gain_dry * self.project(s_c - k * x)
        # wetting: natural lengths from the moved nodes, one step of growth a/b pushes back
        x1 -= self._gain_wet * self.project(s_c - k * x1)
        return self._keep_on_sides(x1)

    # a sliding node stops this fraction of its side short of the side's ends (domain vertices)
    SIDE_MARGIN = 1e-3

    def _keep_on_sides(self, x: np.ndarray) -> np.ndarray:
        """Stop sliding nodes before the ends of their side (in place), so none leaves the domain.

        On a box a node would meet a fixed corner node first; on a domain of many
        short sides (a circle, a photo's region of interest) it could slide past
        the end of its side and out of the domain.
        """
        idx = self._boundary_index
        if len(idx) == 0:
            return x
        d = self._side_vec
        dd = (d * d).sum(axis=1)
        moving = dd > 0
        t = np.where(moving, ((x[idx] - self._side_start) * d).sum(axis=1) / np.where(moving, dd, 1.0), 0.5)
        out = moving & ((t < self.SIDE_MARGIN) | (t > 1 - self.SIDE_MARGIN)) & (self._boundary_tangent != 0).any(axis=1)
        if out.any():
            tc = np.clip(t[out], self.SIDE_MARGIN, 1 - self.SIDE_MARGIN)
            x[idx[out]] = self._side_start[out] + tc[:, None] * d[out]
        return x

    def check(self, before: Mosaic, after: Mosaic, *, cycle: int | None = None,
              initial_areas: np.ndarray | None = None) -> None:
        """Raise :class:`InstabilityError` if a node of `after` is not finite or a cell is inverted or not simple.

        Parameters
        ----------
        before, after : Mosaic
            The mosaic at the start and at the end of a cycle.
        cycle : int, optional
            Its number, for the message.
        initial_areas : (F,) float, optional
            Signed cell areas at the start of the run: a cell that shrank below
            half its initial area before breaking is reported as a gradual
            collapse (a limit of the fixed-topology model, whatever κ), not as
            an overshooting step.
        """
        at = "" if cycle is None else f" at cycle {cycle}"
        if not np.isfinite(after.nodes).all():
            raise InstabilityError(self.unstable_message(f": node positions became non-finite{at}"))
        inverted, tangled = broken_cells(after)
        if len(inverted):
            flipped, broken = inverted, "turned inside out"
        elif len(tangled):
            flipped, broken = tangled, "became self-intersecting (an edge crosses another)"
        else:
            return
        f = int(flipped[0])
        kind = "an interior cell" if before.interior[f] else "a border cell"
        what = f"{len(flipped)} cell(s) {broken}{at} (first: {kind}, cell {f})"
        p = self.params
        if initial_areas is not None:
            shrunk = before.cell_signed_areas[flipped] / np.asarray(initial_areas)[flipped]
            if (shrunk < COLLAPSE_FRACTION).all():
                raise InstabilityError(
                    f"kappa = {p.kappa:g} is within the stable bound kappa < {self.kappa_bound:.4g} (a = {p.a:g}, "
                    f"b = {p.b:g}, N = {p.N}, up to {self.k_max} springs per node), but {what} after shrinking "
                    f"over the cycles to {100 * shrunk.min():.2g}% of its initial area: a cell collapsing in the "
                    "fixed-topology model, not a kappa instability (a smaller kappa only delays it); "
                    "start from another seed or mosaic"
                )
        if p.kappa < self.kappa_bound:
            raise InstabilityError(
                f"kappa = {p.kappa:g} is below the stable bound kappa < {self.kappa_bound:.4g} but above the "
                f"no-overshoot bound {self.monotone_bound:.4g} (a = {p.a:g}, b = {p.b:g}, N = {p.N}, up to "
                f"{self.k_max} springs per node), and {what}: the steps carry nodes past their cells' "
                f"centroids; use kappa below {self.monotone_bound:.4g} (the fixed point does not depend on kappa)"
                if p.kappa > self.monotone_bound else
                f"kappa = {p.kappa:g} is below the no-overshoot bound {self.monotone_bound:.4g} and the stable "
                f"bound {self.kappa_bound:.4g}, but {what}: the simultaneous moves of a thin cell's nodes "
                "crossed; use a smaller kappa (the fixed point does not depend on kappa)"
            )
        raise InstabilityError(self.unstable_message(f": {what}"))


def cycle_spectral_radius(mosaic: Mosaic, model: SpringModel | None = None, *, iterations: int = 60,
                          rng=0) -> float:
    """The largest |eigenvalue| of the linearised cycle operator ``L = K − ∂(A C)/∂x`` at `mosaic`.

    A mode δ of the node positions with ``L δ = mu δ`` changes by the factor
    ``(1 − mu κ s)(1 + mu κ r)`` per cycle, so the cycle is stable for
    ``G(mu κ) < 2`` (module notes). ``L δ = K δ − A (C(x + ε δ) − C(x)) / ε``
    (K the springs per node, A the node–cell incidence, C the area centroids,
    moves of boundary nodes projected on their side) is applied by finite
    differences; mu is found by power iteration (`iterations` products, each
    one centroid computation).

    Examples
    --------
    A honeycomb: a vertex moved alone pulls its three cells' centroids along
    by a sixth each, but modes of neighbouring vertices moving apart do more:

    >>> from crackvision.synth import hexagon_lattice
    >>> 3.0 < cycle_spectral_radius(hexagon_lattice(8, 8)) < 3.2
    True
    """
    model = SpringModel(mosaic) if model is None else model
    x0, c0 = mosaic.nodes, mosaic.cell_centroids
    k = model.springs_per_node[:, None]
    d = model.project(np.random.default_rng(rng).standard_normal(x0.shape))
    scale = math.sqrt(mosaic.domain.area / mosaic.n_cells)
    mu = 0.0
    for _ in range(int(iterations)):
        norm = np.linalg.norm(d)
        if not norm > 0:
            return float(mu)
        d /= norm
        eps = 1e-7 * scale / np.abs(d).max()
        c1 = mosaic.with_nodes(x0 + eps * d).cell_centroids
        d = model.project(k * d - model.incidence @ ((c1 - c0) / eps))
        mu = float(np.linalg.norm(d))
    return mu


def broken_cells(mosaic: Mosaic) -> tuple[np.ndarray, np.ndarray]:
    """The cells that turned inside out and those whose ring is no longer a simple polygon.

    A cell whose fan triangles from its centroid all turn counter-clockwise is
    star-shaped about the centroid, hence simple and counter-clockwise; only the
    other cells (rare: thin or non-convex cells) are tested with shapely. If
    every cell is simple and counter-clockwise, the cells tile the domain
    without overlap (the winding numbers of their rings about any point add up
    to the outer ring's, 1 inside the domain), so the mosaic is planar. This
    costs a few products per ring entry instead of an all-edges intersection test.

    Returns
    -------
    inverted : (I,) int64
        Simple cells whose ring is now clockwise.
    self_intersecting : (S,) int64
        Cells whose ring is not simple.

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(2, 2)
    >>> x = np.array(m.nodes)
    >>> x[np.all(x == [1, 1], axis=1)] = [2.5, 1.0]   # past the right side: cells 2 and 3 tangle
    >>> [a.tolist() for a in broken_cells(m.with_nodes(x))]
    [[], [2, 3]]
    """
    p = mosaic.nodes[mosaic.cell_nodes]
    p -= np.repeat(mosaic.cell_centroids, mosaic.cell_sizes, axis=0)
    e = mosaic.edge_vectors
    fan = p[:, 0] * e[:, 1]
    fan -= p[:, 1] * e[:, 0]
    star = np.minimum.reduceat(fan, mosaic.cell_offsets[:-1]) > 0
    suspects = np.flatnonzero(~star)
    if not len(suspects):
        return suspects, suspects
    entry = np.isin(mosaic.corner_cell, suspects)
    ring_index = np.searchsorted(suspects, mosaic.corner_cell[entry])
    rings = shapely.linearrings(mosaic.nodes[mosaic.cell_nodes[entry]], indices=ring_index)
    simple = shapely.is_simple(rings)
    ccw = shapely.is_ccw(rings)
    return suspects[simple & ~ccw], suspects[~simple]


def wetting_drying_cycle(mosaic: Mosaic, *, a: float = 0.05, b: float = 1.2, N: int = 25,
                         kappa: float = 1.0) -> Mosaic:
    """One wetting–drying cycle of the spring model.

    Parameters
    ----------
    mosaic : Mosaic
        The mosaic at the start of the cycle (not modified).
    a, b, N, kappa : float, float, int, float
        Cycle parameters; see :class:`SpringParameters`.

    Returns
    -------
    Mosaic
        The same cells with the nodes moved.

    Raises
    ------
    ParameterError
        If a parameter is out of range.
    InstabilityError
        If κ is beyond the stable bound, or a cell turned inside out.

    Examples
    --------
    A 2 × 2 block of unit squares: the centre node is the mean of its four cells'
    centroids already and stays; the side midpoints slide along the box.

    >>> from crackvision.synth import square_lattice
    >>> m = square_lattice(2, 2)
    >>> after = wetting_drying_cycle(m, kappa=0.5)
    >>> bool(np.allclose(after.nodes, m.nodes))
    True
    """
    params = SpringParameters(a=a, b=b, N=N, kappa=kappa)
    model = SpringModel(mosaic, params)
    after = mosaic.with_nodes(model.step(mosaic.nodes, mosaic.cell_centroids))
    model.check(mosaic, after)
    return after
