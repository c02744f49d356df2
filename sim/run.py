"""A simulation run: wetting–drying cycles from an initial mosaic until the stopping rule.

:func:`run_simulation` starts from a Gilbert tessellation (the default) or from
any :class:`~crackvision.mosaic.Mosaic` (a photo's measured mosaic, a Voronoi, a
lattice, a file written by crackvision), applies cycles of the spring model
(:mod:`sim.springs`) and records the metrics of :mod:`crackvision.metrics` after
every cycle. It stops when the largest change of a node's displacement between
two cycles, ``max |Δx_t − Δx_{t−1}|``, is at most `tol` (with ``Δx_0 = 0``), or
after `max_cycles`; the result says which.

A run is reproducible from :attr:`SimulationResult.parameters`: every parameter,
the integer RNG seed that grew the Gilbert tessellation and the package version
are recorded (:func:`rerun` repeats a run from them).

The topology never changes during a run, so the mosaic after any recorded
cycle t is ``result.initial.with_nodes(x_t)``: :attr:`SimulationResult.node_positions`
keeps x_t for every cycle whose metrics were recorded (:meth:`SimulationResult.mosaic_at`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from crackvision.errors import NoInteriorCellsError, ParameterError
from crackvision.metrics import compute_metrics, fit_energy_power_law
from crackvision.mosaic import Mosaic

from .gilbert import _check_size_and_seeds, gilbert_tessellation
from .springs import InstabilityError, SpringModel, SpringParameters

__all__ = ["run_simulation", "rerun", "SimulationResult", "load_initial_mosaic", "estimate_work", "WorkEstimate",
           "TRAJECTORY_COLUMNS", "FITTED_QUANTITIES", "WORK_RATES"]

#: Scalar columns of the trajectory, in order (the angle histogram is kept apart).
TRAJECTORY_COLUMNS = (
    "cycle", "max_displacement", "max_change", "n", "v", "D", "lambda", "p", "d_H", "d_H_rel", "d_M", "d_M_rel",
    "T_fraction", "Y_fraction", "X_fraction", "crack_length", "E", "epsilon", "epsilon_hat",
    "interior_cells", "interior_nodes",
)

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
    node_positions : (T, V, 2) float64 ndarray
        The node positions after each of `node_cycles`, in the node order of
        `initial` (written to ``nodes.npz`` by :func:`sim.output.write_run`).
    error : str or None
        The instability message when ``stop_reason == "inverted"``.
    kappa_bound : float
        The stable bound on κ for this mosaic (:func:`sim.springs.stable_kappa_bound`).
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
    node_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    error: str | None = None
    kappa_bound: float = math.nan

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
        return self.initial.with_nodes(self.node_positions[hit[0]])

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

    M, L = _check_size_and_seeds(n_seeds, size)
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


def load_initial_mosaic(path) -> Mosaic:
    """Read a mosaic written by crackvision (GeoJSON, JSON or NPZ) to start a run from.

    Parameters
    ----------
    path : str or Path

    Raises
    ------
    InputFileError
        If the file is missing, unreadable or of an unknown kind.
    """
    from crackvision.io import read_mosaic

    return read_mosaic(Path(path))


def run_simulation(initial: Mosaic | None = None, *, a: float = 0.05, b: float = 1.2, N: int = 25,
                   kappa: float = 1.0, n_seeds: int = 120, size: float = 100.0, rng=None, tol: float = 1e-3,
                   max_cycles: int = 1000, metrics: bool = True, hausdorff: bool = True, metrics_every: int = 1,
                   hausdorff_every: int = 1,
                   tau: float = 10.0, delta: float | None = None, gamma: float = 0.0, eta: float = 1.0,
                   snapshot_every: int = 0, raise_on_inversion: bool = True,
                   callback: Callable[[int, float, float], None] | None = None,
                   source: str | None = None) -> SimulationResult:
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
    tol : float
        Stop when ``max |Δx_t − Δx_{t−1}| <= tol`` (mosaic units; default 1e-3 as
        in the paper, for L = 100: scale it with L).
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
    raise_on_inversion : bool
        If a cell turns inside out: raise :class:`~sim.springs.InstabilityError`
        (default; the partial result is its ``result`` attribute), or return the
        result so far with ``stop_reason == "inverted"``.
    callback : callable, optional
        Called as ``callback(cycle, max_displacement, max_change)`` after every cycle.
    source : str, optional
        A description of `initial` recorded in the parameters (e.g. a file name).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        If a parameter is out of range.
    InstabilityError
        If κ is beyond the stable bound, or a cell turned inside out.

    Examples
    --------
    >>> r = run_simulation(n_seeds=30, size=10.0, rng=2, tol=1e-4, hausdorff=False)
    >>> r.converged, bool(r.trajectory["lambda"][-1] > r.trajectory["lambda"][0])
    (True, True)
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
    tol = _check_tol(tol)
    max_cycles = _count("max_cycles", max_cycles, 0)
    snapshot_every = _count("snapshot_every", snapshot_every, 0)
    metrics_every = _count("metrics_every", metrics_every, 1)
    hausdorff_every = _count("hausdorff_every", hausdorff_every, 1)
    record = {
        **params.as_dict(),
        "tol": tol,
        "max_cycles": max_cycles,
        "tau": float(tau),
        "metrics_every": metrics_every,
        "hausdorff": bool(hausdorff),
        "hausdorff_every": hausdorff_every,
        "delta": None if delta is None else float(delta),
        "gamma": float(gamma),
        "eta": float(eta),
        "version": _version(),
    }
    if initial is None:
        M, L = _size_and_seeds(n_seeds, size)
        seed = _draw_seed(rng)
        initial = gilbert_tessellation(M, size=L, rng=seed)
        record.update(source="gilbert", n_seeds=M, size=L, rng_seed=seed)
    else:
        if not isinstance(initial, Mosaic):
            raise ParameterError(f"initial must be a crackvision Mosaic, got {type(initial).__name__}")
        record.update(source=source or "mosaic", n_seeds=None, size=None, rng_seed=None,
                      cells=int(initial.n_cells))
    # the topology is fixed, and so are the interior flags: keep them explicit so that each new
    # mosaic does not recompute them from the domain
    initial = initial.with_interior(initial.interior)
    model = SpringModel(initial, params)

    rows: list[dict] = []
    hists: list[np.ndarray] = []
    bin_edges = np.zeros(0)
    kept: list[tuple[int, np.ndarray]] = []  # (cycle, node positions) of every measured cycle

    def measure(m: Mosaic, cycle: int, disp: float, change: float, last: bool = True):
        nonlocal bin_edges
        row = dict.fromkeys(TRAJECTORY_COLUMNS, math.nan)
        row.update(cycle=cycle, max_displacement=disp, max_change=change)
        kept.append((cycle, m.nodes))  # read-only, never changed: no copy needed
        if metrics:
            with_dh = hausdorff and (last or cycle % hausdorff_every == 0)
            try:
                r = compute_metrics(m, tau=tau, delta=delta, n_boot=0, gamma=gamma, eta=eta, hausdorff=with_dh)
            except NoInteriorCellsError:
                r = None
            if r is not None:
                row.update(n=r.n, v=r.v, D=r.D, p=r.p, d_H=r.d_H, d_H_rel=r.d_H_rel, d_M=r.d_M, d_M_rel=r.d_M_rel,
                           crack_length=r.crack_length, E=r.E, epsilon=r.epsilon, epsilon_hat=r.epsilon_hat,
                           interior_cells=r.cells, interior_nodes=r.nodes)
                row["lambda"] = r.lambda_
                for t in ("T", "Y", "X"):
                    row[f"{t}_fraction"] = r.junctions[t] / r.nodes if r.nodes else math.nan
                hists.append(np.asarray(r.angle_counts))
                bin_edges = np.asarray(r.angle_bin_edges)
            else:
                hists.append(None)
        rows.append(row)

    measure(initial, 0, 0.0, 0.0)
    snapshots = [(0, initial)]
    current = initial
    prev_dx = np.zeros_like(initial.nodes)
    initial_areas = initial.cell_signed_areas
    converged = False
    stop_reason = "max_cycles"
    error = None
    cycle = 0
    measured_last = True
    for cycle in range(1, max_cycles + 1):
        x = model.step(current.nodes, current.cell_centroids)
        try:
            if not np.isfinite(x).all():
                raise InstabilityError(model._unstable_message(f": node positions became non-finite at cycle {cycle}"))
            new = current.with_nodes(x)
            model.check(current, new, cycle=cycle, initial_areas=initial_areas)
        except InstabilityError as exc:
            error = str(exc)
            stop_reason = "inverted"
            cycle -= 1
            if raise_on_inversion:
                result = _finish(initial, current, rows, hists, bin_edges, snapshots, False, stop_reason, cycle,
                                 record, model, error, measured_last, measure, metrics, kept)
                exc.result = result
                raise
            break
        dx = x - current.nodes
        disp = float(np.hypot(dx[:, 0], dx[:, 1]).max())
        change = float(np.hypot(*(dx - prev_dx).T).max())
        prev_dx = dx
        current = new
        done = change <= tol
        measured_last = metrics and (cycle % metrics_every == 0 or done or cycle == max_cycles)
        if measured_last:
            measure(current, cycle, disp, change, last=done or cycle == max_cycles)
        else:
            rows.append({**dict.fromkeys(TRAJECTORY_COLUMNS, math.nan), "cycle": cycle, "max_displacement": disp,
                         "max_change": change})
            if metrics:
                hists.append(None)
        if snapshot_every and cycle % snapshot_every == 0:
            # a fresh mosaic holds only the node array, not the current one's cached geometry
            snapshots.append((cycle, initial.with_nodes(current.nodes)))
        if callback is not None:
            callback(cycle, disp, change)
        if done:
            converged = True
            stop_reason = "converged"
            break
    else:
        cycle = max_cycles
    return _finish(initial, current, rows, hists, bin_edges, snapshots, converged, stop_reason, cycle, record,
                   model, error, measured_last, measure, metrics, kept)


def _draw_seed(rng) -> int:
    """An integer seed: `rng` itself if it is one, else drawn from it (or from fresh entropy)."""
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        if rng < 0:
            raise ParameterError(f"rng seed must be a non-negative integer, got {rng}")
        return int(rng)
    gen = np.random.default_rng(rng)
    return int(gen.integers(0, 2**63 - 1))


def _finish(initial, final, rows, hists, bin_edges, snapshots, converged, stop_reason, n_cycles, record, model,
            error, measured_last, measure, metrics, kept) -> SimulationResult:
    if metrics and not measured_last and rows:
        # the last row must carry metrics: measure the final mosaic in place of the bare row
        last = rows.pop()
        hists.pop()
        measure(final, last["cycle"], last["max_displacement"], last["max_change"])
    if kept[-1][0] != n_cycles:  # metrics off: keep the final positions beside cycle 0's
        kept.append((n_cycles, final.nodes))
    if not snapshots or snapshots[-1][0] != n_cycles:
        snapshots.append((n_cycles, final))
    traj = {k: np.array([r[k] for r in rows], dtype=float) for k in TRAJECTORY_COLUMNS}
    traj["cycle"] = traj["cycle"].astype(np.int64)
    B = len(bin_edges) - 1 if len(bin_edges) else 0
    counts = np.zeros((len(rows), max(B, 0)), dtype=np.int64)
    for i, h in enumerate(hists):
        if h is not None and B:
            counts[i] = h
    fits = {}
    if metrics:
        for k in FITTED_QUANTITIES:
            try:
                fits[k] = fit_energy_power_law(traj["lambda"], traj[k], cycles=traj["cycle"])
            except ParameterError:
                pass  # fewer than two distinct λ (e.g. a run that did not move)
    return SimulationResult(
        initial=initial, final=final, trajectory=traj, angle_counts=counts, angle_bin_edges=np.asarray(bin_edges),
        snapshots=snapshots, converged=converged, stop_reason=stop_reason, n_cycles=n_cycles, parameters=record,
        fits=fits, node_cycles=np.array([c for c, _ in kept], dtype=np.int64),
        node_positions=np.stack([x for _, x in kept]), error=error, kappa_bound=model.kappa_bound,
    )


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
    keys = ("a", "b", "N", "kappa", "tol", "max_cycles", "tau", "delta", "gamma", "eta", "metrics_every",
            "hausdorff", "hausdorff_every")
    opts = {k: parameters[k] for k in keys if k in parameters}
    if parameters.get("source") == "gilbert" and initial is None:
        opts.update(n_seeds=parameters["n_seeds"], size=parameters["size"], rng=parameters["rng_seed"])
    elif initial is None:
        raise ParameterError(
            f"the run started from {parameters.get('source')!r}, not a Gilbert tessellation: pass initial= "
            "(e.g. the run's initial.geojson read with crackvision.io.read_mosaic)"
        )
    opts.update(overrides)
    return run_simulation(initial, source=parameters.get("source") if initial is not None else None, **opts)
