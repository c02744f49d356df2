"""A simulation run: wetting–drying cycles from an initial mosaic until the stopping rule.

:func:`run_simulation` starts from a Gilbert tessellation (the default) or from
any :class:`~crackvision.mosaic.Mosaic` (a photo's measured mosaic, a Voronoi, a
lattice, a file written by crackvision), applies cycles of the spring model
(:mod:`sim.springs`) and records the metrics of :mod:`crackvision.metrics` after
every cycle, with the maturity time T of each cycle. It stops when every node
is within `tol` mean cell sizes of its fixed point (the residual rule) or, with
``stop="paper"``, when the largest change of a node's displacement between two
cycles is at most `tol`; or after `max_cycles`. The result says which. A cell
that a cycle would break is removed by a T2 event and the cycle taken again.

A run is reproducible from :attr:`SimulationResult.parameters`: every parameter,
the integer RNG seed that grew the Gilbert tessellation and the package version
are recorded (:func:`rerun` repeats a run from them).

The topology changes only by the recorded events, so the mosaic after any
recorded cycle t is the initial mosaic after the events up to t
(:func:`crackvision.topology.replay`) with the positions x_t:
:attr:`SimulationResult.node_positions` keeps x_t for every cycle whose metrics
were recorded (:meth:`SimulationResult.mosaic_at`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from crackvision.errors import MosaicError, NoInteriorCellsError, ParameterError
from crackvision.metrics import compute_metrics, fit_energy_power_law
from crackvision.mosaic import Mosaic
from crackvision.schema import RUN, SCHEMA_VERSION, TRAJECTORY_KEYS, metric_record
from crackvision.topology import TopologyEvent, absorb_cell, merge_cell, replay, t2_point

from .gilbert import check_size_and_seeds, gilbert_tessellation
from .springs import InstabilityError, SpringModel, SpringParameters, broken_cells

__all__ = ["run_simulation", "rerun", "SimulationResult", "load_initial_mosaic", "estimate_work", "WorkEstimate",
           "TRAJECTORY_COLUMNS", "FITTED_QUANTITIES", "WORK_RATES"]

#: Scalar columns of the trajectory, in order (the angle histogram is kept apart): the run's own
#: (:data:`crackvision.schema.RUN`) then the metrics recorded every cycle (:data:`crackvision.schema.MOSAIC`).
TRAJECTORY_COLUMNS = TRAJECTORY_KEYS
#: The metrics of a trajectory row, from :func:`crackvision.schema.metric_record`.
_ROW_METRICS = tuple(k for k in TRAJECTORY_KEYS if k not in RUN)

#: The trajectory columns fitted as Q = α λ^(−β) over a run, with what each is.
FITTED_QUANTITIES = {
    "E": "crack energy E = gamma * (sum of cell areas) + eta * (crack length) (crackvision.metrics.crack_energy)",
    "epsilon": "geometrical energy epsilon, summed over interior cells (crackvision.metrics.geometric_energy)",
    "epsilon_hat": "normalised geometrical energy epsilon / sum of G_hex A_i^2 over interior cells (1: honeycomb)",
}


@dataclass
class SimulationResult:
    """The outcome of :func:`run_simulation`.

    Attributes
    ----------
    initial, final : Mosaic
        The mosaic before the first cycle and after the last one (always planar).
    trajectory : dict of str to (T + 1,) ndarray
        One entry per :data:`TRAJECTORY_COLUMNS`; row 0 is the initial mosaic
        (cycle 0, zero displacement), row t the mosaic after cycle t. Metrics are
        NaN when they were not computed (``metrics=False``, no interior cell).
    angle_counts : (T + 1, B) int ndarray
        Junction-angle histogram of every row (empty when metrics are off).
    angle_bin_edges : (B + 1,) ndarray, degrees
    snapshots : list of (int, Mosaic)
        ``(cycle, mosaic)`` every `snapshot_every` cycles, with cycle 0 and the last.

    The trajectory's ``T`` is the maturity time (``cycle`` times
    :attr:`sim.springs.SpringParameters.maturity_step`, recorded as
    ``parameters["maturity_step"]``), ``residual`` the largest distance of a node
    from its fixed point over the mean cell size, ``cells`` the number of cells
    and ``t2_events`` the T2 events so far.
    converged : bool
        Whether the stopping rule (not `max_cycles`) ended the run.
    stop_reason : str
        ``"converged"``, ``"max_cycles"`` or ``"inverted"`` (see :attr:`error`).
    n_cycles : int
    parameters : dict
        Everything needed to repeat the run (:func:`rerun`).
    fits : dict of str to PowerLawFit
        For each of :data:`FITTED_QUANTITIES` (``"E"``, ``"epsilon"``,
        ``"epsilon_hat"``), the fit Q = α λ^(−β) over the recorded cycles
        (:func:`crackvision.metrics.fit_energy_power_law`: α, β, R², the cycles
        fitted). A quantity is absent when it cannot be fitted (metrics off, fewer
        than two distinct λ).
    node_cycles : (T,) int64 ndarray
        The cycles whose node positions are kept: every cycle whose metrics were
        recorded, with cycle 0 and the last always.
    node_positions : list of (V_t, 2) float64 ndarray
        The node positions after each of `node_cycles`, in the node order of
        the mosaic of that cycle: the initial mosaic after the `events` up to
        that cycle (written to ``nodes.npz`` by :func:`sim.output.write_run`).
    error : str or None
        The instability message when ``stop_reason == "inverted"``.
    kappa_bound, monotone_bound : float
        The stable and the no-overshoot bounds on κ for the final topology
        (:func:`sim.springs.stable_kappa_bound`, :func:`sim.springs.monotone_kappa_bound`).
    events : list of TopologyEvent
        The T2 events, in order (:mod:`crackvision.topology`).
    warnings : list of str
        What the user should know about the run (it met its stopping rule in
        the first two cycles).
    """

    initial: Mosaic
    final: Mosaic
    trajectory: dict
    angle_counts: np.ndarray
    angle_bin_edges: np.ndarray
    snapshots: list
    converged: bool
    stop_reason: str
    n_cycles: int
    parameters: dict
    fits: dict = field(default_factory=dict)
    node_cycles: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    node_positions: list = field(default_factory=list)
    error: str | None = None
    kappa_bound: float = math.nan
    monotone_bound: float = math.nan
    events: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    def mosaic_at(self, cycle: int) -> Mosaic:
        """The mosaic after `cycle`, one of :attr:`node_cycles` (``initial.with_nodes(x_cycle)``).

        Raises
        ------
        ParameterError
            If the node positions of that cycle were not kept.
        """
        hit = np.flatnonzero(self.node_cycles == cycle)
        if not len(hit):
            raise ParameterError(f"the node positions of cycle {cycle} were not kept; kept are the cycles whose "
                                 "metrics were recorded (see node_cycles; use metrics_every=1 for all)")
        return self.topology_at(cycle).with_nodes(self.node_positions[hit[0]])

    def topology_at(self, cycle: int) -> Mosaic:
        """The initial mosaic after the T2 events of cycles up to `cycle` (its positions are not those of `cycle`)."""
        return replay(self.initial, [e for e in self.events if e.cycle <= cycle])

    def summary(self) -> dict:
        """A JSON-ready dict: parameters, outcome, fits, and the first and last rows."""
        def row(i):
            return {k: _json(self.trajectory[k][i]) for k in TRAJECTORY_COLUMNS}

        return {
            "parameters": dict(self.parameters),
            "converged": bool(self.converged),
            "stop_reason": self.stop_reason,
            "n_cycles": int(self.n_cycles),
            "kappa_bound": _json(self.kappa_bound),
            "monotone_kappa_bound": _json(self.monotone_bound),
            "t2_events": [e.to_dict() for e in self.events],
            "warnings": list(self.warnings),
            "schema_version": SCHEMA_VERSION,
            "fits": {k: {"quantity": k, "definition": FITTED_QUANTITIES[k], **_json_dict(f.to_dict())}
                     for k, f in self.fits.items()},
            "error": self.error,
            "initial": row(0),
            "final": row(-1),
        }


def _json(x):
    if isinstance(x, (np.integer, int)) and not isinstance(x, bool):
        return int(x)
    x = float(x)
    return x if math.isfinite(x) else None


def _json_dict(d: dict) -> dict:
    """Non-finite floats of a flat dict as None (JSON has no NaN)."""
    return {k: (_json(v) if isinstance(v, float) else v) for k, v in d.items()}


#: Costs of a run's parts, from the tables of docs/performance.md ("Simulator", "Metrics (core)"), rounded
#: up: (fixed seconds, seconds per cell) of one call, and the memory of the run.
WORK_RATES = {
    "gilbert": (0.0, 1.0e-4),          # growth + Mosaic.from_segments: 0.94 s at 10^4 seeds (table 3)
    "cycle": (2.5e-4, 1.0e-6),         # step + checks: 0.28 ms at 121 cells, 10.4 ms at 10^4 (table 5)
    "metrics": (1.5e-3, 9.0e-6),       # without d_H, d_M: 1.5 ms at 121 cells (table 1), 0.9 s at 10^5 (core parts)
    "hausdorff": (3.0e-2, 3.0e-5),     # d_H and d_M: 30 ms at 121 cells (table 1), 1.6-3 s at 10^5 (core)
    "write": (2.0, 2.0e-5),            # run.json, figures, and one GeoJSON per 10^5 cells in about 2 s
    "bytes_base": 1.0e8,               # the interpreter and its libraries
    "bytes_per_cell": 2.0e4,           # peak while measuring with d_H (7e3 without): 10^4 cells, 300 MB
}


@dataclass(frozen=True)
class WorkEstimate:
    """What a run will cost at most, from :data:`WORK_RATES` (:func:`estimate_work`).

    Attributes
    ----------
    cells, nodes : int
        Of the initial mosaic (for a Gilbert tessellation, M + 1 cells and 2M + 4 nodes).
    cycles : int
        The most cycles (`max_cycles`; a run that converges stops sooner).
    seconds : float
        Upper estimate of the time, growth, cycles, metrics and writing.
    bytes : float
        Upper estimate of the peak memory: the node positions of every recorded
        cycle, the snapshots, and the work of measuring one mosaic.
    """

    cells: int
    nodes: int
    cycles: int
    seconds: float
    bytes: float

    def describe(self) -> str:
        """A short sentence: cells, cycles, time and memory.

        Examples
        --------
        >>> WorkEstimate(cells=121, nodes=244, cycles=1000, seconds=36.0, bytes=1.05e8).describe()
        '121 cells for up to 1000 cycles: up to about 36 s and 105 MB'
        """
        t = self.seconds
        when = f"{t:.0f} s" if t < 120 else f"{t / 60:.0f} min" if t < 7200 else f"{t / 3600:.0f} h"
        b = self.bytes
        size = f"{b / 1e6:.0f} MB" if b < 1e9 else f"{b / 1e9:.1f} GB"
        return f"{self.cells} cells for up to {self.cycles} cycles: up to about {when} and {size}"


def estimate_work(initial: Mosaic | None = None, *, n_seeds: int = 120, size: float = 100.0, max_cycles: int = 1000,
                  metrics: bool = True, hausdorff: bool = True, metrics_every: int = 1, hausdorff_every: int = 1,
                  snapshot_every: int = 0) -> WorkEstimate:
    """The most time and memory a :func:`run_simulation` with these options takes, before any of it is done.

    Every cycle up to `max_cycles` is counted (a run that converges stops sooner),
    at the rates of :data:`WORK_RATES`, measured on the machine of
    docs/performance.md: another machine may be a few times faster or slower.

    Parameters
    ----------
    initial : Mosaic, optional
        The starting mosaic; by default a Gilbert tessellation of `n_seeds` seeds.
    n_seeds, size, max_cycles, metrics, hausdorff, metrics_every, hausdorff_every, snapshot_every
        As for :func:`run_simulation` (and checked as it checks them).

    Returns
    -------
    WorkEstimate

    Examples
    --------
    >>> e = estimate_work(n_seeds=10**6)
    >>> e.cells, e.seconds > 3600, e.bytes > 1e10
    (1000001, True, True)
    """
    if initial is None:
        M, _ = _size_and_seeds(n_seeds, size)
        cells, nodes = M + 1, 2 * M + 4
        grow = WORK_RATES["gilbert"][1] * M
    else:
        cells, nodes, grow = int(initial.n_cells), int(initial.n_nodes), 0.0
    cycles = _count("max_cycles", max_cycles, 0)
    metrics_every = _count("metrics_every", metrics_every, 1)
    hausdorff_every = _count("hausdorff_every", hausdorff_every, 1)
    snapshot_every = _count("snapshot_every", snapshot_every, 0)

    def cost(part: str, calls: float) -> float:
        fixed, per_cell = WORK_RATES[part]
        return calls * (fixed + per_cell * cells)

    records = cycles // metrics_every + 2 if metrics else 2
    with_dh = min(records, cycles // hausdorff_every + 2) if metrics and hausdorff else 0
    snapshots = cycles // snapshot_every + 2 if snapshot_every else 2
    seconds = (grow + cost("cycle", cycles) + cost("metrics", records if metrics else 0) + cost("hausdorff", with_dh)
               + cost("write", 1) + WORK_RATES["write"][1] * cells * snapshots)
    per_cell = WORK_RATES["bytes_per_cell"] if with_dh else WORK_RATES["bytes_per_cell"] * 0.35
    memory = WORK_RATES["bytes_base"] + per_cell * cells + 16.0 * nodes * (records + snapshots)
    return WorkEstimate(cells=cells, nodes=nodes, cycles=cycles, seconds=float(seconds), bytes=float(memory))


def _size_and_seeds(n_seeds, size) -> tuple[int, float]:
    """M and L of a Gilbert tessellation, checked: L at most the largest coordinate a mosaic holds."""
    from crackvision.mosaic import MAX_COORDINATE

    M, L = check_size_and_seeds(n_seeds, size)
    if L > MAX_COORDINATE:
        raise ParameterError(f"size (L) = {L:g} is beyond {MAX_COORDINATE:g}, the largest coordinate a mosaic "
                             "holds; give the side in a larger unit")
    return M, L


def _version() -> str:
    try:
        from crackvision import __version__
    except ImportError:  # pragma: no cover
        return "unknown"
    return __version__


def _count(name: str, value, low: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not float(value).is_integer() or int(value) < low:
        raise ParameterError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _check_tol(tol) -> float:
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        raise ParameterError(f"tol must be a number (a length in mosaic units), got {tol!r}") from None
    if not (math.isfinite(tol) and tol >= 0):
        raise ParameterError(f"tol = {tol} must be a finite length >= 0 (the stopping threshold on node moves)")
    return tol


def load_initial_mosaic(path, *, with_frame: bool = False):
    """Read a mosaic written by crackvision (GeoJSON, JSON or NPZ) to start a run from.

    Parameters
    ----------
    path : str or Path
    with_frame : bool
        Also return the file's frame (``"image"`` for a photo's mosaic), as
        :func:`crackvision.io.read_mosaic` does.

    Raises
    ------
    InputFileError
        If the file is missing, unreadable or of an unknown kind.
    """
    from crackvision.io import read_mosaic

    return read_mosaic(Path(path), with_frame=with_frame)


STOP_RULES = ("residual", "paper")
#: Default tolerance of each stopping rule: relative to the mean cell size (residual), absolute (paper).
DEFAULT_TOL = {"residual": 1e-3, "paper": 1e-3}
#: A cycle that breaks more than this share of the cells (at least MAX_T2_PER_CYCLE_MIN) is unstable, not T2;
#: so is a run whose events removed more than MAX_T2_RUN_SHARE of its initial cells.
MAX_T2_SHARE = 0.02
MAX_T2_PER_CYCLE_MIN = 8
MAX_T2_RUN_SHARE = 0.1
#: A T2 merge may make a node of at most this many cells; a cell whose merge would make more (a thin strip with
#: T-junctions along its sides) joins its neighbour instead (crackvision.topology.absorb_cell).
MAX_MERGED_CELLS = 4


def run_simulation(initial: Mosaic | None = None, *, a: float = 0.05, b: float = 1.2, N: int = 25,
                   kappa: float = 1.0, n_seeds: int = 120, size: float = 100.0, rng=None,
                   directions: str = "uniform", stop: str = "residual", tol: float | None = None,
                   max_cycles: int = 1000, metrics: bool = True, hausdorff: bool = True, metrics_every: int = 1,
                   hausdorff_every: int = 1,
                   tau: float = 10.0, delta: float | None = None, gamma: float = 0.0, eta: float = 1.0,
                   snapshot_every: int = 0, fixed_topology: bool = False, raise_on_inversion: bool = True,
                   callback: Callable[[int, float, float], None] | None = None,
                   source: str | None = None, frame: str = "cartesian") -> SimulationResult:
    """Run the wetting–drying spring model until the stopping rule.

    Parameters
    ----------
    initial : Mosaic, optional
        The starting mosaic. By default a Gilbert tessellation of `n_seeds`
        seeds in ``[0, size]²`` grown with `rng`.
    a, b, N, kappa : float, float, int, float
        Cycle parameters (:class:`~sim.springs.SpringParameters`).
    n_seeds : int
        Gilbert seeds M (only without `initial`).
    size : float
        Side L of the Gilbert square (only without `initial`).
    rng : None, int or numpy.random.Generator
        Randomness of the Gilbert tessellation. An integer seed is drawn from it
        and recorded, so the run can be repeated.
    directions : {"uniform", "orthogonal"}
        Crack directions of the Gilbert tessellation (only without `initial`;
        :func:`sim.gilbert.gilbert_tessellation`).
    stop : {"residual", "paper"}
        The stopping rule. ``"residual"`` (default): stop when every node is
        within ``tol`` × the mean cell size (the square root of the mean cell
        area) of its fixed point, the mean of its cells' centroids (along its
        side for a node on the domain boundary); it does not depend on the
        units, a, b, N or κ. ``"paper"``: stop when
        ``max |Δx_t − Δx_{t−1}| <= tol`` in mosaic units (the paper's rule, for
        L = 100), which a slow run meets while nodes are still far from their
        fixed points.
    tol : float, optional
        The tolerance of the rule (default :data:`DEFAULT_TOL`: 1e-3 for both).
    max_cycles : int
        Stop after this many cycles at most.
    metrics : bool
        Record the metrics every `metrics_every` cycles (and for the first and last mosaic).
    hausdorff : bool
        Include d_H and d_M (the costliest metrics, computed together) in them.
    metrics_every : int
    hausdorff_every : int
        Compute d_H and d_M only every this many cycles (and for the first and
        last mosaic); NaN in between. They cost several times the other metrics.
    tau, delta : float
        Passed to :func:`crackvision.metrics.compute_metrics`.
    gamma, eta : float
        Coefficients of the crack energy E = γ Σ A + η L recorded every cycle and
        fitted against λ (default γ = 0, η = 1: E is the crack length; Σ A is
        the constant domain area, so γ only adds a constant that dilutes β).
    snapshot_every : int
        Keep the mosaic every this many cycles (0: only the initial and final).
    fixed_topology : bool
        If False (default), a cell that a cycle would turn inside out or make
        self-intersecting is removed by a T2 event
        (:func:`crackvision.topology.merge_cell`: its nodes merge into one;
        where that would make a node of more springs than κ allows, it joins its
        neighbour instead, :func:`crackvision.topology.absorb_cell`) and the
        cycle is taken again; each event is recorded (:attr:`SimulationResult.events`).
        A cycle that would break more than 1 % of the cells (at least 5) is an
        instability, not a vanishing cell, and stops the run. If True, any
        broken cell stops the run (the paper's fixed topology).
    raise_on_inversion : bool
        If the run stops on a broken cell: raise :class:`~sim.springs.InstabilityError`
        (default; the partial result is its ``result`` attribute), or return the
        result so far with ``stop_reason == "inverted"``.
    callback : callable, optional
        Called as ``callback(cycle, max_displacement, residual)`` after every
        cycle (`residual` is the quantity of the stopping rule).
    source : str, optional
        A description of `initial` recorded in the parameters (e.g. a file name).
    frame : {"cartesian", "image"}
        The coordinate frame of `initial` (``"image"`` for a photo's mosaic: y is
        the row), recorded so that the run's mosaic files are written the right
        way up (:func:`crackvision.io.write_mosaic`).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        If a parameter is out of range.
    InstabilityError
        If κ is beyond the stable bound, or the run stopped on broken cells
        (the message names the stable and the no-overshoot bounds: from a
        Gilbert start, κ above the no-overshoot bound turns thin cells inside
        out in the first cycles).

    Examples
    --------
    >>> r = run_simulation(n_seeds=30, size=10.0, rng=2, hausdorff=False)
    >>> r.converged, bool(r.trajectory["lambda"][-1] > r.trajectory["lambda"][0])
    (True, True)
    >>> bool(r.trajectory["T"][-1] == r.n_cycles * r.parameters["maturity_step"])
    True
    >>> r2 = rerun(r.parameters, hausdorff=False)
    >>> bool(np.array_equal(r2.final.nodes, r.final.nodes))
    True
    """
    params = SpringParameters(a=a, b=b, N=N, kappa=kappa)
    for name, value in (("gamma", gamma), ("eta", eta)):
        try:
            ok = math.isfinite(float(value))
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok:
            raise ParameterError(f"{name} must be a finite coefficient of the crack energy "
                                 f"E = gamma * (cell areas) + eta * (crack length), got {value!r}")
    if stop not in STOP_RULES:
        raise ParameterError(f"stop must be one of {', '.join(STOP_RULES)} (the stopping rule), got {stop!r}")
    tol = _check_tol(DEFAULT_TOL[stop] if tol is None else tol)
    max_cycles = _count("max_cycles", max_cycles, 0)
    snapshot_every = _count("snapshot_every", snapshot_every, 0)
    metrics_every = _count("metrics_every", metrics_every, 1)
    hausdorff_every = _count("hausdorff_every", hausdorff_every, 1)
    record = {
        **params.as_dict(),
        "stop": stop,
        "tol": tol,
        "max_cycles": max_cycles,
        "fixed_topology": bool(fixed_topology),
        "maturity_step": params.maturity_step,
        "tau": float(tau),
        "metrics_every": metrics_every,
        "hausdorff": bool(hausdorff),
        "hausdorff_every": hausdorff_every,
        "delta": None if delta is None else float(delta),
        "gamma": float(gamma),
        "eta": float(eta),
        "version": _version(),
    }
    gilbert = initial is None
    if gilbert:
        M, L = _size_and_seeds(n_seeds, size)
        seed = draw_seed(rng)
        if directions == "uniform":
            initial = gilbert_tessellation(M, size=L, rng=seed)
        else:
            initial = gilbert_tessellation(M, size=L, rng=seed, directions=directions)
        record.update(source="gilbert", n_seeds=M, size=L, rng_seed=seed, directions=directions)
    else:
        if not isinstance(initial, Mosaic):
            raise ParameterError(f"initial must be a crackvision Mosaic, got {type(initial).__name__}")
        from crackvision.io import FRAMES

        if frame not in FRAMES:
            raise ParameterError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")
        record.update(source=source or "mosaic", n_seeds=None, size=None, rng_seed=None,
                      cells=int(initial.n_cells), frame=frame)
    # the interior flags are kept explicit, so that each new mosaic does not recompute them from the domain
    initial = initial.with_interior(initial.interior)
    model = SpringModel(initial, params)
    bound, mu = model.spectral_kappa_bound(initial)
    record.update(kappa_bound=model.kappa_bound, kappa_bound_linear=model.linear_bound,
                  kappa_bound_start=bound, spectral_radius_start=mu)
    run = _Run(initial, model, params, record, stop=stop, tol=tol, max_cycles=max_cycles, metrics=metrics,
               metric_options=dict(tau=tau, delta=delta, gamma=gamma, eta=eta, hausdorff=hausdorff,
                                   hausdorff_every=hausdorff_every, metrics_every=metrics_every),
               snapshot_every=snapshot_every, fixed_topology=fixed_topology)
    return run.go(callback=callback, raise_on_inversion=raise_on_inversion)


class _Run:
    """The state of one run: the current mosaic and model, the rows recorded, the events."""

    def __init__(self, initial, model, params, record, *, stop, tol, max_cycles, metrics, metric_options,
                 snapshot_every, fixed_topology):
        self.initial, self.current, self.model, self.params, self.record = initial, initial, model, params, record
        self.stop, self.tol, self.max_cycles, self.metrics = stop, tol, max_cycles, metrics
        self.opts = metric_options
        self.snapshot_every, self.fixed_topology = snapshot_every, fixed_topology
        self.rows: list[dict] = []
        self.hists: list = []
        self.bin_edges = np.zeros(0)
        self.kept: list[tuple[int, np.ndarray]] = []
        self.snapshots = [(0, initial)]
        self.events: list[TopologyEvent] = []
        self.warnings: list[str] = []
        self.initial_areas = initial.cell_signed_areas
        self.step_T = params.maturity_step
        if not params.kappa < record["kappa_bound_start"]:
            self.warnings.append(
                f"kappa = {params.kappa:g} is beyond the stable bound of the starting mosaic, "
                f"{record['kappa_bound_start']:.3g} (its thin cells give the cycle an eigenvalue of "
                f"{record['spectral_radius_start']:.3g}, against about 3 once relaxed): expect those cells to turn "
                "inside out in the first cycles" + ("" if fixed_topology else " and be removed by T2 events"))

    # ------------------------------------------------------------ recording
    def _row(self, cycle, disp, change, residual) -> dict:
        row = dict.fromkeys(TRAJECTORY_COLUMNS, math.nan)
        row.update(cycle=cycle, T=cycle * self.step_T, max_displacement=disp, max_change=change, residual=residual,
                   total_cells=self.current.n_cells, t2_events=len(self.events))
        return row

    def measure(self, cycle: int, disp: float, change: float, residual: float, last: bool = True) -> None:
        m = self.current
        row = self._row(cycle, disp, change, residual)
        self.kept.append((cycle, m.nodes))  # read-only, never changed: no copy needed
        if self.metrics:
            o = self.opts
            with_dh = o["hausdorff"] and (last or cycle % o["hausdorff_every"] == 0)
            try:
                r = compute_metrics(m, tau=o["tau"], delta=o["delta"], n_boot=0, gamma=o["gamma"], eta=o["eta"],
                                    hausdorff=with_dh)
            except NoInteriorCellsError:
                r = None
            if r is not None:
                row.update(metric_record(r, _ROW_METRICS))
                self.hists.append(np.asarray(r.angle_counts))
                self.bin_edges = np.asarray(r.angle_bin_edges)
            else:
                self.hists.append(None)
        self.rows.append(row)

    def skip(self, cycle, disp, change, residual) -> None:
        """A row without metrics."""
        self.rows.append(self._row(cycle, disp, change, residual))
        if self.metrics:
            self.hists.append(None)

    # ------------------------------------------------------------ the cycle
    def residual(self, m: Mosaic) -> float:
        """Largest distance of a node from the mean of its cells' centroids, over the mean cell size."""
        return float(self.model.residual(m.nodes, m.cell_centroids).max() / math.sqrt(m.domain.area / m.n_cells))

    def step(self, cycle: int) -> Mosaic:
        """The mosaic after `cycle`, removing the cells that would break by T2 events.

        The events, the new topology and its model are kept only if the cycle
        succeeds: on an InstabilityError (or a MosaicError of a cell that cannot
        be removed) the run's state is that of the cycle's start.
        """
        cap = max(MAX_T2_PER_CYCLE_MIN, int(MAX_T2_SHARE * self.initial.n_cells))
        run_cap = max(cap, int(MAX_T2_RUN_SHARE * self.initial.n_cells))
        cur, model, events, removed_here = self.current, self.model, [], 0
        while True:
            x = model.step(cur.nodes, cur.cell_centroids)
            if not np.isfinite(x).all():
                raise InstabilityError(model.unstable_message(f": node positions became non-finite at cycle {cycle}"))
            new = cur.with_nodes(x)
            try:
                model.check(cur, new, cycle=cycle,
                            initial_areas=None if (self.events or events) else self.initial_areas)
                break
            except InstabilityError as exc:
                if self.fixed_topology:  # (a model beyond its bound is refused when it is built)
                    raise
                inverted, tangled = broken_cells(new)
                broken = np.union1d(inverted, tangled)
                so_far = sum(e.removed for e in self.events) + removed_here
                if removed_here + 1 > cap or len(broken) > cap or so_far + 1 > run_cap:
                    raise InstabilityError(
                        f"{exc} ({len(broken)} cell(s) break at cycle {cycle} after {removed_here} removed by T2 "
                        f"events in it and {so_far} in the run: more than vanishing cells, at most {cap} per cycle "
                        f"and {run_cap} per run)") from None
                f = int(broken[np.argmin(cur.cell_areas[broken])])
                cur, model, event = self._remove(cur, f, cycle)
                events.append(event)
                removed_here += event.removed
        self.current, self.model = cur, model
        self.events.extend(events)
        return new

    def _remove(self, cur: Mosaic, f: int, cycle: int):
        """Cell `f` removed by a T2 event, or, where merging its nodes cannot be done, would make a node of more
        than :data:`MAX_MERGED_CELLS` cells or more springs than κ allows, joined to its neighbour; the new
        mosaic, its model and the event."""
        try:  # t2_point refuses a cell holding two domain vertices, merge_cell one a neighbour would pinch
            point = t2_point(cur, f)
            after, removed = merge_cell(cur, f, point)
            if after.node_cell_counts[-1] <= MAX_MERGED_CELLS:
                return after, SpringModel(after, self.params), TopologyEvent(
                    cycle=cycle, cell=f, point=(float(point[0]), float(point[1])), removed=removed)
        except (MosaicError, InstabilityError):
            pass
        after, removed = absorb_cell(cur, f)  # a MosaicError here stops the run
        c = cur.cell_centroids[f]
        return after, SpringModel(after, self.params), TopologyEvent(
            cycle=cycle, cell=f, point=(float(c[0]), float(c[1])), removed=removed, kind="absorb")

    def go(self, *, callback, raise_on_inversion) -> SimulationResult:
        self.measure(0, 0.0, 0.0, self.residual(self.initial))
        prev_dx = np.zeros_like(self.initial.nodes)
        converged, stop_reason, error = False, "max_cycles", None
        cycle, measured_last = 0, True
        every = self.opts["metrics_every"]
        for cycle in range(1, self.max_cycles + 1):
            n_events = len(self.events)
            try:
                new = self.step(cycle)
            except (InstabilityError, MosaicError) as exc:
                error, stop_reason, cycle = str(exc), "inverted", cycle - 1
                if raise_on_inversion:
                    if not isinstance(exc, InstabilityError):
                        exc = InstabilityError(str(exc))
                    exc.result = self.finish(False, stop_reason, cycle, error, measured_last)
                    raise exc from None
                break
            dx = new.nodes - self.current.nodes  # from the cycle's start (after its T2 events, if any)
            disp = float(np.hypot(dx[:, 0], dx[:, 1]).max())
            if len(self.events) > n_events:  # new nodes: the change is measured from this cycle on
                prev_dx = np.zeros_like(dx)
            change = float(np.hypot(*(dx - prev_dx).T).max())
            prev_dx = dx
            self.current = new
            residual = self.residual(new)
            done = (residual if self.stop == "residual" else change) <= self.tol
            last = done or cycle == self.max_cycles
            measured_last = self.metrics and (cycle % every == 0 or last)
            if measured_last:
                self.measure(cycle, disp, change, residual, last=last)
            else:
                self.skip(cycle, disp, change, residual)
            if self.snapshot_every and cycle % self.snapshot_every == 0:
                # a fresh mosaic holds only the node array, not the current one's cached geometry
                self.snapshots.append((cycle, new.with_nodes(new.nodes)))
            if callback is not None:
                callback(cycle, disp, residual if self.stop == "residual" else change)
            if done:
                converged, stop_reason = True, "converged"
                break
        else:
            cycle = self.max_cycles
        if converged and cycle <= 2:
            self.warnings.append(
                f"the run met its stopping rule ({self.stop}, tol {self.tol:g}) in the first two cycles (after "
                f"{cycle}), at maturity time T = {cycle * self.step_T:.3g}: the mosaic may be at its fixed point "
                "already, or the rule too "
                "loose for it" + (" (the paper's rule measures moves in mosaic units: use --stop residual)"
                                  if self.stop == "paper" else ""))
        return self.finish(converged, stop_reason, cycle, error, measured_last)

    def finish(self, converged, stop_reason, n_cycles, error, measured_last) -> SimulationResult:
        final = self.current
        if self.metrics and not measured_last and self.rows:
            # the last row must carry metrics: measure the final mosaic in place of the bare row
            last = self.rows.pop()
            self.hists.pop()
            self.measure(last["cycle"], last["max_displacement"], last["max_change"], last["residual"])
        if self.kept[-1][0] != n_cycles:  # metrics off: keep the final positions beside cycle 0's
            self.kept.append((n_cycles, final.nodes))
        if self.snapshots[-1][0] != n_cycles:
            self.snapshots.append((n_cycles, final))
        traj = {k: np.array([r[k] for r in self.rows], dtype=float) for k in TRAJECTORY_COLUMNS}
        for k in RUN:
            if RUN[k].integer:
                traj[k] = traj[k].astype(np.int64)
        B = len(self.bin_edges) - 1 if len(self.bin_edges) else 0
        counts = np.zeros((len(self.rows), max(B, 0)), dtype=np.int64)
        for i, h in enumerate(self.hists):
            if h is not None and B:
                counts[i] = h
        fits = {}
        if self.metrics:
            for k in FITTED_QUANTITIES:
                try:
                    fits[k] = fit_energy_power_law(traj["lambda"], traj[k], cycles=traj["cycle"])
                except ParameterError:
                    pass  # fewer than two distinct λ (e.g. a run that did not move)
        return SimulationResult(
            initial=self.initial, final=final, trajectory=traj, angle_counts=counts,
            angle_bin_edges=np.asarray(self.bin_edges), snapshots=self.snapshots, converged=converged,
            stop_reason=stop_reason, n_cycles=n_cycles, parameters=self.record, fits=fits,
            node_cycles=np.array([c for c, _ in self.kept], dtype=np.int64),
            node_positions=[x for _, x in self.kept], error=error,
            kappa_bound=self.model.kappa_bound,
            monotone_bound=self.model.monotone_bound, events=list(self.events), warnings=list(self.warnings),
        )


def draw_seed(rng) -> int:
    """An integer seed: `rng` itself if it is one, else drawn from it (or from fresh entropy)."""
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        if rng < 0:
            raise ParameterError(f"rng seed must be a non-negative integer, got {rng}")
        return int(rng)
    gen = np.random.default_rng(rng)
    return int(gen.integers(0, 2**63 - 1))


def rerun(parameters: dict, initial: Mosaic | None = None, **overrides) -> SimulationResult:
    """Repeat a run from its recorded :attr:`SimulationResult.parameters`.

    Parameters
    ----------
    parameters : dict
        As recorded (``run.json["parameters"]``).
    initial : Mosaic, optional
        The starting mosaic, needed when the run did not start from a Gilbert
        tessellation (then ``parameters["source"]`` names it).
    **overrides
        Options of :func:`run_simulation` to change (e.g. ``hausdorff=False``).

    Raises
    ------
    ParameterError
        If the run started from a mosaic and `initial` is not given.
    """
    keys = ("a", "b", "N", "kappa", "stop", "tol", "frame", "max_cycles", "fixed_topology", "tau", "delta", "gamma", "eta",
            "metrics_every", "hausdorff", "hausdorff_every")
    opts = {k: parameters[k] for k in keys if k in parameters}
    if parameters.get("source") == "gilbert" and initial is None:
        opts.update(n_seeds=parameters["n_seeds"], size=parameters["size"], rng=parameters["rng_seed"],
                    directions=parameters.get("directions", "uniform"))
    elif initial is None:
        raise ParameterError(
            f"the run started from {parameters.get('source')!r}, not a Gilbert tessellation: pass initial= "
            "(e.g. the run's initial.geojson read with crackvision.io.read_mosaic)"
        )
    opts.update(overrides)
    return run_simulation(initial, source=parameters.get("source") if initial is not None else None, **opts)
