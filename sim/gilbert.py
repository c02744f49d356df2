"""Exact event-driven Gilbert tessellation in a square.

M crack seeds are placed uniformly in the square ``[0, L]²``, each with a uniform
random direction (``directions="uniform"``) or one of two perpendicular directions
(``directions="orthogonal"``, the two crack families of drying mud). From every
seed a straight crack grows in both directions at unit speed; a growing tip stops
for good when it meets a crack that is already there (including one that is
still growing) or the side of the square. The two
halves of a seed make one straight crack, so the seed is not a node: every node
of the result is a T-junction (a tip that stopped on a crack) or lies on the box.

The growth is simulated exactly, event by event. Any meeting of two half-cracks
is a candidate event at the time the *later* of the two arrives at the meeting
point; it stops that later tip, provided the tip is still growing and the
earlier half really reached the point (it had not stopped short of it).
Processing the candidates in time order makes every check exact.

To avoid looking at all O(M²) pairs the growth runs in epochs of doubling time
horizon T. In an epoch only the part each live tip would grow during the epoch
is queried, with a shapely ``STRtree``, against all cracks truncated at T: every
event of the epoch has its stopping tip on that new part, so none is missed.
"""

from __future__ import annotations

import numpy as np
import shapely

from crackvision.errors import MosaicError, ParameterError
from crackvision.mosaic import Mosaic

__all__ = ["gilbert_tessellation", "gilbert_cracks", "DIRECTIONS"]

#: The choices of crack directions: uniform on the circle, or two perpendicular families.
DIRECTIONS = ("uniform", "orthogonal")


def check_size_and_seeds(n_seeds, size) -> tuple[int, float]:
    try:
        L = float(size)
    except (TypeError, ValueError):
        raise ParameterError(f"size (L) must be a positive number, got {size!r}") from None
    if not (np.isfinite(L) and L > 0):
        raise ParameterError(f"size (L) must be a positive finite number (the side of the square), got {size!r}")
    if isinstance(n_seeds, (bool, np.bool_)) or int(n_seeds) != n_seeds:
        raise ParameterError(f"seeds (M) must be an integer, got {n_seeds!r}")
    M = int(n_seeds)
    if M < 2:
        raise ParameterError(f"seeds (M) must be at least 2 (one crack bounds no interior cell), got {M}")
    return M, L


def _check_directions(directions) -> str:
    if not isinstance(directions, str) or directions not in DIRECTIONS:
        raise ParameterError(
            f"directions must be one of {', '.join(repr(d) for d in DIRECTIONS)}, got {directions!r}"
        )
    return directions


def _crack_angles(gen: np.random.Generator, M: int, directions: str) -> np.ndarray:
    """(M,) crack angles in radians, drawn from `gen` after the seed positions.

    ``"uniform"``: M draws uniform on [0, 2π) (the stream every uniform run has
    always used). ``"orthogonal"``: one family angle θ₀ uniform on [0, π/2), then
    M fair coin flips choosing θ₀ or θ₀ + π/2 for each seed.
    """
    if directions == "uniform":
        return gen.uniform(0.0, 2.0 * np.pi, size=M)
    theta0 = gen.uniform(0.0, 0.5 * np.pi)
    family = gen.integers(0, 2, size=M)
    return theta0 + 0.5 * np.pi * family


