"""Compare mosaics with each other and with simulated trajectories.

How mature is the crack mosaic in a field photo, and does the wetting–drying
model explain it? :func:`compare` takes photos, saved mosaics, simulation run
directories and ensemble directories (``simulate --ensemble``: each group is one
trajectory, the mean of its runs) and compares every pair:

- **observation vs run** (a photo or mosaic against a ``crackvision simulate``
  run): the cycle whose (n, v, D, λ) is nearest to the observation, each metric
  scaled by its standard error, gives an estimated maturity; the range of cycles
  within Δχ² = 3.84 of the best (a 95 % interval for one parameter), the
  per-metric differences, and whether the observation is consistent with the
  trajectory at all (χ² of the best cycle against 3 degrees of freedom);
- **observation vs observation**, **run vs run** (the final mosaics of the runs):
  per-metric differences with confidence intervals, and two-sample
  Kolmogorov–Smirnov tests of the per-cell distributions (λ_N, v_N, D_N) and of
  the junction angles.

Both sides of a comparison are measured at one resolution relative to the cell
size: the coarser one's r_min / sqrt(mean interior-cell area) is applied to the
other (a photo cannot separate junctions closer than about a crack width; a
simulation can). A run is re-measured at every recorded cycle from its
``nodes.npz``; every result says what was done under ``resolution``.

Dimensionless metrics are compared across any units. Metrics with a unit (d_H,
the mean cell area) are compared only between sources in the same units; two
sources in different physical units (``px`` and ``mm``) are an error unless a
scale converts the photos.

See ``docs/compare.md`` for the statistics and their limits.
"""

from __future__ import annotations

import inspect
import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .ensemble_file import read_ensemble
from .errors import InputFileError, MosaicError, ParameterError, reading
from .measure import MOSAIC_SUFFIXES, PHOTO_SUFFIXES, check_options
from .mosaic import Mosaic
from .schema import OBSERVATION_KEYS, metric_record
from .trajectory import read_trajectory

__all__ = ["compare", "Comparison", "Observation", "Trajectory", "Band", "load_source", "place_on_trajectory",
           "compare_observations", "load_ensemble_group", "PLACEMENT_METRICS"]

#: Metrics of the (n, v, D, λ) domain used to place an observation on a trajectory.
PLACEMENT_METRICS = ("n", "v", "D", "lambda")
#: Dimensionless metrics compared between any two sources.
DIMENSIONLESS = ("n", "v", "D", "lambda", "p", "d_H_rel", "d_M_rel", "epsilon_hat")
#: Per-cell or per-node distributions tested between two mosaics.
DISTRIBUTIONS = ("lambda_N", "v_N", "D_N", "junction_angles")
DELTA_CHI2_95 = 3.841458820694124  # chi-square quantile 0.95, one degree of freedom
DIMENSIONLESS_UNITS = ("1", "")


# ---------------------------------------------------------------------------
# what is compared


@dataclass
class Observation:
    """One measured mosaic: a photo, a mosaic file, or a run's final mosaic.

    Attributes
    ----------
    name, kind : str
        ``kind`` is ``"photo"``, ``"mosaic"`` or ``"run-final"``.
    units : str
    values : dict
        The metrics (``n``, ``v``, ``D``, ``lambda``, ``p``, ``d_H``, ``d_H_rel``, ...).
    se : dict
        Standard errors of n, v, D, λ (bootstrap).
    ci : dict
        Their confidence intervals.
    samples : dict of arrays
        Per-cell λ_N, v_N, D_N of interior cells and the junction angles (degrees).
    mosaic : Mosaic
        The mosaic measured (at its resolution ``values["r_min"]``).
    params : dict
        The parameters of its metrics (``compute_metrics``).
    """

    name: str
    kind: str
    units: str
    values: dict
    se: dict
    ci: dict
    samples: dict
    mosaic: Mosaic = field(repr=False, default=None)
    params: dict = field(repr=False, default_factory=dict)


@dataclass
class Trajectory:
    """A simulation run read from its directory.

    Attributes
    ----------
    name : str
    cycles : (T,) int
    table : dict of (T,) arrays
        The per-cycle metrics of ``trajectory.csv``.
    angle_counts : (T, B) int
    angle_bin_edges : (B + 1,) float, degrees
    run : dict
        ``run.json``.
    snapshots : dict {cycle: Path}
        The mosaics saved with the run (initial, snapshots, final).
    final : Observation
        The final mosaic, measured (its standard errors stand for the run's).
    """

    name: str
    cycles: np.ndarray
    table: dict
    angle_counts: np.ndarray
    angle_bin_edges: np.ndarray
    run: dict
    snapshots: dict
    final: Observation = field(repr=False, default=None)
    members: list = field(repr=False, default_factory=list)

    @property
    def units(self) -> str:
        return self.final.units if self.final is not None else "1"

    def nearest_snapshot(self, cycle: int) -> tuple[int, Path]:
        """The saved mosaic nearest to `cycle` (cycle, path)."""
        c = min(self.snapshots, key=lambda k: (abs(k - cycle), k))
        return c, self.snapshots[c]


def _observation(name: str, kind: str, mosaic: Mosaic, metrics) -> Observation:
    from . import metrics as M

    d = metrics.to_dict()
    inner = mosaic.interior
    samples = {
        "lambda_N": np.asarray(M.cell_roundness(mosaic)[inner]),
        "v_N": np.asarray(M.cell_corner_degree(mosaic, tau=d["params"]["tau_deg"])[inner], dtype=float),
        "D_N": np.asarray(M.cell_regularity(mosaic, tau=d["params"]["tau_deg"])[inner]),
        "junction_angles": np.asarray(M.junction_angles(mosaic)),
    }
    values = metric_record(metrics, OBSERVATION_KEYS)
    values["mean_cell_area"] = float(mosaic.cell_areas[inner].mean())
    values["r_min"], values["r_min_rel"] = d["params"]["r_min"], d["params"]["r_min_rel"]
    return Observation(name=name, kind=kind, units=mosaic.units, values=values, se=dict(d.get("se", {})),
                       ci={k: tuple(v) for k, v in d.get("ci", {}).items()}, samples=samples, mosaic=mosaic,
                       params=d["params"])


def _remeasure(obs: Observation, r_min_rel: float) -> Observation:
    """`obs` measured again at relative resolution `r_min_rel`, if that is coarser than its own."""
    from .metrics import compute_metrics

    if not r_min_rel > obs.values["r_min_rel"]:
        return obs
    p = obs.params
    scale = math.sqrt(obs.values["mean_cell_area"])
    m = compute_metrics(obs.mosaic, tau=p["tau_deg"], r_min=r_min_rel * scale, eps_p=p["eps_p"],
                        n_boot=max(int(p["n_boot"]), 2), rng=p["rng"] if isinstance(p["rng"], int) else 0,
                        node_sigma=obs.values.get("node_sigma", 0.0))
    return _observation(obs.name, obs.kind, m.resolution.mosaic, m)


