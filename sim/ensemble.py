"""Ensembles and sweeps of simulation runs: one run directory per member and a summary with bands.

:func:`run_ensemble` runs :func:`sim.run.run_simulation` for every member (K seeds
for every combination of the swept parameter values) through
:func:`crackvision.engine.run_tasks`, in this process or on a Dask cluster, and
writes each member with :func:`sim.output.write_run` (atomically: a member's
directory is complete or absent). An ensemble directory holds

- ``ensemble.json``: the format and version, the options shared by every member,
  the sweep, the seeds and the members (name, group, parameters, seed, status);
- ``members/<name>/``: one run directory per member (``seed-3``, or
  ``a-0.05_kappa-1_seed-3`` in a sweep), exactly what ``crackvision simulate
  --rng-seed 3`` with the member's parameters writes;
- ``summary.csv``: per group, cycle and metric of :data:`sim.run.TRAJECTORY_COLUMNS`,
  the number of members, mean, standard deviation and the 5, 25, 50, 75 and 95 %
  quantiles, the length ``units`` and the ``schema_version``
  (:func:`write_summary_csv`, :func:`read_summary_csv`);
- ``bands.png``: the metrics against cycle with their quantile bands
  (:func:`sim.plots.figure_ensemble_bands`).

Member k has seed ``rng_seed + k`` (the same seeds in every group of a sweep).
A member that converged holds its final state, so it counts at the later cycles
of the others with its last values (its maturity time T goes on growing). Running the same ensemble into the same
directory again runs only the members that are missing (resume).

With ``initial=FILE`` (``simulate --from FILE``) every member starts from that
mosaic (:func:`load_initial`, run again by each member from the path). The seed
only grows Gilbert tessellations, so the members differ only by a sweep: one
member per group (``ensemble=1``), named by its group (``kappa-0.5``, or ``run``
without a sweep); ``ensemble > 1`` is refused, its members would be identical.

A member whose task Dask gives up because the workers running it died
(``KilledWorker``) has status ``failed`` with that reason; the others go on.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crackvision.ensemble_file import ENSEMBLE_FORMAT, ENSEMBLE_VERSION, read_ensemble, write_ensemble
from crackvision.errors import CrackvisionError, InputFileError, ParameterError
from crackvision.schema import SCHEMA_VERSION, check_version
from crackvision.trajectory import read_trajectory

from .run import TRAJECTORY_COLUMNS, draw_seed

__all__ = ["run_ensemble", "EnsembleResult", "ensemble_members", "ensemble_summary", "read_ensemble",
           "write_summary_csv", "read_summary_csv", "run_member", "load_initial", "SWEEPABLE", "QUANTILES",
           "ENSEMBLE_FORMAT"]

#: The parameters of :func:`sim.run.run_simulation` a sweep may vary.
SWEEPABLE = ("a", "b", "N", "kappa")
#: The quantiles of the summary, with their column names.
QUANTILES = {"q05": 0.05, "q25": 0.25, "q50": 0.5, "q75": 0.75, "q95": 0.95}
SUMMARY_COLUMNS = ("group", "cycle", "metric", "count", "mean", "sd") + tuple(QUANTILES) + ("units", "schema_version")
#: Options shared by every member (those of run_simulation that a run directory records).
MEMBER_OPTIONS = ("a", "b", "N", "kappa", "n_seeds", "size", "directions", "stop", "tol", "max_cycles",
                  "fixed_topology", "tau", "gamma", "eta", "hausdorff", "metrics_every", "hausdorff_every",
                  "snapshot_every")


def _value_text(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def ensemble_members(*, ensemble: int = 1, sweep: dict | None = None, rng_seed: int = 0,
                     seeded: bool = True) -> list[dict]:
    """The members of an ensemble: every combination of the `sweep` values, `ensemble` seeds each.

    Parameters
    ----------
    ensemble : int
        Seeds per combination (K >= 1): ``rng_seed``, ``rng_seed + 1``, ...
    sweep : dict of str to list, optional
        Values of the parameters of :data:`SWEEPABLE`.
    rng_seed : int
    seeded : bool
        False for members that start from one given mosaic (the seed is not used):
        one member per group (`ensemble` must be 1), named by the group (``run``
        without a sweep), seed None.

    Returns
    -------
    list of dict
        ``name``, ``group``, ``params`` (the swept values) and ``seed`` of each member.

    Examples
    --------
    >>> [m["name"] for m in ensemble_members(ensemble=2, sweep={"a": [0.01, 0.05]}, rng_seed=7)]
    ['a-0.01_seed-7', 'a-0.01_seed-8', 'a-0.05_seed-7', 'a-0.05_seed-8']
    >>> [m["name"] for m in ensemble_members(ensemble=2, rng_seed=3)]
    ['seed-3', 'seed-4']
    >>> [(m["name"], m["seed"]) for m in ensemble_members(sweep={"kappa": [0.5, 1.0]}, seeded=False)]
    [('kappa-0.5', None), ('kappa-1', None)]
    """
    if isinstance(ensemble, bool) or not isinstance(ensemble, (int, np.integer)) or ensemble < 1:
        raise ParameterError(f"ensemble must be a number of seeds >= 1, got {ensemble!r}")
    sweep = {k: list(v) for k, v in (sweep or {}).items()}
    for k, values in sweep.items():
        if k not in SWEEPABLE:
            raise ParameterError(f"a sweep varies {', '.join(SWEEPABLE)}, not {k!r}")
        if not values or len(set(values)) != len(values):
            raise ParameterError(f"the sweep of {k} needs distinct values, got {values!r}")
    if isinstance(rng_seed, bool) or not isinstance(rng_seed, (int, np.integer)) or rng_seed < 0:
        raise ParameterError(f"rng_seed must be a non-negative integer, got {rng_seed!r}")
    if not seeded and ensemble != 1:
        raise ParameterError(f"--from FILE starts every member from the same mosaic and the seed only grows Gilbert "
                             f"tessellations, so the {ensemble} members of each group would be identical: give "
                             "--ensemble 1 (sweep --a, --b, --N, --kappa), or leave out --from to run seeds")
    keys = [k for k in SWEEPABLE if k in sweep]
    members = []
    for combo in itertools.product(*(sweep[k] for k in keys)):
        params = dict(zip(keys, combo))
        group = "_".join(f"{k}-{_value_text(v)}" for k, v in params.items()) or "all"
        if not seeded:
            members.append({"name": group if keys else "run", "group": group, "params": params, "seed": None})
            continue
        for j in range(int(ensemble)):
            seed = int(rng_seed) + j
            name = f"{group}_seed-{seed}" if keys else f"seed-{seed}"
            members.append({"name": name, "group": group, "params": params, "seed": seed})
    return members


def load_initial(path, *, with_frame: bool = False):
    """The starting mosaic of ``simulate --from FILE`` and the description its runs record.

    A photo (:data:`crackvision.measure.PHOTO_SUFFIXES`) is read with the default
    preset of :func:`crackvision.image.extract_mosaic`; another file with
    :func:`sim.run.load_initial_mosaic`.

    Returns
    -------
    initial : Mosaic
    source : str
        ``FILE``, or ``FILE (photo, measured with the default preset)``.
    frame : str
        With `with_frame`: ``"image"`` for a photo or a file in its frame,
        else ``"cartesian"`` (:func:`crackvision.io.read_mosaic`).

    Raises
    ------
    InputFileError, MosaicError
        The file cannot be read, or has no interior cell (no metric could be recorded).

    Examples
    --------
    >>> import tempfile, os
    >>> from crackvision.io import write_mosaic
    >>> from crackvision.synth import hexagon_lattice
    >>> p = os.path.join(tempfile.mkdtemp(), "hex.geojson")
    >>> _ = write_mosaic(hexagon_lattice(4, 4), p)
    >>> m, source = load_initial(p)
    >>> m.n_cells > 0, source == p
    (True, True)
    """
    from crackvision.errors import NoInteriorCellsError, reading
    from crackvision.measure import PHOTO_SUFFIXES, is_mosaic_file

    from .run import load_initial_mosaic

    path = Path(path)
    hint = ("the file declares more cells, nodes or array elements than fit (is it corrupt, or crafted?)"
            if is_mosaic_file(path) else
            "try --preset fast, or a smaller image (--max-pixels refuses larger ones before decoding)")
    with reading(path, memory_hint=hint):
        if path.suffix.lower() in PHOTO_SUFFIXES:
            from crackvision.image import extract_mosaic

            initial, _info = extract_mosaic(str(path))
            source, frame = f"{path} (photo, measured with the default preset)", "image"
        else:
            (initial, frame), source = load_initial_mosaic(path, with_frame=True), str(path)
    if not initial.interior.any():
        raise NoInteriorCellsError(f"{path}: no interior cell (all {initial.n_cells} cells touch the domain "
                                   "boundary), so no metric of the run could be recorded; start from a mosaic with "
                                   "whole cells inside its domain")
    return (initial, source, frame) if with_frame else (initial, source)


def run_member(task: dict) -> dict:
    """Run one member and write its run directory: the task of :func:`run_ensemble` (in a worker or here).

    `task` holds ``name``, ``out`` (the member's directory), ``seed``, ``options``
    (of :func:`sim.run.run_simulation`, passed through as they are), optionally
    ``initial`` (the path of a starting mosaic or photo, :func:`load_initial`),
    ``animate`` and ``figures``.

    Errors of the run are caught: a member whose cells turned inside out is written
    up to its last good cycle (status ``inverted``); bad parameters or a starting
    file that cannot be read are status ``failed``; both with their one-line error.

    A member whose directory is complete already (its ``run.json`` exists) is not
    run again: its status is read back. Dask runs a finished task again when the
    worker holding its result dies before the result is gathered.
    """
    from .output import write_run
    from .run import run_simulation
    from .springs import InstabilityError

    out = Path(task["out"])
    if (out / "run.json").is_file():
        try:
            done = json.loads((out / "run.json").read_text(encoding="utf-8"))
            status = "converged" if done.get("converged") else str(done.get("stop_reason", "done"))
            error = " ".join(str(done["error"]).split()) if done.get("error") else None
            return {"name": task["name"], "status": status, "error": error}
        except (OSError, ValueError, AttributeError):
            pass  # unreadable: run it again (write_run then refuses the directory, a failed member)
    try:
        initial, source, frame = (load_initial(task["initial"], with_frame=True) if task.get("initial")
                                  else (None, None, None))
        extra = {"source": source, "frame": frame} if source is not None else {}
        result = run_simulation(initial, rng=task["seed"], **task["options"], **extra)
        write_run(result, out, animate=task.get("animate", False), figures=task.get("figures", True))
        status, error = ("converged" if result.converged else result.stop_reason), None
    except InstabilityError as exc:
        partial = getattr(exc, "result", None)
        if partial is not None:
            write_run(partial, out, figures=task.get("figures", True))
        status, error = "inverted", " ".join(str(exc).split())
    except CrackvisionError as exc:
        status, error = "failed", " ".join(str(exc).split())
    return {"name": task["name"], "status": status, "error": error}


def _spec(options: dict, sweep: dict, seeds: list, ensemble: int, initial=None) -> dict:
    spec = {"format": ENSEMBLE_FORMAT, "version": ENSEMBLE_VERSION, "options": options,
            "sweep": {k: list(v) for k, v in sweep.items()}, "ensemble": int(ensemble), "seeds": seeds}
    if initial is not None:  # the starting file and its content (resuming with another content is refused)
        from crackvision.batch import content_hash

        spec["from"] = {"path": os.fspath(initial), "sha256": content_hash(initial)}
    return spec


@dataclass
class EnsembleResult:
    """What :func:`run_ensemble` did.

    Attributes
    ----------
    path : Path
        The ensemble directory.
    members : list of dict
        ``name``, ``group``, ``params``, ``seed``, ``status``, ``error`` of each member.
    ran, skipped : int
        Members run now, and found complete (resume).
    summary : dict
        :func:`ensemble_summary` of the members.
    where : str
    seconds : float
        Wall time of the members (from the first submission to the last result).
    cpu_seconds : float
        CPU time of the process(es) that ran them over `seconds`.
    worker_peak : dict
        Peak resident memory (bytes) of each worker (or of this process).
    """

    path: Path
    members: list
    ran: int = 0
    skipped: int = 0
    summary: dict = field(default_factory=dict)
    where: str = "this process"
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    worker_peak: dict = field(default_factory=dict)

    @property
    def failed(self) -> int:
        return sum(1 for m in self.members if m.get("status") in ("failed", "inverted"))


def run_ensemble(out, *, ensemble: int = 1, sweep: dict | None = None, rng_seed: int | None = None,
                 initial=None, jobs: int | None = None, scheduler: str | None = None, animate: bool = False,
                 figures: bool = True, progress=None, **options) -> EnsembleResult:
    """Run an ensemble (K seeds) or a sweep of simulation runs into one directory, resumably.

    Parameters
    ----------
    out : str or os.PathLike
        The ensemble directory: new, empty, or one this ensemble was written into
        before (then only the missing members run).
    ensemble : int
        Seeds per parameter combination.
    sweep : dict of str to list, optional
        Values of :data:`SWEEPABLE` parameters; each combination is a group.
    rng_seed : int, optional
        The first seed (member k has ``rng_seed + k``); drawn and recorded if not given.
    initial : str or os.PathLike, optional
        A mosaic file or photo every member starts from (:func:`load_initial`;
        each member reads it from this path, which the workers must see). The
        members then differ only by the sweep: `ensemble` must be 1.
    jobs, scheduler
        Where the members run (:func:`crackvision.engine.run_tasks`).
    animate, figures : bool
        ``evolution.gif`` of each member; the figures of each member and the summary's ``bands.png``.
    progress : callable, optional
        ``progress(done, total, name)`` after each member.
    **options
        Of :func:`sim.run.run_simulation`, shared by every member (:data:`MEMBER_OPTIONS`).

    Returns
    -------
    EnsembleResult

    Raises
    ------
    ParameterError, InputFileError
        Bad options, `ensemble` > 1 with `initial`, an `initial` that cannot be read,
        or `out` holding something else (another ensemble, other files).

    Examples
    --------
    >>> import tempfile, os
    >>> out = os.path.join(tempfile.mkdtemp(), "ens")
    >>> e = run_ensemble(out, ensemble=2, rng_seed=1, n_seeds=30, size=10.0, max_cycles=3, hausdorff=False,
    ...                  figures=False)
    >>> [m["name"] for m in e.members], e.ran, sorted(os.listdir(out))
    (['seed-1', 'seed-2'], 2, ['ensemble.json', 'members', 'summary.csv'])
    >>> int(e.summary["all"]["count"]["lambda"][0])
    2
    >>> run_ensemble(out, ensemble=2, rng_seed=1, n_seeds=30, size=10.0, max_cycles=3, hausdorff=False,
    ...              figures=False).skipped
    2
    """
    from crackvision.engine import EngineStats, check_engine, run_tasks

    unknown = set(options) - set(MEMBER_OPTIONS)
    if unknown:
        raise ParameterError(f"run_ensemble: unknown option(s) {', '.join(sorted(unknown))}; the options are "
                             f"{', '.join(MEMBER_OPTIONS)}")
    check_engine(jobs=jobs, scheduler=scheduler)
    sweep = {k: list(v) for k, v in (sweep or {}).items()}
    overlap = set(sweep) & set(options)
    if overlap:
        raise ParameterError(f"{', '.join(sorted(overlap))}: both swept and fixed; give each parameter once")
    out = Path(out)
    resuming = out.is_dir() and (out / "ensemble.json").is_file()
    if resuming:
        held = read_ensemble(out)
        if rng_seed is None:
            rng_seed = held["seeds"][0] if held.get("seeds") else 0
    seed0 = draw_seed(rng_seed) if rng_seed is None else rng_seed
    members = ensemble_members(ensemble=ensemble, sweep=sweep, rng_seed=seed0, seeded=initial is None)
    start = load_initial(initial)[0] if initial is not None else None  # refused here, before any member
    _check_member_options(options, members, initial=start)
    spec = _spec({k: options[k] for k in sorted(options)}, sweep,
                 [seed0 + j for j in range(int(ensemble))] if initial is None else [], ensemble, initial)
    if resuming:
        _check_resumable(out, members)
    _open_directory(out, spec, members, held if resuming else None)
    result = EnsembleResult(path=out, members=[dict(m) for m in members])
    todo = _members_to_run(result, held.get("members", []) if resuming else [])
    done = result.skipped
    tasks = [{"name": result.members[i]["name"], "out": os.fspath(out / "members" / result.members[i]["name"]),
              "seed": result.members[i]["seed"], "animate": animate, "figures": figures,
              "options": {**options, **result.members[i]["params"]}} for i in todo]
    if initial is not None:
        for t in tasks:
            t["initial"] = os.fspath(initial)

    def on_result(k: int, r: dict) -> None:
        nonlocal done
        result.members[todo[k]].update(status=r["status"], error=r["error"])
        result.ran += 1
        done += 1
        if progress is not None:
            progress(done, len(members), r["name"])

    def on_killed(k: int, reason: str) -> None:
        on_result(k, {"name": tasks[k]["name"], "status": "failed", "error": reason})

    try:
        stats = run_tasks(run_member, tasks, on_result=on_result, on_killed=on_killed, jobs=jobs,
                          scheduler=scheduler, preload=("sim.run", "sim.output", "sim.plots"), stats=EngineStats())
    finally:  # the statuses known so far, also when interrupted
        write_ensemble(out, {**spec, "members": result.members})
    result.where, result.seconds, result.cpu_seconds = stats.where, stats.seconds, stats.cpu_seconds
    result.worker_peak = dict(stats.worker_peak_rss)
    result.summary = ensemble_summary(out, result.members)
    write_summary_csv(result.summary, out / "summary.csv")
    if figures and result.summary:
        from .plots import figure_ensemble_bands

        figure_ensemble_bands(result.summary).savefig(out / "bands.png")
    return result


def _open_directory(out: Path, spec: dict, members: list, held: dict | None) -> None:
    """Make `out` the directory of this ensemble: refuse another ensemble's (`held`, read from it) or other
    files, drop members interrupted while being written, and record the members in ``ensemble.json``."""
    if held is not None:
        mine = {k: held.get(k) for k in spec}
        if json.loads(json.dumps(spec)) != mine:
            raise InputFileError(f"{out} holds another ensemble (other options, sweep or seeds in its ensemble.json): "
                                 "give another --out to run this one, or the same options to resume that one")
    elif out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputFileError(f"{out} already exists and is not an ensemble directory: choose another --out")
    (out / "members").mkdir(parents=True, exist_ok=True)
    for stale in (out / "members").glob(".*.tmp"):  # a member interrupted in the middle of writing
        shutil.rmtree(stale, ignore_errors=True)
    write_ensemble(out, {**spec, "members": members})


def _members_to_run(result: EnsembleResult, recorded: list) -> list:
    """The indices of the members of `result` that have no complete run directory yet; the others are marked
    skipped with the status `recorded` in ensemble.json gives them (``done`` if none)."""
    status = {m["name"]: m for m in recorded}
    todo = []
    for i, m in enumerate(result.members):
        if (result.path / "members" / m["name"] / "run.json").is_file():
            prev = status.get(m["name"], {})
            m.update(status=prev.get("status", "done"), error=prev.get("error"))
            result.skipped += 1
        else:
            todo.append(i)
    return todo


def _check_resumable(out: Path, members: list) -> None:
    """Refuse to resume an ensemble with a complete member that this crackvision cannot read (another schema
    version, a damaged trajectory), before anything is written or run: skipping it would leave a summary that
    cannot be made."""
    for m in members:
        member = out / "members" / m["name"]
        if not (member / "run.json").is_file():
            continue
        try:
            read_trajectory(member / "trajectory.csv")
        except InputFileError as exc:
            raise InputFileError(f"{out}: member {m['name']} cannot be resumed ({str(exc).split('; ')[0]}); simulate "
                                 f"the ensemble into a new --out, or delete {member} to simulate that member again") \
                from None


def _check_member_options(options: dict, members: list, *, initial=None) -> None:
    """Check every member's parameters before any run (a sweep value out of range fails here, not in a worker)."""
    from .run import estimate_work
    from .springs import SpringParameters

    estimate_work(initial, **{k: options[k] for k in ("n_seeds", "size", "max_cycles", "metrics_every",
                                                      "hausdorff_every", "snapshot_every") if k in options})
    for m in members:
        p = {k: options.get(k, d) for k, d in (("a", 0.05), ("b", 1.2), ("N", 25), ("kappa", 1.0))}
        p.update(m["params"])
        SpringParameters(**p)


def ensemble_summary(out, members: list) -> dict:
    """Per group: the cycles, and per metric the count, mean, sd and quantiles at every cycle.

    Members that converged hold their last values at the later cycles of the others,
    except the maturity time ``T``, which goes on at their last per-cycle step (the
    time of a cycle is the same for every member of a group); cycles without a
    metric (``metrics_every``) are left out of its statistics.

    Returns
    -------
    dict
        ``{group: {"cycle": (C,) int array, "count" | "mean" | "sd" | "q05" ... : {metric: (C,) array}}}``.
    """
    groups: dict[str, list] = {}
    units: dict[str, str] = {}
    for m in members:
        run_dir = Path(out) / "members" / m["name"]
        if not (run_dir / "run.json").is_file():
            continue
        t = read_trajectory(run_dir)
        cycles, table = t.cycles, t.table
        units.setdefault(m["group"], t.units)
        try:
            converged = json.loads((run_dir / "run.json").read_text(encoding="utf-8")).get("converged", False)
        except (OSError, json.JSONDecodeError):
            converged = False
        groups.setdefault(m["group"], []).append((cycles, table, bool(converged)))
    summary = {}
    metrics = [k for k in TRAJECTORY_COLUMNS if k != "cycle"]
    for group, runs in groups.items():
        last = max(int(c[-1]) for c, _, _ in runs)
        cycle = np.arange(last + 1)
        stack = {k: np.full((len(runs), last + 1), np.nan) for k in metrics}
        for j, (c, table, converged) in enumerate(runs):
            for k in metrics:
                stack[k][j, c] = table[k]
                if converged and c[-1] < last:
                    stack[k][j, c[-1] + 1:] = table[k][-1]
            if converged and c[-1] < last and "T" in stack and len(c) > 1:
                # its mosaic stays at the fixed point, its maturity time goes on at its last per-cycle step
                step = (table["T"][-1] - table["T"][-2]) / (c[-1] - c[-2])
                if np.isfinite(step):
                    stack["T"][j, c[-1] + 1:] = table["T"][-1] + step * (cycle[c[-1] + 1:] - c[-1])
        entry = {"cycle": cycle, "units": units[group], "count": {}, "mean": {}, "sd": {},
                 **{q: {} for q in QUANTILES}}
        for k in metrics:
            x = stack[k]
            ok = np.isfinite(x)
            count = ok.sum(axis=0)
            entry["count"][k] = count
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.where(count > 0, np.nansum(np.where(ok, x, 0.0), axis=0) / np.maximum(count, 1), np.nan)
                dev = np.where(ok, x - mean, 0.0)
                entry["sd"][k] = np.where(count > 1, np.sqrt((dev ** 2).sum(axis=0) / np.maximum(count - 1, 1)),
                                          np.nan)
            entry["mean"][k] = mean
            for q, level in QUANTILES.items():
                col = np.full(len(cycle), np.nan)
                for t in np.flatnonzero(count):
                    col[t] = np.quantile(x[ok[:, t], t], level)
                entry[q][k] = col
        summary[group] = entry
    return summary


def write_summary_csv(summary: dict, path) -> Path:
    """Write :func:`ensemble_summary` as ``summary.csv`` (one row per group, cycle and metric), atomically.

    The columns are :data:`SUMMARY_COLUMNS`: ``metric`` is a key of
    :data:`crackvision.schema.TRAJECTORY_KEYS`, ``units`` the members' length unit (the
    metric's unit is :func:`crackvision.schema.unit_of` of both), ``schema_version`` last.
    """
    from crackvision.io import atomic_write

    def text(x):
        return repr(float(x)) if math.isfinite(float(x)) else ""

    with atomic_write(path, newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(SUMMARY_COLUMNS)
        for group, entry in summary.items():
            metrics = list(entry["mean"])
            units = entry.get("units", "1")
            for t, c in enumerate(entry["cycle"]):
                for k in metrics:
                    w.writerow([group, int(c), k, int(entry["count"][k][t]), text(entry["mean"][k][t]),
                                text(entry["sd"][k][t])] + [text(entry[q][k][t]) for q in QUANTILES]
                               + [units, SCHEMA_VERSION])
    return Path(path)


def read_summary_csv(path) -> dict:
    """Read a ``summary.csv`` written by :func:`write_summary_csv` back into the dict of :func:`ensemble_summary`.

    Raises
    ------
    InputFileError
        Another schema version, or not a summary (its header differs): one line saying what to do.
    """
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: cannot be read ({type(exc).__name__})") from None
    header = tuple(rows[0]) if rows else ()
    if "schema_version" in header or header[:len(SUMMARY_COLUMNS) - 2] == SUMMARY_COLUMNS[:-2]:
        version = rows[1][header.index("schema_version")] if "schema_version" in header and len(rows) > 1 and \
            len(rows[1]) == len(header) else None
        check_version(path, version, rewrite="run the same crackvision simulate --ensemble command into a new "
                                             "directory to write it with this crackvision")
    if header != SUMMARY_COLUMNS:
        raise InputFileError(f"{path}: not an ensemble summary.csv of this version of crackvision")
    raw: dict = {}
    for r in rows[1:]:
        raw.setdefault(r[0], {}).setdefault(r[2], []).append(r)
    summary = {}
    for group, per_metric in raw.items():
        entry = {"cycle": None, "units": next(iter(per_metric.values()))[0][-2], "count": {}, "mean": {}, "sd": {},
                 **{q: {} for q in QUANTILES}}
        for k, rs in per_metric.items():
            entry["cycle"] = np.array([int(r[1]) for r in rs])
            entry["count"][k] = np.array([int(r[3]) for r in rs])
            for j, name in enumerate(("mean", "sd") + tuple(QUANTILES)):
                entry[name][k] = np.array([float(r[4 + j]) if r[4 + j] != "" else np.nan for r in rs])
        summary[group] = entry
    return summary