def _boundary_times(p: np.ndarray, v: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Time at which each ray ``p + t v`` (|v| = 1) leaves ``[0, L]²``, and the axis it leaves by."""
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(v[:, 0] > 0, (L - p[:, 0]) / v[:, 0], np.where(v[:, 0] < 0, -p[:, 0] / v[:, 0], np.inf))
        ty = np.where(v[:, 1] > 0, (L - p[:, 1]) / v[:, 1], np.where(v[:, 1] < 0, -p[:, 1] / v[:, 1], np.inf))
    axis = (ty < tx).astype(np.int64)
    return np.minimum(tx, ty), axis


def gilbert_cracks(n_seeds: int = 120, *, size: float = 100.0, rng=None,
                   directions: str = "uniform") -> dict[str, np.ndarray]:
    """Grow a Gilbert tessellation and return its cracks as raw arrays.

    Parameters
    ----------
    n_seeds : int
        Number M of crack seeds (M >= 2).
    size : float
        Side L of the square domain ``[0, L]²``.
    rng : None, int or numpy.random.Generator
        Source of randomness (passed to :func:`numpy.random.default_rng`).
    directions : {"uniform", "orthogonal"}
        ``"uniform"`` (default): each crack's direction is uniform on the circle.
        ``"orthogonal"``: two perpendicular crack families, as in drying mud. One
        family angle θ₀ is drawn uniformly on [0°, 90°) per tessellation (random,
        not aligned with the box: the families of a field mosaic have no relation
        to a photo's frame, and a box-aligned start would put the box sides along
        one family), and each seed takes θ₀ or θ₀ + 90° with probability 1/2.
        Every interior junction is then a T with angles 90°, 90°, 180°. Two
        cracks of one family never meet, so thin strips between close parallel
        cracks are common. The seed positions are drawn first in both cases,
        so one `rng` seed gives the same seed positions for both choices.

    Returns
    -------
    dict with
        ``seeds`` (M, 2) seed positions; ``directions`` (M, 2) unit vectors;
        ``ends`` (M, 2, 2) end points of the + and - halves (``seed ± t·direction``);
        ``lengths`` (M, 2) lengths of the + and - halves (their stopping times);
        ``stopped_on`` (M, 2) the crack each tip stopped on, -1 for the box;
        ``segments`` (S, 2, 2) the cracks cut at every T-junction on them.

    Examples
    --------
    >>> g = gilbert_cracks(10, size=1.0, rng=0)
    >>> g["segments"].shape[1:], g["lengths"].shape
    ((2, 2), (10, 2))
    >>> bool((g["stopped_on"] != np.arange(10)[:, None]).all())   # no crack stops on itself
    True
    >>> o = gilbert_cracks(10, size=1.0, rng=0, directions="orthogonal")
    >>> a = np.degrees(np.arctan2(o["directions"][:, 1], o["directions"][:, 0])) % 180
    >>> len(np.unique(a.round(9))), round(float(np.ptp(a)), 9)        # two families, 90° apart
    (2, 90.0)
    """
    M, L = check_size_and_seeds(n_seeds, size)
    directions = _check_directions(directions)
    gen = np.random.default_rng(rng)
    seeds = gen.uniform(0.0, L, size=(M, 2))
    angle = _crack_angles(gen, M, directions)
    u = np.column_stack([np.cos(angle), np.sin(angle)])
    growth = _Growth(seeds, u, L)
    t_prev = 0.0
    t_now = 0.5 * L / np.sqrt(M)
    while growth.alive.any():
        growth.stop_tips(*growth.epoch_events(t_prev, t_now))
        t_prev, t_now = t_now, 2.0 * t_now
    lengths = growth.length.reshape(M, 2)
    return {
        "seeds": seeds,
        "directions": u,
        "ends": growth.end.reshape(M, 2, 2),
        "lengths": lengths,
        "stopped_on": growth.stopped_on.reshape(M, 2),
        "segments": growth.segments(),
    }


class _Growth:
    """The state of the growing half-cracks: half h = 2c + 0 grows along +u_c, h = 2c + 1 along -u_c."""

    def __init__(self, seeds: np.ndarray, u: np.ndarray, L: float):
        M = len(seeds)
        self.M, self.L = M, L
        self.crack = np.repeat(np.arange(M), 2)
        self.p = seeds[self.crack]
        self.v = u[self.crack] * np.tile([1.0, -1.0], M)[:, None]
        self.t_box, self.box_axis = _boundary_times(self.p, self.v, L)
        self.alive = np.ones(2 * M, dtype=bool)
        self.length = self.t_box.copy()  # final length of each half; valid once the half has stopped
        self.end = np.empty((2 * M, 2))
        self.stopped_on = np.full(2 * M, -1, dtype=np.int64)
        self.split_crack: list[int] = []  # T-junctions: the crack hit, the signed position on it, the point
        self.split_param: list[float] = []
        self.split_xy: list[np.ndarray] = []

    def epoch_events(self, t_prev: float, t_now: float):
        """The candidate stops of the epoch (t_prev, t_now], in time order.

        Returns the times, the halves that stop, the halves they stop on (-1 for the
        box) and the time at which the blocking half reached the meeting point.
        """
        p, v, crack, alive, t_box = self.p, self.v, self.crack, self.alive, self.t_box
        reach = np.where(alive, np.minimum(t_now, t_box), self.length)
        seg = np.stack([p, p + reach[:, None] * v], axis=1)
        live = np.flatnonzero(alive)
        new = np.stack([p[live] + t_prev * v[live], p[live] + reach[live, None] * v[live]], axis=1)
        tree = shapely.STRtree(shapely.linestrings(seg))
        qi, hj = tree.query(shapely.linestrings(new), predicate="intersects")
        hi = live[qi]
        other = crack[hi] != crack[hj]
        hi, hj = hi[other], hj[other]
        # ray intersection: p_i + t_i v_i = p_j + t_j v_j
        d = p[hj] - p[hi]
        den = v[hi, 0] * v[hj, 1] - v[hi, 1] * v[hj, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ti = (d[:, 0] * v[hj, 1] - d[:, 1] * v[hj, 0]) / den
            tj = (d[:, 0] * v[hi, 1] - d[:, 1] * v[hi, 0]) / den
        ok = (den != 0) & (ti > 0) & (tj > 0)
        hi, hj, ti, tj = hi[ok], hj[ok], ti[ok], tj[ok]
        # the later arrival stops on the earlier one
        later_i = ti > tj
        stopper = np.where(later_i, hi, hj)
        blocker = np.where(later_i, hj, hi)
        t_stop = np.where(later_i, ti, tj)
        t_block = np.where(later_i, tj, ti)
        inside = (t_stop > t_prev) & (t_stop <= t_now) & (t_stop < t_box[stopper])
        stopper, blocker, t_stop, t_block = stopper[inside], blocker[inside], t_stop[inside], t_block[inside]
        # box events of the epoch (blocker -1)
        at_box = live[(t_box[live] > t_prev) & (t_box[live] <= t_now)]
        ev_t = np.concatenate([t_stop, t_box[at_box]])
        ev_h = np.concatenate([stopper, at_box])
        ev_b = np.concatenate([blocker, np.full(len(at_box), -1)])
        ev_tb = np.concatenate([t_block, np.zeros(len(at_box))])
        order = np.argsort(ev_t, kind="stable")
        return ev_t[order].tolist(), ev_h[order].tolist(), ev_b[order].tolist(), ev_tb[order].tolist()

    def stop_tips(self, ev_t, ev_h, ev_b, ev_tb) -> None:
        """Process the events in time order: each stops its tip if still valid when its time comes."""
        p, v, alive, length, L = self.p, self.v, self.alive, self.length, self.L
        for t, h, b, tb in zip(ev_t, ev_h, ev_b, ev_tb):
            if not alive[h]:
                continue
            if b >= 0:
                if not alive[b] and length[b] < tb:
                    continue  # the crack hit had stopped short of this point
                xy = p[h] + t * v[h]
                self.split_crack.append(int(self.crack[b]))
                self.split_param.append(tb if b % 2 == 0 else -tb)
                self.split_xy.append(xy)
                self.stopped_on[h] = self.crack[b]
            else:
                xy = p[h] + t * v[h]
                side = 0.0 if v[h, self.box_axis[h]] < 0 else L
                xy[self.box_axis[h]] = side  # exactly on the box side
                xy = np.clip(xy, 0.0, L)
            alive[h] = False
            length[h] = t
            self.end[h] = xy

    def segments(self) -> np.ndarray:
        """(S, 2, 2) the cracks cut at every T-junction: points along each crack sorted by signed position."""
        M, end = self.M, self.end
        lengths = self.length.reshape(M, 2)
        pt_crack = np.concatenate([np.arange(M), np.arange(M), np.asarray(self.split_crack, dtype=np.int64)])
        pt_param = np.concatenate([lengths[:, 0], -lengths[:, 1], np.asarray(self.split_param, dtype=float)])
        pt_xy = np.concatenate([end[0::2], end[1::2], np.asarray(self.split_xy, dtype=float).reshape(-1, 2)])
        order = np.lexsort((pt_param, pt_crack))
        pc, pxy = pt_crack[order], pt_xy[order]
        same = pc[1:] == pc[:-1]
        return np.stack([pxy[:-1][same], pxy[1:][same]], axis=1)


def gilbert_tessellation(n_seeds: int = 120, *, size: float = 100.0, rng=None, units: str = "1",
                         directions: str = "uniform") -> Mosaic:
    """A Gilbert tessellation of the square ``[0, L]²`` as a :class:`~crackvision.mosaic.Mosaic`.

    Parameters
    ----------
    n_seeds : int
        Number M of crack seeds (M >= 2); default 120 (the paper's setup).
    size : float
        Side L of the square; default 100.
    rng : None, int or numpy.random.Generator
        Source of randomness (passed to :func:`numpy.random.default_rng`).
    units : str
        Length unit recorded on the mosaic.
    directions : {"uniform", "orthogonal"}
        Crack directions uniform on the circle (default), or two perpendicular
        families at a random angle θ₀ and θ₀ + 90°, each seed choosing one with
        probability 1/2 (:func:`gilbert_cracks`).

    Returns
    -------
    Mosaic
        Domain ``(0, 0, L, L)``. Every node is either a T-junction of three edges
        (a tip that stopped on another crack) or on the box; there are exactly
        ``2 M + 4`` nodes (one per crack tip, plus the box corners).

    Raises
    ------
    ParameterError
        If M < 2, L is not a positive finite number, or `directions` is not one of
        :data:`DIRECTIONS`.
    MosaicError
        If noding the cracks did not give one node per tip (never expected).

    Examples
    --------
    >>> m = gilbert_tessellation(40, size=10.0, rng=1)
    >>> m.n_nodes, round(float(m.cell_areas.sum()), 9)
    (84, 100.0)
    >>> from crackvision.metrics import junction_angles
    >>> o = gilbert_tessellation(40, size=10.0, rng=1, directions="orthogonal")
    >>> sorted(set(np.round(junction_angles(o), 6).tolist()))       # every junction a right-angled T
    [90.0, 180.0]
    """
    M, L = check_size_and_seeds(n_seeds, size)
    directions = _check_directions(directions)
    g = gilbert_cracks(M, size=L, rng=rng, directions=directions)
    mosaic = Mosaic.from_segments(g["segments"], domain=(0.0, 0.0, L, L), units=units)
    if mosaic.n_nodes != 2 * M + 4:
        raise MosaicError(
            f"noding the Gilbert cracks gave {mosaic.n_nodes} nodes instead of 2 M + 4 = {2 * M + 4}; "
            "two tips probably ended within rounding of each other: try another rng seed"
        )
    return mosaic