def _trajectory_at(traj: "Trajectory", r_min_rel: float) -> tuple["Trajectory", str]:
    """The run's trajectory with (n, v, D, λ) of every recorded cycle measured at relative resolution `r_min_rel`.

    Every cycle's mosaic is the initial one after the run's T2 events up to
    that cycle, with that cycle's node positions (``nodes.npz``). Returns the trajectory and
    a sentence saying what was done.
    """
    from .io import read_mosaic
    from .metrics import compute_metrics

    if traj.members:  # an ensemble group: every member at this resolution, then their mean per cycle
        at = [_trajectory_at(m, r_min_rel) for m in traj.members]
        table = _mean_table([t for t, _ in at], traj.cycles)
        return replace(traj, table={**traj.table, **table}, members=[t for t, _ in at],
                       final=_combine_finals(traj.final.name, [t.final for t, _ in at])), \
            f"{len(at)} runs of the ensemble: {at[0][1]}; their mean and spread at every T"
    if not r_min_rel > 0:
        return traj, "both exact (r_min = 0)"
    history = Path(traj.name) / "nodes.npz"
    if not history.is_file() or traj.cycles[0] not in traj.snapshots:
        return traj, ("NOT matched: the run has no nodes.npz (written by this version of crackvision simulate), "
                      "so the run is compared at r_min = 0; simulate it again to compare at one resolution")
    tau = traj.final.params["tau_deg"]
    table = {k: np.full(len(traj.cycles), np.nan) for k in PLACEMENT_METRICS}
    row_of = {int(c): i for i, c in enumerate(traj.cycles)}
    for c, m in _history_mosaics(history, read_mosaic(traj.snapshots[int(traj.cycles[0])]), set(row_of)):
        scale = math.sqrt(float(m.cell_areas[m.interior].mean()))
        r = compute_metrics(m, tau=tau, r_min=r_min_rel * scale, n_boot=0, hausdorff=False)
        for k, v in zip(PLACEMENT_METRICS, (r.n, r.v, r.D, r.lambda_)):
            table[k][row_of[c]] = v
    new_table = {**traj.table, **table}
    final = _remeasure(traj.final, r_min_rel)
    return replace(traj, table=new_table, final=final), \
        f"the run re-measured at every recorded cycle at r_min / sqrt(mean cell area) = {r_min_rel:.4g}"


def _mean_table(members: list, cycles: np.ndarray) -> dict:
    """The mean of (n, v, D, λ) over ensemble members at every cycle; a converged member holds its last values."""
    row_of = {int(c): i for i, c in enumerate(cycles)}
    table = {}
    for k in PLACEMENT_METRICS:
        stack = np.full((len(members), len(cycles)), np.nan)
        for j, m in enumerate(members):
            idx = [row_of[int(c)] for c in m.cycles]
            stack[j, idx] = m.table[k]
            if m.run.get("converged") and idx[-1] < len(cycles) - 1:
                stack[j, idx[-1] + 1:] = m.table[k][-1]
        ok = np.isfinite(stack)
        table[k] = np.where(ok.any(axis=0), np.nansum(np.where(ok, stack, 0.0), axis=0) / np.maximum(ok.sum(0), 1),
                            np.nan)
    return table


def _combine_finals(name: str, finals: list) -> Observation:
    """The final mosaics of an ensemble's members as one observation: mean values, and as the standard error of
    each of (n, v, D, λ) the larger of the runs' own (mean) and their spread (sd between runs)."""
    first = finals[0]
    values = dict(first.values)
    se = {}
    for k in PLACEMENT_METRICS:
        x = np.array([f.values.get(k) for f in finals], dtype=float)
        if np.isfinite(x).any():
            values[k] = float(np.nanmean(x))
        own = np.array([f.se.get(k, np.nan) for f in finals], dtype=float)
        spread = float(np.nanstd(x, ddof=1)) if np.isfinite(x).sum() > 1 else np.nan
        se[k] = float(np.nanmax([np.nanmean(own) if np.isfinite(own).any() else np.nan, spread]))
    return replace(first, name=name, kind="run-final", values=values, se=se)


def _ensemble_groups(path: Path) -> list[tuple[str, list[Path]]]:
    """The groups of an ensemble directory and their complete member run directories."""
    spec = read_ensemble(path)
    groups: dict[str, list[Path]] = {}
    for m in spec.get("members", []):
        d = path / "members" / str(m.get("name"))
        if (d / "run.json").is_file() and (d / "trajectory.csv").is_file():
            groups.setdefault(str(m.get("group")), []).append(d)
    if not groups:
        raise InputFileError(f"{path}: an ensemble without a complete member; run the same simulate command again "
                             "to finish it")
    return list(groups.items())


def load_ensemble_group(path, group: str, members, *, measure_kwargs: dict | None = None) -> Trajectory:
    """One group of an ensemble as a :class:`Trajectory`: the mean of its members at every cycle.

    Its final observation has the members' mean (n, v, D, λ) and, as standard
    errors, the larger of the runs' own and their spread between runs.
    """
    runs = [load_source(d, measure_kwargs=measure_kwargs) for d in members]
    last = max(int(r.cycles[-1]) for r in runs)
    cycles = np.arange(int(min(r.cycles[0] for r in runs)), last + 1)
    name = f"{path} [{group}]" if group != "all" else str(path)
    spec = read_ensemble(path)
    return Trajectory(name=name, cycles=cycles, table=_mean_table(runs, cycles), angle_counts=np.zeros((0, 0)),
                      angle_bin_edges=np.zeros(0), run={"ensemble": spec.get("ensemble"), "group": group,
                                                        "runs": len(runs)},
                      snapshots={}, final=_combine_finals(f"{name} (final, {len(runs)} runs)",
                                                          [r.final for r in runs]), members=runs)


def load_source(arg, *, measure_kwargs: dict | None = None):
    """An :class:`Observation` or a :class:`Trajectory` from a photo, mosaic file, run directory or Mosaic.

    Raises
    ------
    InputFileError
        If `arg` is none of the accepted kinds, is missing or is corrupt.
    """
    from .measure import measure

    kw = dict(measure_kwargs or {})
    if isinstance(arg, Mosaic):
        r = measure(arg, **kw)
        return _observation("<mosaic>", "mosaic", r.mosaic, r.metrics)
    path = Path(os.fspath(arg))
    if path.is_dir():
        if not (path / "run.json").is_file() and not (path / "trajectory.csv").is_file():
            raise InputFileError(f"{path}: a directory, but not a simulation run (no run.json or trajectory.csv)")
        t = read_trajectory(path)
        cycles, table, counts, edges = t.cycles, t.table, t.angle_counts, t.angle_bin_edges
        try:
            run = json.loads((path / "run.json").read_text(encoding="utf-8")) if (path / "run.json").is_file() else {}
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise InputFileError(f"{path / 'run.json'}: not valid JSON; the run directory is corrupt") from None
        snaps = {}
        if (path / "initial.geojson").is_file():
            snaps[int(cycles[0])] = path / "initial.geojson"
        for p in sorted((path / "snapshots").glob("cycle_*.geojson")) if (path / "snapshots").is_dir() else []:
            try:
                snaps[int(p.stem.split("_")[1])] = p
            except (IndexError, ValueError):
                continue
        if not (path / "final.geojson").is_file():
            raise InputFileError(f"{path}: run directory has no final.geojson; run 'crackvision simulate' again")
        snaps[int(cycles[-1])] = path / "final.geojson"
        kw_final = {k: v for k, v in kw.items() if k in ("tau", "delta", "n_boot", "rng")}
        r = measure(path / "final.geojson", **kw_final)
        final = _observation(f"{path} (final)", "run-final", r.mosaic, r.metrics)
        return Trajectory(name=str(path), cycles=cycles, table=table, angle_counts=counts, angle_bin_edges=edges,
                          run=run, snapshots=snaps, final=final)
    suffix = path.suffix.lower()
    if suffix in PHOTO_SUFFIXES or suffix in MOSAIC_SUFFIXES:
        if not path.exists():
            raise InputFileError(f"{path}: no such file")
        r = measure(path, **(kw if suffix in PHOTO_SUFFIXES else
                             {k: v for k, v in kw.items()
                              if k in ("tau", "r_min", "eps_p", "delta", "n_boot", "rng", "scale")}))
        return _observation(str(path), r.kind, r.mosaic, r.metrics)
    if not path.exists():
        raise InputFileError(f"{path}: no such file or directory")
    raise InputFileError(
        f"{path}: not a photo ({', '.join(PHOTO_SUFFIXES)}), a mosaic ({', '.join(MOSAIC_SUFFIXES)}) "
        "or a simulation run directory"
    )


# ---------------------------------------------------------------------------
# comparisons


def _finite(x) -> bool:
    return x is not None and np.isfinite(x)


def _num(x):
    return float(x) if _finite(x) else None


#: The metrics that a photo's node localisation error shifts one way only (down), with the key of their
#: error-free end: D (a bound) and λ (its second-order expectation); docs/metrics.md, "D_upper and lambda_upper".
LOCALISED = {"D": "D_upper", "lambda": "lambda_upper"}


def _localisation(obs: Observation, key: str) -> float | None:
    """How far the nodes' localisation error may have lowered metric `key` of an observation (its range's width,
    0 for a metric it does not shift); None if not told."""
    if key not in LOCALISED:
        return 0.0
    x, up = obs.values.get(key), obs.values.get(LOCALISED[key])
    if not (_finite(x) and _finite(up)):
        return None
    return max(float(up - x), 0.0)


@dataclass
class Band:
    """A trajectory over maturity time T: the mean of (n, v, D, λ) and the spread between seeds at every T.

    Attributes
    ----------
    name : str
        The run or ensemble (group) it comes from.
    T : (G,) float
        The time grid: the dimensionless maturity time T of the runs (the
        ``T`` column of ``trajectory.csv``), or the cycle number for runs
        written without it (``time == "cycle"``).
    mean : dict of (G,) float
        (n, v, D, λ) of the run, or the mean of the members at every T.
    sd : dict of (G,) float or None
        The standard deviation between members (ddof = 1) at every T; None for a
        single run (the spread between seeds is unknown).
    count : (G,) int
        Members with a value at every T.
    cycles : (G,) int or None
        The cycle of every grid point (a single run only).
    time : str
        ``"T"`` or ``"cycle"``.
    members : list of Trajectory
        The runs the band is made of (one for a single run).
    notes : list of str
        What the band could not do (no T column, ...).
    """

    name: str
    T: np.ndarray
    mean: dict
    sd: dict | None
    count: np.ndarray
    cycles: np.ndarray | None
    time: str
    members: list = field(repr=False, default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def ensemble(self) -> bool:
        return self.sd is not None


def _time_axis(traj: Trajectory) -> np.ndarray | None:
    """The maturity time T of every row of a run, or None if the run has no (finite) T column."""
    t = traj.table.get("T")
    if t is None:
        return None
    t = np.asarray(t, dtype=float)
    return t if np.isfinite(t).all() else None


def _member_rows(traj: Trajectory) -> np.ndarray:
    M = np.column_stack([np.asarray(traj.table[k], dtype=float) for k in PLACEMENT_METRICS])
    return np.flatnonzero(np.isfinite(M).all(axis=1))


def _band(traj: Trajectory) -> Band:
    """The band of a run (its own trajectory) or of an ensemble group (its members interpolated onto one T grid)."""
    runs = traj.members or [traj]
    times = [_time_axis(r) for r in runs]
    notes = []
    time = "T"
    if any(t is None for t in times):
        time = "cycle"
        times = [r.cycles.astype(float) for r in runs]
        notes.append("the run(s) have no maturity time T (trajectory.csv without a T column: simulated by an older "
                     "crackvision): placed by cycle number instead, which is not comparable between parameters")
    if not traj.members:
        rows = _member_rows(traj)
        if not len(rows):
            raise InputFileError(f"{traj.name}: no cycle of the trajectory has all of {', '.join(PLACEMENT_METRICS)}")
        return Band(name=traj.name, T=times[0][rows], mean={k: np.asarray(traj.table[k], float)[rows]
                                                             for k in PLACEMENT_METRICS},
                    sd=None, count=np.ones(len(rows), np.int64), cycles=traj.cycles[rows].astype(np.int64),
                    time=time, members=[traj], notes=notes)
    grid = np.unique(np.concatenate([t[_member_rows(r)] for r, t in zip(runs, times)]))
    stack = {k: np.full((len(runs), len(grid)), np.nan) for k in PLACEMENT_METRICS}
    for j, (r, t) in enumerate(zip(runs, times)):
        rows = _member_rows(r)
        if not len(rows):
            continue
        tr = t[rows]
        inside = (grid >= tr[0]) & (grid <= tr[-1])
        held = grid > tr[-1] if r.run.get("converged") else np.zeros(len(grid), bool)  # a converged run stays put
        for k in PLACEMENT_METRICS:
            y = np.asarray(r.table[k], float)[rows]
            stack[k][j, inside] = np.interp(grid[inside], tr, y)
            stack[k][j, held] = y[-1]
    count = np.isfinite(stack["lambda"]).sum(axis=0)
    keep = count >= min(2, len(runs))
    if not keep.any():
        raise InputFileError(f"{traj.name}: no maturity time at which two members of the ensemble have metrics")
    with np.errstate(invalid="ignore"):
        mean = {k: np.nanmean(stack[k][:, keep], axis=0) for k in PLACEMENT_METRICS}
        sd = {k: (np.nanstd(stack[k][:, keep], axis=0, ddof=1) if len(runs) > 1 else np.zeros(int(keep.sum())))
              for k in PLACEMENT_METRICS}
    if len(runs) == 1:
        notes.append("an ensemble of one run: the spread between seeds is unknown")
    return Band(name=traj.name, T=grid[keep], mean=mean, sd=sd if len(runs) > 1 else None, count=count[keep],
                cycles=None, time=time, members=runs, notes=notes)


def _run_se(traj: Trajectory, keys: list) -> np.ndarray:
    """The run's own bootstrap standard error of each metric (of its final mosaic; the mean over members)."""
    finals = [m.final for m in traj.members] if traj.members else [traj.final]
    out = []
    for k in keys:
        se = np.array([f.se.get(k, np.nan) if f is not None else np.nan for f in finals], dtype=float)
        out.append(float(np.nanmean(se)) if np.isfinite(se).any() else np.nan)
    return np.array(out)


def _range_rows(chi2: np.ndarray) -> tuple[int, int]:
    """The first and last grid points with χ² ≤ χ²_min + 3.84."""
    inside = np.flatnonzero(chi2 <= chi2.min() + DELTA_CHI2_95)
    return int(inside.min()), int(inside.max())


def _t_range(chi2: np.ndarray, T: np.ndarray) -> list:
    lo, hi = _range_rows(chi2)
    return [float(T[lo]), float(T[hi])]


def _away_from_end(Z: np.ndarray, end: int) -> int:
    """The grid point nearest to the end point `end` (0 or -1) that is at least one standard error away from it."""
    d = np.sqrt(((Z - Z[end]) ** 2).sum(axis=1))
    far = np.flatnonzero(d >= 1.0)
    if not len(far):
        return 0 if end == -1 else len(Z) - 1
    return int(far[-1] if end == -1 else far[0])


def _position(x: np.ndarray, M: np.ndarray, sig2: np.ndarray, chi2: np.ndarray, off: bool) -> tuple[str, int]:
    """Where `x` lies against the band `M` (G, K): ``before``, ``beyond``, ``off`` or ``within``, and the grid
    point it is nearest to.

    The observation is at the band's end (start) when its nearest point in a fixed scaling (each metric divided
    by its σ averaged over the band) is less than one σ from the end (start), or when the range
    χ² ≤ χ²_min + 3.84 reaches it. A fixed scaling, because χ²(T) also moves with the spread between seeds: a
    point far beyond the end of a band that has nearly stopped moving can have its χ² minimum well before the
    end, where the spread is larger. It is ``beyond`` (``before``) when it lies further along (back) the
    direction of travel there: from the grid point nearest to the end that is at least one σ away from it.
    """
    last = len(M) - 1
    lo, hi = _range_rows(chi2)
    s = np.sqrt(sig2.mean(axis=0))
    Z, z = M / s, x / s
    near = int(np.argmin(((Z - z) ** 2).sum(axis=1)))
    j_end, j_start = _away_from_end(Z, -1), _away_from_end(Z, 0)
    if last > 0 and (near > j_end or hi == last):
        if float(np.dot(z - Z[-1], Z[-1] - Z[j_end])) > 0:
            return "beyond", last
    if last > 0 and (near < j_start or lo == 0):
        if float(np.dot(z - Z[0], Z[j_start] - Z[0])) < 0:
            return "before", 0
    return ("off" if off else "within"), int(np.argmin(chi2))


def place_on_trajectory(obs: Observation, traj: Trajectory, *, systematics: dict | None = None) -> dict:
    """Place an observation on a run's or an ensemble's band in the (n, v, D, λ) domain, over maturity time T.

    χ²(T) = Σ_k (x_k − m_k(T))² / (se_obs,k² + sd_seed,k(T)² + sys_k²) over
    k ∈ {n, v, D, λ}: se_obs the observation's bootstrap standard error,
    m_k(T) and sd_seed,k(T) the mean and the spread between the members of an
    ensemble at the same T (the members interpolated onto one T grid), sys_k the
    half-range of the observation's metrics over presets and τ (`systematics`,
    else 0). A photo's D and λ, which its nodes' localisation error lowers, are
    matched by their ranges D..D_upper and λ..lambda_upper: their terms are the
    band's distance from the range (``uncertainty.per_metric[k].localisation`` is
    the range's width, and ``differences[k].difference`` that distance). For a
    single run the spread between seeds is unknown: the run's own bootstrap standard error (of its final mosaic) stands in for it, and the
    result says so. The nearest T minimises χ²; the range is where
    χ²(T) ≤ χ²_min + 3.84. The position is ``before`` (the observation is at
    the band's first T and further back along the direction of travel there),
    ``beyond`` (at its last T and further along; "at" the end: its nearest
    point, each metric scaled by its σ averaged over the band, is within one σ
    of the end, or the range reaches it), ``off`` (χ²_min above the
    95 % quantile of χ² with 3 degrees of freedom) or ``within``; only
    ``within`` places a maturity (``nearest_T`` and ``T_range`` are None
    otherwise). Correlations between the metrics are ignored (docs/compare.md).

    Parameters
    ----------
    obs : Observation
    traj : Trajectory
        A run, or an ensemble group (:func:`load_ensemble_group`).
    systematics : dict, optional
        ``{"sys": {metric: half-range}, ...}`` from the observation measured
        with other presets and τ (:func:`compare` with ``systematics=True``).

    Returns
    -------
    dict
        JSON-ready: ``position``, ``nearest_T``, ``T_range``, ``band_T``,
        ``closest_T``, ``nearest_cycle`` and ``cycle_range`` (a single run),
        ``chi2``, ``dof``, ``chi2_95``, ``p_value``, ``consistent``,
        ``uncertainty`` (the components per metric), ``T_range_by_uncertainty``,
        ``differences``, ``notes``.
    """
    return _Placement.of(obs, traj, systematics).result()


@dataclass
class _Placement:
    """One observation against one band: the metrics placed, the variances of every grid point, and χ²."""

    obs: Observation
    traj: Trajectory
    band: Band
    keys: list
    se_obs: np.ndarray
    se_run: np.ndarray
    seed2: np.ndarray
    seeds_how: str
    sys: np.ndarray
    systematics: dict | None
    notes: list
    loc: np.ndarray

    @classmethod
    def of(cls, obs: Observation, traj: Trajectory, systematics: dict | None) -> "_Placement":
        """The metrics of `obs` with a standard error, and the spread of the band (its seeds, else the run's own)."""
        band = _band(traj)
        keys = [k for k in PLACEMENT_METRICS if _finite(obs.values.get(k))]
        if not keys:
            raise ParameterError(f"{obs.name}: no metric of (n, v, D, lambda) to place on the trajectory")
        se_obs = np.array([obs.se.get(k, np.nan) for k in keys], dtype=float)
        if not np.isfinite(se_obs).all():
            k = keys[int(np.flatnonzero(~np.isfinite(se_obs))[0])]
            raise ParameterError(f"{obs.name}: no standard error for {k}; measure with n_boot > 0 (e.g. --n-boot "
                                 "1000)")
        se_run = _run_se(traj, keys)
        notes = list(band.notes)
        if band.ensemble:
            seed2 = np.column_stack([band.sd[k] for k in keys]) ** 2
            seeds_how = f"the spread between the {len(band.members)} runs of the ensemble at the same {band.time}"
        else:
            if not np.isfinite(se_run).all():
                k = keys[int(np.flatnonzero(~np.isfinite(se_run))[0])]
                raise ParameterError(f"{traj.name}: no standard error for {k} of the run's final mosaic; measure "
                                     "with n_boot > 0 (e.g. --n-boot 1000)")
            seed2 = np.broadcast_to(se_run ** 2, (len(band.T), len(keys)))
            seeds_how = "unknown (a single run): the run's own bootstrap standard error stands in for it"
            notes.append("seed-to-seed spread unknown (a single run): the run's own bootstrap standard error stands "
                         "in for it, and runs of other seeds differ by more than that; compare against an ensemble "
                         "(crackvision simulate --ensemble K) for an honest range")
        sys = np.zeros(len(keys))
        if systematics is not None:
            sys = np.array([systematics["sys"].get(k, 0.0) for k in keys], dtype=float)
            notes.extend(systematics.get("notes", []))
        seed2 = np.where(np.isfinite(seed2), seed2, 0.0)
        # node errors only lower D and λ: any band value within their ranges fits as well as the values themselves
        widths = [_localisation(obs, k) for k in keys]
        loc = np.array([x or 0.0 for x in widths])
        untold = [k for k, x in zip(keys, widths) if x is None]
        if untold:
            notes.append(f"the node localisation error is not told (the fast preset, or too few nodes placed by "
                         f"three crack lines): node errors lower {' and '.join(untold)} by an amount not included in "
                         "the uncertainty")
        for k, width in zip(keys, loc):
            if width > 0:
                notes.append(f"{k} is matched by the range {obs.values[k]:.4g}..{obs.values[LOCALISED[k]]:.4g} "
                             f"({LOCALISED[k]}): the nodes' localisation error of {obs.values['node_sigma']:.3g} "
                             f"{obs.units} lowers {k}, so a band value within the range counts as no difference")
        return cls(obs=obs, traj=traj, band=band, keys=keys, se_obs=se_obs, se_run=se_run, seed2=seed2,
                   seeds_how=seeds_how, sys=sys, systematics=systematics, notes=notes, loc=loc)

    @property
    def M(self) -> np.ndarray:
        """(G, K): the band's mean of every metric placed."""
        return np.column_stack([self.band.mean[k] for k in self.keys])

    @property
    def x(self) -> np.ndarray:
        return np.array([self.obs.values[k] for k in self.keys], dtype=float)

    def residuals(self) -> np.ndarray:
        """(G, K): the observation less the band; for D and λ, the distance from the band to their ranges."""
        r = self.x - self.M
        return np.where(r < 0, np.minimum(r + self.loc, 0.0), r)

    def chi2_of(self, sig2) -> np.ndarray:
        return ((self.residuals() ** 2) / np.maximum(sig2, 1e-30)).sum(axis=1)

    def gap_notes(self, sig2: np.ndarray, closest: int) -> None:
        """A note for a jump of the band next to the closest point (nothing is recorded in between)."""
        band, G = self.band, len(self.band.T)
        z = self.M / np.sqrt(sig2[closest])
        for a, b in ((closest - 1, closest), (closest, closest + 1)):
            if 0 <= a and b < G:
                jump = float(np.sqrt(((z[b] - z[a]) ** 2).sum()))
                if jump > 2.0:
                    self.notes.append(
                        f"the band jumps by {jump:.1f} sigma between {band.time} {band.T[a]:.4g} and "
                        f"{band.T[b]:.4g}, next to the closest point: nothing is recorded in between, where the "
                        "photo may lie; simulate with a smaller kappa (a smaller gain per cycle, more points "
                        "along the same curve in T) to resolve it")

    def ranges(self, chi2: np.ndarray) -> dict:
        """The T range of each uncertainty added in turn."""
        se_obs, se_run, band = self.se_obs, self.se_run, self.band
        boot2 = np.broadcast_to(se_obs ** 2 + np.where(np.isfinite(se_run), se_run, 0.0) ** 2, self.seed2.shape)
        out = {"bootstrap": _t_range(self.chi2_of(boot2), band.T)}
        if band.ensemble:
            out["bootstrap+seeds"] = _t_range(self.chi2_of(se_obs ** 2 + self.seed2), band.T)
        if self.systematics is not None:
            out["bootstrap+seeds+systematics"] = _t_range(chi2, band.T)
        return out

    def result(self) -> dict:
        """The JSON-ready placement of :func:`place_on_trajectory`."""
        from scipy import stats

        band, keys, x, M = self.band, self.keys, self.x, self.M
        sig2 = self.se_obs ** 2 + self.seed2 + self.sys ** 2
        chi2 = self.chi2_of(sig2)
        best = int(np.argmin(chi2))
        dof = max(len(keys) - 1, 1)
        chi2_95 = float(stats.chi2.ppf(0.95, dof))
        p_value = float(stats.chi2.sf(chi2[best], dof))
        position, closest = _position(x, M, sig2, chi2, chi2[best] > chi2_95)
        placed = position == "within"
        single = not band.ensemble and band.cycles is not None
        self.gap_notes(sig2, closest)
        t_range = _t_range(chi2, band.T)
        by_uncertainty = self.ranges(chi2)
        sigma = np.sqrt(sig2[best])
        resid = self.residuals()[best]
        out = {
            "observation": self.obs.name, "run": self.traj.name, "kind": "ensemble" if self.traj.members else "run",
            "runs": len(band.members), "time": band.time, "metrics": keys, "position": position,
            "nearest_T": float(band.T[best]) if placed else None,
            "T_range": t_range if placed else None,
            "band_T": [float(band.T[0]), float(band.T[-1])],
            "closest_T": float(band.T[closest]),
            "nearest_cycle": int(band.cycles[best]) if placed and single else None,
            "cycle_range": [int(band.cycles[i]) for i in _range_rows(chi2)] if placed and single else None,
            "run_cycles": [int(band.cycles[0]), int(band.cycles[-1])] if single else None,
            "chi2": float(chi2[best]), "dof": dof, "chi2_95": chi2_95, "p_value": p_value,
            "consistent": bool(p_value >= 0.05), "systematics": self.systematics is not None,
            "T_range_by_uncertainty": by_uncertainty if placed else None,
            "uncertainty": {
                "seed_spread": self.seeds_how,
                "per_metric": {k: {"se_obs": float(self.se_obs[i]), "se_run": _num(self.se_run[i]),
                                   "sd_seed": float(np.sqrt(self.seed2[best, i])),
                                   "sys": float(self.sys[i]), "localisation": float(self.loc[i]),
                                   "sigma": float(sigma[i])}
                               for i, k in enumerate(keys)},
            },
            "differences": {
                k: {"observation": float(x[i]), "run": float(M[best, i]), "difference": float(resid[i]),
                    "sigma": float(sigma[i]), "z": float(resid[i] / sigma[i])}
                for i, k in enumerate(keys)
            },
            "notes": self.notes,
        }
        if self.systematics is not None:
            out["systematics_variants"] = self.systematics.get("variants", [])
        return out


def compare_observations(a: Observation, b: Observation, *, level: float = 0.95) -> dict:
    """Differences a − b with confidence intervals, and KS tests of the per-cell distributions.

    The interval of a difference is ±z·sqrt(se_a² + se_b²) (n, v, D, λ); D's and
    λ's are widened by each side's range D..D_upper and λ..lambda_upper (a photo's
    node localisation error only lowers them: docs/metrics.md), down by b's and up
    by a's (``localisation``: the two ranges, None where a photo's is not told).
    Distributions are compared with the two-sample Kolmogorov–Smirnov test
    (exact or asymptotic as scipy chooses; for the integer v_N it is
    conservative). ``consistent`` holds when no test rejects at 5 % after a
    Bonferroni correction for the four tests.
    """
    from scipy import stats

    z = float(stats.norm.ppf(0.5 + level / 2))
    same_units = a.units == b.units
    physical = [u for u in (a.units, b.units) if u not in DIMENSIONLESS_UNITS]
    if not same_units and len(physical) == 2:
        raise ParameterError(
            f"{a.name} is in {a.units} but {b.name} in {b.units}: give --scale so that both are in the same units"
        )
    diffs = {}
    keys = list(DIMENSIONLESS) + (["d_H", "d_M", "mean_cell_area"] if same_units else [])
    for k in keys:
        va, vb = a.values.get(k), b.values.get(k)
        if not (_finite(va) and _finite(vb)):
            continue
        entry = {"a": float(va), "b": float(vb), "difference": float(va - vb)}
        sa, sb = a.se.get(k), b.se.get(k)
        if _finite(sa) and _finite(sb):
            s = math.hypot(sa, sb)
            # node errors only lower D and λ: the error-free difference lies within −(b's range) .. +(a's range)
            la, lb = _localisation(a, k), _localisation(b, k)
            entry["ci"] = [float(va - vb - z * s - (lb or 0.0)), float(va - vb + z * s + (la or 0.0))]
            entry["z"] = float((va - vb) / s) if s > 0 else (0.0 if va == vb else math.inf)
            if k in LOCALISED:
                entry["localisation"] = [la, lb]   # None: not told, not in the interval
        diffs[k] = entry
    tests = {}
    for k in DISTRIBUTIONS:
        xa, xb = a.samples.get(k), b.samples.get(k)
        if xa is None or xb is None or len(xa) < 2 or len(xb) < 2:
            continue
        res = stats.ks_2samp(xa, xb)
        tests[k] = {"test": "Kolmogorov-Smirnov two-sample", "statistic": float(res.statistic),
                    "p_value": float(res.pvalue), "n_a": int(len(xa)), "n_b": int(len(xb))}
    alpha = 0.05 / max(len(tests), 1)
    return {
        "a": a.name,
        "b": b.name,
        "units": [a.units, b.units],
        "differences": diffs,
        "tests": tests,
        "alpha_bonferroni": alpha,
        "consistent": bool(all(t["p_value"] >= alpha for t in tests.values())),
    }


#: The presets and corner tolerances (degrees) over which ``systematics=True`` re-measures an observation.
SYSTEMATIC_PRESETS = ("fast", "balanced", "accurate")
SYSTEMATIC_TAUS = (5.0, 10.0, 15.0)


def _variants(source, kw: dict) -> tuple[list, list]:
    """The measurements of `source` with other presets (photos) and τ: (list of (label, Observation), notes)."""
    from .errors import CrackvisionError

    photo = not isinstance(source, Mosaic) and Path(os.fspath(source)).suffix.lower() in PHOTO_SUFFIXES
    preset, tau = kw.get("preset", "balanced"), float(kw.get("tau", 10.0))
    settings = [(p, tau) for p in SYSTEMATIC_PRESETS] if photo else []
    settings += [(preset if photo else None, t) for t in SYSTEMATIC_TAUS]
    settings = list(dict.fromkeys(settings))
    notes = [] if photo else ["systematics of a mosaic file (not a photo): only tau varies (5, 10, 15 degrees); "
                              "there is no image preset to vary"]
    out = []
    for p, t in settings:
        label = {"tau": t} if p is None else {"preset": p, "tau": t}
        try:
            o = load_source(source, measure_kwargs={**kw, **label, "n_boot": 0})
        except CrackvisionError as exc:
            notes.append(f"systematics: {label} could not be measured ({' '.join(str(exc).split())}); left out")
            continue
        out.append((label, o))
    return out, notes


def _systematics(variants: list, notes: list, r_min_rel: float) -> dict:
    """Half the range of each of (n, v, D, λ) over the variants, each measured at relative resolution `r_min_rel`."""
    rows = []
    for label, o in variants:
        o = _remeasure(o, r_min_rel)
        rows.append({**label, **{k: _num(o.values.get(k)) for k in PLACEMENT_METRICS}})
    sys = {}
    for k in PLACEMENT_METRICS:
        x = np.array([r[k] for r in rows if r[k] is not None], dtype=float)
        sys[k] = float((x.max() - x.min()) / 2) if len(x) > 1 else 0.0
    return {"sys": sys, "variants": rows, "notes": list(notes)}


def _snapshot_near(band: "Band", T: float) -> dict | None:
    """The saved mosaic of a member nearest to maturity time `T`: member, cycle, its T and path."""
    best = None
    for j, r in enumerate(band.members):
        t = _time_axis(r) if band.time == "T" else None
        t = r.cycles.astype(float) if t is None else t
        saved = {int(c): str(path) for c, path in r.snapshots.items()}
        if (Path(r.name) / "nodes.npz").is_file() and r.cycles[0] in r.snapshots:
            # every recorded cycle can be rebuilt from the node history (initial mosaic, T2 events, positions)
            saved.update({int(c): None for c in r.cycles if int(c) not in saved})
        for c, path in sorted(saved.items()):
            tc = float(np.interp(c, r.cycles.astype(float), t))
            key = (abs(tc - T), j, c)
            if best is None or key < best[0]:
                best = (key, {"member": r.name, "cycle": int(c), "T": tc,
                              "path": path if path is not None else str(Path(r.name) / "nodes.npz")})
    return None if best is None else best[1]


def _history_mosaics(history: Path, initial: Mosaic, wanted=None):
    """(cycle, Mosaic) of every cycle a run's ``nodes.npz`` holds (those in `wanted` if given), validated.

    The topology of cycle c is `initial` after the run's T2 events up to c,
    applied once each, in order; a history that does not fit it is a corrupt
    run directory (:class:`InputFileError`).
    """
    from .io import read_run_history
    from .topology import replay

    cycles, nodes, events = read_run_history(history)
    topology, applied = initial, 0
    for c, x in zip(cycles, nodes):
        c = int(c)
        due = [e for e in events[applied:] if e["cycle"] <= c]
        if due:
            try:   # the topology of cycle c: the one before, after the T2 events up to c
                topology = replay(topology, due)
            except MosaicError as exc:
                raise InputFileError(f"{history}: its T2 events do not apply to initial.geojson ({exc}); the run "
                                     "directory is corrupt") from None
            applied += len(due)
        if wanted is not None and c not in wanted:
            continue
        if not np.isfinite(x).all():
            raise InputFileError(f"{history}: node positions at cycle {c} are not finite; the run directory "
                                 "is corrupt")
        if x.shape != topology.nodes.shape:
            raise InputFileError(f"{history}: node positions at cycle {c} do not match initial.geojson and the "
                                 "run's T2 events; the run directory is corrupt")
        m = topology.with_nodes(x)
        try:   # with_nodes checks no geometry: a fold or a crossing is a corrupt history
            m.validate()
        except MosaicError as exc:
            raise InputFileError(f"{history}: the mosaic at cycle {c} is not valid ({exc}); the run "
                                 "directory is corrupt") from None
        yield c, m


def _mosaic_from_history(run_dir: Path, cycle: int) -> Mosaic:
    """The mosaic of a run after `cycle`, rebuilt from ``initial.geojson`` and ``nodes.npz``."""
    from .io import read_mosaic

    history = run_dir / "nodes.npz"
    for _, m in _history_mosaics(history, read_mosaic(run_dir / "initial.geojson"), {int(cycle)}):
        return m
    raise InputFileError(f"{history}: no node positions for cycle {cycle}")


@dataclass
class Comparison:
    """The result of :func:`compare`: every source and every pairwise comparison."""

    sources: list
    placements: list
    pairs: list
    params: dict
    bands: list = field(repr=False, default_factory=list)

    def snapshot_observation(self, i: int = 0) -> Observation | None:
        """The saved mosaic of the run nearest to placement `i`'s maturity, measured at that placement's resolution.

        The mosaic is the member's recorded cycle nearest in T to the placed
        maturity (to the closest T of the band when nothing was placed): a saved
        snapshot, or the cycle rebuilt from the run's ``nodes.npz``; named under
        ``histogram_snapshot`` in the placement; None when no run saved one.
        """
        p = self.placements[i]
        snap = p.get("histogram_snapshot")
        if snap is None:
            return None
        tau = float(self.params.get("measure", {}).get("tau", 10.0))
        source = snap["path"]
        if Path(source).name == "nodes.npz":
            source = _mosaic_from_history(Path(source).parent, int(snap["cycle"]))
        o = load_source(source, measure_kwargs={"tau": tau, "n_boot": 0})
        o = _remeasure(o, float(p.get("resolution", {}).get("r_min_rel", 0.0)))
        at = f", T = {snap['T']:.4g}" if p["time"] == "T" else ""
        return replace(o, name=f"{snap['member']}, cycle {snap['cycle']}{at}")

    def to_dict(self) -> dict:
        out = {"sources": [], "placements": self.placements, "comparisons": self.pairs, "params": self.params}
        for s in self.sources:
            if isinstance(s, Trajectory):
                out["sources"].append({"name": s.name, "kind": "run", "cycles": [int(s.cycles[0]), int(s.cycles[-1])],
                                       "converged": s.run.get("converged"), "final": _obs_dict(s.final)})
            else:
                out["sources"].append(_obs_dict(s))
        return out

    def format(self) -> str:
        """A plain-text table of the comparison."""
        lines = []
        for p in self.placements:
            lines.extend(_placement_lines(p))
        for c in self.pairs:
            lines.append(f"{c['a']}  vs  {c['b']}")
            if "resolution" in c:
                lines.append(f"  resolution: {c['resolution']['how']}")
            lines.append(f"  {'metric':<14} {'a':>9} {'b':>9} {'a - b':>9}   95% CI")
            for k, d in c["differences"].items():
                ci = f"[{d['ci'][0]:+.4f}, {d['ci'][1]:+.4f}]" if "ci" in d else ""
                lines.append(f"  {k:<14} {d['a']:>9.4g} {d['b']:>9.4g} {d['difference']:>+9.4g}   {ci}")
            for k, t in c["tests"].items():
                lines.append(f"  KS {k:<15} D = {t['statistic']:.3f}  p = {t['p_value']:.3g}")
            lines.append(f"  {'consistent' if c['consistent'] else 'different'} "
                         f"(Bonferroni alpha = {c['alpha_bonferroni']:.3g})")
        return "\n".join(lines)


_UNPLACED = {
    "before": "before the start of the band (further back than its first {time})",
    "beyond": "beyond the end of the band (further along than its last {time})",
    "off": "off the band (chi2 above its 95% quantile at every {time})",
}


def _placement_lines(p: dict) -> list:
    """The text of one placement."""
    what = f"ensemble of {p['runs']} runs" if p["kind"] == "ensemble" else "run"
    t = p["time"]
    at = "T = " if t == "T" else "cycle "
    lines = [f"{p['observation']}  vs {what}  {p['run']}"]
    span = f"{p['band_T'][0]:.4g}-{p['band_T'][1]:.4g}"
    if p["position"] == "within":
        cyc = ""
        if p.get("nearest_cycle") is not None and t == "T":
            cyc = f"; cycle {p['nearest_cycle']}, range {p['cycle_range'][0]}-{p['cycle_range'][1]}"
        lines.append(f"  within: maturity {at}{p['nearest_T']:.4g} (95% range {p['T_range'][0]:.4g}-"
                     f"{p['T_range'][1]:.4g} of {span}{cyc})")
    else:
        lines.append(f"  {p['position']}: NO maturity placed: the photo lies "
                     f"{_UNPLACED[p['position']].format(time=t)}; closest at {at}{p['closest_T']:.4g} of {span}")
    lines.append(f"  chi2 = {p['chi2']:.2f} on {p['dof']} dof (95% quantile {p['chi2_95']:.2f}), p = "
                 f"{p['p_value']:.3g}: {'consistent' if p['consistent'] else 'NOT consistent'} with the band")
    parts = ["photo bootstrap se", f"seed spread {p['uncertainty']['seed_spread']}"]
    if p["systematics"]:
        parts.append("systematics (half-range over " + ", ".join(
            "/".join(f"{k} {v:g}" if not isinstance(v, str) else v for k, v in var.items() if k in ("preset", "tau"))
            for var in p.get("systematics_variants", [])) + ")")
    lines.append("  uncertainty: " + "; ".join(parts))
    if p.get("T_range_by_uncertainty"):
        lines.append("  range by uncertainty: " + ", ".join(f"{k} {a:.4g}-{b:.4g}"
                                                          for k, (a, b) in p["T_range_by_uncertainty"].items()))
    if "resolution" in p:
        lines.append(f"  resolution: {p['resolution']['how']}")
    for note in p.get("notes", []):
        lines.append(f"  note: {note}")
    lines.append(f"  {'metric':<8} {'photo':>9} {'run':>9} {'diff':>9} {'sigma':>8} {'z':>7}")
    for k, d in p["differences"].items():
        lines.append(f"  {k:<8} {d['observation']:>9.4f} {d['run']:>9.4f} {d['difference']:>+9.4f} "
                     f"{d['sigma']:>8.4f} {d['z']:>+7.2f}")
    return lines


def _obs_dict(o: Observation) -> dict:
    return {"name": o.name, "kind": o.kind, "units": o.units,
            "values": {k: _num(v) for k, v in o.values.items()},
            "ci": {k: [_num(a), _num(b)] for k, (a, b) in o.ci.items()},
            "se": {k: _num(v) for k, v in o.se.items()}}


def compare(*sources, measure_kwargs: dict | None = None, level: float = 0.95, systematics: bool = False,
            progress=None) -> Comparison:
    """Compare photos, mosaics and simulation runs, every pair.

    Parameters
    ----------
    *sources : str, os.PathLike or Mosaic
        At least two: photos, mosaic files (GeoJSON / JSON / npz), run directories.
    measure_kwargs : dict, optional
        Options for :func:`crackvision.measure.measure` (preset, cracks, scale,
        roi, tau, n_boot, ...). n_boot must be positive: the comparison needs
        standard errors.
    level : float
        Confidence level of the difference intervals.
    systematics : bool
        Also measure every photo with the presets fast, balanced and accurate
        and with τ = 5°, 10° and 15° (a mosaic file: τ only), and add half the
        range of each metric over these to the uncertainty of its placement
        (``T_range_by_uncertainty`` and ``without_systematics`` keep the range
        without them).
    progress : callable, optional
        Called as ``progress(k, source)`` before the k-th source is measured.

    Returns
    -------
    Comparison
        ``.to_dict()`` for JSON, ``.format()`` for a table.

    Examples
    --------
    A honeycomb against a Poisson–Voronoi mosaic:

    >>> from crackvision.synth import hexagon_lattice, poisson_voronoi
    >>> c = compare(hexagon_lattice(12, 12), poisson_voronoi(150, size=12.0, rng=1),
    ...             measure_kwargs={"n_boot": 200})
    >>> pair = c.to_dict()["comparisons"][0]
    >>> pair["consistent"], pair["tests"]["lambda_N"]["p_value"] < 1e-6
    (False, True)
    """
    if len(sources) < 2:
        raise ParameterError("compare needs at least two sources (photos, mosaics or run directories)")
    for k, s in enumerate(sources):
        if not isinstance(s, (str, os.PathLike, Mosaic)):
            raise ParameterError(f"compare: source {k + 1} must be a path (photo, mosaic file, run directory) "
                                 f"or a Mosaic, got {type(s).__name__}")
    kw = {"n_boot": 1000}
    kw.update(measure_kwargs or {})
    checked = inspect.signature(check_options).parameters
    check_options(**{k: v for k, v in kw.items() if k in checked})
    if int(kw["n_boot"]) < 2:
        raise ParameterError("compare needs standard errors: n_boot must be at least 2")
    loaded, raw = [], []
    for k, s in enumerate(sources):
        if progress is not None:
            progress(k, str(s))
        photo = not isinstance(s, Mosaic) and Path(os.fspath(s)).suffix.lower() in PHOTO_SUFFIXES
        hint = ("try --preset fast, or a smaller image" if photo else
                "a file of it declares more cells, nodes or array elements than fit (is it corrupt, or crafted?)")
        with reading(s if not isinstance(s, Mosaic) else "<mosaic>", memory_hint=hint):
            if not isinstance(s, Mosaic) and (Path(os.fspath(s)) / "ensemble.json").is_file():
                for group, members in _ensemble_groups(Path(os.fspath(s))):  # one trajectory per group
                    loaded.append(load_ensemble_group(os.fspath(s), group, members, measure_kwargs=kw))
                    raw.append(s)
            else:
                loaded.append(load_source(s, measure_kwargs=kw))
                raw.append(s)
    variants = {}
    if systematics and any(isinstance(t, Trajectory) for t in loaded):
        for i, o in enumerate(loaded):
            if isinstance(o, Observation):
                with reading(raw[i] if not isinstance(raw[i], Mosaic) else "<mosaic>"):
                    variants[i] = _variants(raw[i], kw)
    placements, pairs, bands = [], [], []
    for i in range(len(loaded)):
        for j in range(i + 1, len(loaded)):
            a, b = loaded[i], loaded[j]
            if isinstance(a, Trajectory) or isinstance(b, Trajectory):
                if isinstance(a, Trajectory) and isinstance(b, Trajectory):
                    a, b = a.final, b.final
                else:
                    (io, obs), traj = ((j, b), a) if isinstance(a, Trajectory) else ((i, a), b)
                    r = max(obs.values["r_min_rel"], traj.final.values["r_min_rel"])
                    traj_r, how = _trajectory_at(traj, r)
                    at = _remeasure(obs, r)
                    placement = place_on_trajectory(at, traj_r)
                    if io in variants:
                        plain = placement
                        placement = place_on_trajectory(at, traj_r, systematics=_systematics(*variants[io], r))
                        placement["without_systematics"] = {k: plain[k] for k in (
                            "position", "nearest_T", "T_range", "closest_T", "nearest_cycle", "cycle_range", "chi2",
                            "p_value", "T_range_by_uncertainty")}
                    placement["resolution"] = {"r_min_rel": r, "how": how}
                    band = _band(traj_r)
                    placement["histogram_snapshot"] = _snapshot_near(band, placement["closest_T"])
                    placements.append(placement)
                    bands.append(band)
                    continue
            # both sides at the coarser of their resolutions relative to the cell size
            r = max(a.values["r_min_rel"], b.values["r_min_rel"])
            pair = compare_observations(_remeasure(a, r), _remeasure(b, r), level=level)
            pair["resolution"] = {"r_min_rel": r, "how": "both measured at r_min / sqrt(mean cell area) = "
                                                         f"{r:.4g} (the coarser of the two)"}
            pairs.append(pair)
    params = {"level": level, "delta_chi2": DELTA_CHI2_95, "placement_metrics": list(PLACEMENT_METRICS),
              "systematics": bool(systematics),
              "measure": {k: (v if isinstance(v, (int, float, str, type(None))) else str(v)) for k, v in kw.items()}}
    return Comparison(sources=loaded, placements=placements, pairs=pairs, params=params, bands=bands)
