"""Measure many photos: a results table with one row per photo, resumable, on one core or a Dask cluster.

:func:`measure_batch` runs :func:`crackvision.measure.measure` on every source
(folders and globs expanded by :func:`expand_sources`) through
:func:`crackvision.engine.run_tasks` and appends one row per photo to a results
CSV (:class:`ResultsTable`) as each finishes: the source, its content hash
(SHA-256), the parameters (:data:`PARAM_COLUMNS`), every metric of the JSON of
``crackvision measure --json`` (:data:`METRIC_COLUMNS`, nested keys joined by
dots, intervals as ``.lo`` / ``.hi``), the status (``ok`` or ``failed``) and the
one-line error of a photo that failed.

Each row is written with one ``write`` of a whole line, flushed and fsynced, so an
interrupted batch keeps every row it wrote (a last line cut short by a crash is
dropped when the table is opened again). Running the same batch again skips every
source whose (source, hash, parameters) already has a row, so a batch resumes
where it stopped; the rows of other parameters are kept beside the new ones. With
``retry_failed=True`` the sources whose row is a failure are measured again and their
new row replaces the old one (:meth:`ResultsTable.append` then
:meth:`ResultsTable.compact`; of two rows with one key, the later one counts).

A source whose task Dask gives up because the worker processes running it died
(``KilledWorker``: the photo exhausts a worker's memory, or crashes compiled code) is
a failed row saying so; the batch goes on.

A worker is sent a source's path and the options, never its pixels; it returns the
row (and, when asked, writes the photo's JSON, GeoJSON and overlay into a folder).
"""

from __future__ import annotations

import csv
import glob
import hashlib
import io as _io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from .errors import CrackvisionError, InputFileError, ParameterError, reading
from .measure import MOSAIC_SUFFIXES, PHOTO_SUFFIXES, check_options, is_mosaic_file
from .schema import MOSAIC, SCHEMA_VERSION, check_version, metric_record

__all__ = ["measure_batch", "BatchResult", "ResultsTable", "expand_sources", "content_hash", "result_row",
           "measure_task", "PARAM_COLUMNS", "METRIC_COLUMNS", "SCHEMA_COLUMNS", "REPORT_COLUMNS", "RESULT_COLUMNS"]

#: The parameters of :func:`crackvision.measure.measure` recorded in every row (and part of the resume key).
PARAM_COLUMNS = ("preset", "cracks", "scale", "roi", "tau", "r_min", "eps_p", "n_boot", "max_pixels", "network",
                 "scene", "traced")
#: The columns of the metrics of :data:`crackvision.schema.MOSAIC`: every key, then the intervals and standard
#: errors of those that have them, then ``units`` (the length unit of the row: its metric's unit is
#: :func:`crackvision.schema.unit_of` of both).
SCHEMA_COLUMNS = (tuple(MOSAIC) + tuple(f"ci.{k}.{end}" for k, f in MOSAIC.items() if f.interval for end in ("lo", "hi"))
                  + tuple(f"se.{k}" for k, f in MOSAIC.items() if f.interval) + ("units",))
#: What the image pipeline reports of a photo, its JSON keys flattened (nested keys joined by dots).
REPORT_COLUMNS = (
    "resolution.r_min", "resolution.px", "resolution.crack_widths", "resolution.merged_nodes",
    "resolution.dropped_cells", "resolution.unmerged_pinches", "resolution.orphaned_nodes",
    "preset_used", "polarity", "crack_width", "crack_width_units", "cell_size_px", "image_size", "working_scale",
    "near_limit_fraction", "scene_read", "off_lattice_cells",
    "confidence.confidence", "confidence.reliable", "confidence.reasons", "confidence.cell_area_drift",
    "confidence.scores.evidence", "confidence.scores.coverage", "confidence.scores.contrast",
    "confidence.scores.resolution", "confidence.scores.cells", "confidence.scores.lattice",
    "confidence.scores.packing", "confidence.scores.perspective",
    "generations.levels", "generations.split_width", "generations.t_junctions", "generations.primary.cells",
    "generations.primary.n", "generations.primary.v", "generations.primary.D", "generations.primary.lambda",
    "generations.primary.p", "generations.primary.d_H_rel",
    "traced.lambda", "traced.mean_area", "traced.mean_perimeter", "traced.cells",
)
#: Every metric key of a photo's (or mosaic's) JSON, flattened (:func:`result_row`).
METRIC_COLUMNS = SCHEMA_COLUMNS + REPORT_COLUMNS
#: The columns of the results table, in order; ``schema_version`` last.
RESULT_COLUMNS = ("source", "hash", "kind") + PARAM_COLUMNS + METRIC_COLUMNS + ("status", "error", "schema_version")
#: Keys of the JSON that are not per-photo metrics (timings, the stage report, arrays), are columns already, or
#: are schema metrics at a nested JSON path (the junction counts and fractions: columns ``T_junctions``,
#: ``T_fraction``, ...).
_NOT_METRICS = ("source", "kind", "params", "stages", "seconds", "angle_histogram", "d_H_at", "metric_units",
                "schema_version") + tuple({MOSAIC[k].path[0] for k in MOSAIC if len(MOSAIC[k].path) > 1})
#: JSON keys whose column is renamed because a parameter has the same name.
_RENAMED = {"preset": "preset_used", "scene": "scene_read"}
_GLOB_CHARS = "*?["
#: What a worker imports before its first photo (crackvision.engine.run_tasks' preload).
_TASK_MODULES = ("crackvision.image", "crackvision.image.network", "crackvision.metrics", "crackvision.io")


def expand_sources(patterns) -> list[str]:
    """The sources named by `patterns`: files as given, folders as their photos, globs as their matches.

    A folder gives the photos directly inside it (:data:`crackvision.measure.PHOTO_SUFFIXES`),
    sorted by name; a glob (``*``, ``?``, ``[``; ``**`` for any depth) its matching
    files, sorted; a plain file name is kept as it is, existing or not (a missing
    file becomes a failed row). A source named twice is kept once.

    Raises
    ------
    InputFileError
        A glob that matches no file, or a folder without photos.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> for name in ("b.png", "a.jpg", "notes.txt"):
    ...     _ = (d / name).write_bytes(b"")
    >>> [pathlib.Path(s).name for s in expand_sources([d, d / "a.jpg", d / "*.txt"])]
    ['a.jpg', 'b.png', 'notes.txt']
    """
    out: dict[str, None] = {}
    for pattern in patterns:
        text = os.fspath(pattern)
        if os.path.isdir(text):
            found = sorted(str(Path(text) / n) for n in os.listdir(text)
                           if n.lower().endswith(PHOTO_SUFFIXES) and os.path.isfile(os.path.join(text, n)))
            if not found:
                raise InputFileError(f"{text}: a folder without photos ({', '.join(PHOTO_SUFFIXES)})")
        elif any(c in text for c in _GLOB_CHARS) and not os.path.exists(text):
            found = sorted(p for p in glob.glob(text, recursive=True) if os.path.isfile(p))
            if not found:
                raise InputFileError(f"{text}: no file matches this pattern")
        else:
            found = [text]
        out.update(dict.fromkeys(found))
    return list(out)


def content_hash(path) -> str:
    """The SHA-256 of a file's bytes (hex), or ``""`` if it cannot be read.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.bin"
    >>> _ = p.write_bytes(b"abc")
    >>> content_hash(p)[:16], content_hash(p.with_suffix(".missing"))
    ('ba7816bf8f01cfea', '')
    """
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return ""
    return h.hexdigest()


def _cell(x) -> str:
    """One value as CSV text: floats round-trip (repr), None and NaN empty, booleans true/false."""
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x) if math.isfinite(x) else ""
    if isinstance(x, (int, str)):
        return str(x)
    try:  # numpy scalars
        return _cell(x.item())
    except AttributeError:
        return json.dumps(x, allow_nan=False, default=str)


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{_RENAMED.get(k, k) if not prefix else k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        elif prefix == "ci." and isinstance(v, (list, tuple)) and len(v) == 2:
            out[key + ".lo"], out[key + ".hi"] = v
        elif key == "image_size" and isinstance(v, (list, tuple)):
            out[key] = "x".join(str(int(x)) for x in v)
        elif key == "confidence.reasons" and isinstance(v, (list, tuple)):
            out[key] = "; ".join(str(x) for x in v)
        else:
            out[key] = v
    return out


def _param_values(options: dict) -> dict:
    """The :data:`PARAM_COLUMNS` of a set of measure options, as CSV text."""
    defaults = {"preset": "balanced", "cracks": "auto", "scale": None, "roi": None, "tau": 10.0, "r_min": None,
                "eps_p": 0.01, "n_boot": 1000, "max_pixels": None, "network": "all", "scene": "auto",
                "traced": False}
    out = {}
    for k in PARAM_COLUMNS:
        v = options.get(k, defaults[k])
        if k == "max_pixels" and v is None:  # the default limit, as the CLI gives it
            from .image.load import MAX_PIXELS

            v = MAX_PIXELS
        if k in ("tau", "eps_p", "r_min") and v is not None:
            v = float(v)
        elif k in ("n_boot", "max_pixels") and v is not None:
            v = int(v)
        elif k in ("scale", "roi", "network") and v is not None:
            v = os.fspath(v) if isinstance(v, os.PathLike) else str(v)
        out[k] = _cell(v)
    return out


def _kind_of(source: str) -> str:
    return "mosaic" if is_mosaic_file(source) else "photo"


def result_row(result, *, source: str, digest: str, options: dict) -> dict:
    """The results-table row (column -> CSV text) of one :class:`~crackvision.measure.MeasureResult`.

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> from crackvision.measure import measure
    >>> row = result_row(measure(hexagon_lattice(6, 6), n_boot=0), source="hex", digest="", options={"n_boot": 0})
    >>> row["n"], row["v"], row["status"], row["n_boot"]
    ('3.0', '6.0', 'ok', '0')
    """
    flat = _flatten({k: v for k, v in result.to_dict().items() if k not in _NOT_METRICS})
    flat.update(metric_record(result.metrics))
    row = dict.fromkeys(RESULT_COLUMNS, "")
    row.update(source=source, hash=digest, kind=result.kind, status="ok", schema_version=str(SCHEMA_VERSION))
    row.update(_param_values(options))
    for k in METRIC_COLUMNS:
        if k in flat:
            row[k] = _cell(flat[k])
    return row


def _failed_row(source: str, digest: str, options: dict, message: str) -> dict:
    row = dict.fromkeys(RESULT_COLUMNS, "")
    line = " ".join(str(message).split())
    row.update(source=source, hash=digest, kind=_kind_of(source), status="failed",
               error=line if source in line else f"{source}: {line}", schema_version=str(SCHEMA_VERSION))
    row.update(_param_values(options))
    return row


def _output_stem(source: str) -> str:
    return os.path.splitext(os.path.basename(source))[0] or "image"


def measure_task(task: dict) -> dict:
    """Measure one source and return its row: the task that :func:`measure_batch` runs (in a worker or here).

    `task` holds ``source``, ``hash``, ``options`` (of :func:`crackvision.measure.measure`)
    and optionally ``outputs`` (a folder for ``<stem>.json`` and ``<stem>.geojson``),
    ``overlays`` (also ``<stem>.png``) and ``summary`` (return the readable summary).
    Every error is caught and becomes a failed row with its one-line message.

    Returns
    -------
    dict
        ``row`` (:data:`RESULT_COLUMNS`), and ``summary`` (text or None).
    """
    from .measure import format_summary, measure

    source, digest, options = task["source"], task["hash"], task["options"]
    outputs, overlays = task.get("outputs"), bool(task.get("overlays"))
    summary = None
    try:
        hint = ("the file declares more cells, nodes or array elements than fit" if is_mosaic_file(source) else
                "try --preset fast, or a smaller image (--max-pixels refuses larger ones before decoding)")
        with reading(source, memory_hint=hint):
            if not os.path.exists(source):
                raise InputFileError(f"{source}: no such file")
            result = measure(source, keep_image=overlays, **options)
            row = result_row(result, source=source, digest=digest, options=options)
            if outputs is not None:
                _write_outputs(result, Path(outputs) / _output_stem(source), tau=options.get("tau", 10.0),
                               overlay=overlays)
            if task.get("summary"):
                summary = format_summary(result)
    except CrackvisionError as exc:
        row = _failed_row(source, digest, options, str(exc))
    return {"row": row, "summary": summary}


def _write_outputs(result, stem: Path, *, tau: float, overlay: bool) -> None:
    """The JSON, GeoJSON (and overlay) of one photo, each written atomically."""
    from .io import atomic_write, mosaic_to_geojson

    with atomic_write(f"{stem}.json") as f:
        f.write(json.dumps(result.to_dict(), allow_nan=False))
    with atomic_write(f"{stem}.geojson") as f:
        f.write(json.dumps(mosaic_to_geojson(result.mosaic, frame=result.frame, tau=tau), allow_nan=False))
    if overlay and result.kind == "photo":
        from .overlay import overlay_png

        with atomic_write(f"{stem}.png", "wb") as f:
            f.write(overlay_png(result))


class ResultsTable:
    """The results CSV of a batch: read what it holds, append rows that survive a crash.

    The file starts with the header :data:`RESULT_COLUMNS`; a file with another
    header is refused (it is not a results table of this version, or not one at
    all). A last line cut short (a crash in the middle of a write) is dropped. Of
    several rows with one key (source, hash, parameters), the last one counts, at
    the place of the first: :attr:`rows` holds it alone, and :meth:`compact`
    rewrites the file so.

    Parameters
    ----------
    path : str or os.PathLike
        Created (with its header) if absent.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "results.csv")
    >>> t = ResultsTable(p)
    >>> t.append(dict.fromkeys(RESULT_COLUMNS, "x"))
    >>> len(ResultsTable(p).rows)
    1
    """

    def __init__(self, path):
        self.path = Path(path)
        self.rows: list[dict] = []
        #: Rows of the file replaced by a later row with the same key (removed by :meth:`compact`).
        self.superseded = 0
        if self.path.is_dir():
            raise InputFileError(f"{self.path}: is a folder; give --results a file name ending in .csv")
        if self.path.exists() and self.path.stat().st_size > 0:
            self._read()
        else:
            parent = self.path.parent if str(self.path.parent) else Path(".")
            if not parent.is_dir():
                raise InputFileError(f"cannot write {self.path}: the folder {parent} does not exist")
            self._write_line(_csv_line(RESULT_COLUMNS), mode="w")

    def _read(self) -> None:
        try:
            data = self.path.read_bytes()
        except OSError as exc:
            raise InputFileError(f"{self.path}: cannot be read ({exc.strerror or exc})") from None
        complete = data[:data.rfind(b"\n") + 1]
        try:
            text = complete.decode("utf-8")
        except UnicodeDecodeError:
            raise InputFileError(f"{self.path}: not a results table of crackvision measure (not UTF-8 text); "
                                 "give --results another file") from None
        rows = list(csv.reader(_io.StringIO(text)))
        self._check_version(rows)
        if not rows or tuple(rows[0]) != RESULT_COLUMNS:
            raise InputFileError(f"{self.path}: not a results table of this version of crackvision measure (its "
                                 "header differs); give --results another file, or move this one away")
        bad = [i + 2 for i, r in enumerate(rows[1:]) if len(r) != len(RESULT_COLUMNS)]
        if bad:
            raise InputFileError(f"{self.path}: line {bad[0]} has {len(rows[bad[0] - 1])} fields, not "
                                 f"{len(RESULT_COLUMNS)}; the table was edited or is corrupt")
        self.rows = []
        self._replace_rows([dict(zip(RESULT_COLUMNS, r)) for r in rows[1:]])
        self.superseded = len(rows) - 1 - len(self.rows)
        if len(complete) < len(data):  # a line cut short by a crash: drop it before appending
            with open(self.path, "r+b") as f:
                f.truncate(len(complete))
                f.flush()
                os.fsync(f.fileno())

    def _check_version(self, rows: list) -> None:
        """Refuse a results table (this table's first columns) with a row of another schema version."""
        header = rows[0] if rows else []
        if tuple(header[:3]) != RESULT_COLUMNS[:3]:
            return
        at = header.index("schema_version") if "schema_version" in header else None
        versions = {r[at] if at is not None and len(r) > at else None for r in rows[1:]} or {str(SCHEMA_VERSION)}
        for v in sorted(versions, key=str):
            check_version(self.path, v, rewrite="give --results another file, or move this one away (crackvision "
                                                "measure writes a new one)")

    def _write_line(self, line: str, *, mode: str = "a") -> None:
        with open(self.path, mode, encoding="utf-8", newline="") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())

    def keys(self) -> set:
        """The resume keys (source, hash, parameters) of the rows held."""
        return {_key(r) for r in self.rows}

    def _replace_rows(self, rows) -> None:
        """Add `rows` to :attr:`rows`, each replacing a held row with its key (in that row's place)."""
        where = {_key(r): i for i, r in enumerate(self.rows)}
        for r in rows:
            i = where.get(_key(r))
            if i is None:
                where[_key(r)] = len(self.rows)
                self.rows.append(r)
            else:
                self.rows[i] = r

    def append(self, row: dict) -> None:
        """Append one row (a whole line, flushed and fsynced); it replaces a held row with its key.

        The replaced row stays in the file, before it, until :meth:`compact`. The table stamps the row with
        its ``schema_version``.
        """
        row = {**row, "schema_version": str(SCHEMA_VERSION)}
        before = len(self.rows)
        self._write_line(_csv_line([row.get(k, "") for k in RESULT_COLUMNS]))
        self._replace_rows([{k: row.get(k, "") for k in RESULT_COLUMNS}])
        self.superseded += 1 - (len(self.rows) - before)

    def compact(self) -> None:
        """Rewrite the file with :attr:`rows` alone (atomically: the old file or the new one, never half).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> p = pathlib.Path(tempfile.mkdtemp(), "results.csv")
        >>> t = ResultsTable(p)
        >>> row = dict.fromkeys(RESULT_COLUMNS, "x")
        >>> t.append({**row, "status": "failed"}); t.append({**row, "status": "ok"})
        >>> len(p.read_text().splitlines()), [r["status"] for r in ResultsTable(p).rows], t.superseded
        (3, ['ok'], 1)
        >>> t.compact(); len(p.read_text().splitlines()), t.superseded
        (2, 0)
        """
        from .io import atomic_write

        with atomic_write(self.path, encoding="utf-8", newline="") as f:
            f.write(_csv_line(RESULT_COLUMNS))
            for r in self.rows:
                f.write(_csv_line([r[k] for k in RESULT_COLUMNS]))
            f.flush()
            os.fsync(f.fileno())
        self.superseded = 0


def _csv_line(values) -> str:
    buf = _io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def _key(row: dict) -> tuple:
    return (row["source"], row["hash"]) + tuple(row[k] for k in PARAM_COLUMNS)


@dataclass
class BatchResult:
    """What :func:`measure_batch` did.

    Attributes
    ----------
    rows : list of dict
        One row per source (:data:`RESULT_COLUMNS`, CSV text), in the order of the
        sources; a skipped source's row is the one already in the table.
    measured, skipped, failed : int
        Sources measured now, skipped (a row held already), and failed (now or before).
    retried : int
        Sources measured now because their held row was a failure (`retry_failed`).
    skipped_failed : int
        Skipped sources whose held row is a failure (without `retry_failed`).
    other_parameters : int
        Rows of the table measured with other parameters (kept as they are).
    summaries : list of str
        The readable summary of each source measured now (when asked).
    where : str
        Where the tasks ran (:class:`crackvision.engine.EngineStats`).
    seconds : float
        Wall time of the tasks (from the first submission to the last result).
    cpu_seconds : float
        CPU time of the process(es) that ran the tasks over `seconds`
        (:class:`crackvision.engine.EngineStats`).
    worker_peak : dict
        Peak resident memory (bytes) of each worker (or of this process).
    """

    rows: list
    measured: int = 0
    retried: int = 0
    skipped: int = 0
    skipped_failed: int = 0
    failed: int = 0
    other_parameters: int = 0
    summaries: list = field(default_factory=list)
    where: str = "this process"
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    worker_peak: dict = field(default_factory=dict)


def measure_batch(sources, *, results=None, outputs=None, overlays: bool = False, retry_failed: bool = False,
                  jobs: int | None = None, scheduler: str | None = None, progress=None, summaries: bool = False,
                  **options) -> BatchResult:
    """Measure every source, one row each, appending the rows to a results table as they finish.

    Parameters
    ----------
    sources : iterable of str or os.PathLike
        Photos, mosaic files, folders and globs (:func:`expand_sources`).
    results : str or os.PathLike, optional
        The results CSV (:class:`ResultsTable`): sources already in it with the same
        hash and parameters are skipped; new rows are appended as they finish.
    retry_failed : bool
        Measure again the sources whose row in `results` (same hash and
        parameters) is a failure; the new row replaces it. Without it they are
        skipped like the others.
    outputs : str or os.PathLike, optional
        A folder (created if absent) for each source's ``<stem>.json`` and
        ``<stem>.geojson`` (and ``<stem>.png`` with `overlays`).
    overlays : bool
        Also write the overlay PNG of each photo into `outputs`.
    jobs, scheduler
        Where the tasks run (:func:`crackvision.engine.run_tasks`): this process
        by default, a LocalCluster of `jobs` workers, or an existing scheduler.
    progress : callable, optional
        ``progress(done, total, source)`` after each source (skipped ones counted).
    summaries : bool
        Keep the readable summary (:func:`crackvision.measure.format_summary`) of each.
    **options
        Of :func:`crackvision.measure.measure` (preset, cracks, scale, roi, tau,
        r_min, eps_p, n_boot, max_pixels, network, scene, traced), checked first.

    Returns
    -------
    BatchResult

    Raises
    ------
    ParameterError, InputFileError
        Bad options, a results file that is not a results table, sources with the
        same file name when `outputs` is given, `retry_failed` without `results`,
        before any work.

    Examples
    --------
    >>> import tempfile, os
    >>> from crackvision.io import write_mosaic
    >>> from crackvision.synth import hexagon_lattice
    >>> d = tempfile.mkdtemp()
    >>> _ = write_mosaic(hexagon_lattice(5, 5), os.path.join(d, "hex.geojson"))
    >>> b = measure_batch([os.path.join(d, "hex.geojson"), os.path.join(d, "gone.png")],
    ...                   results=os.path.join(d, "results.csv"), n_boot=0)
    >>> [(r["status"], r["n"]) for r in b.rows], b.failed
    ([('ok', '3.0'), ('failed', '')], 1)
    >>> measure_batch([os.path.join(d, "hex.geojson")], results=os.path.join(d, "results.csv"), n_boot=0).skipped
    1
    >>> again = measure_batch([os.path.join(d, "gone.png")], results=os.path.join(d, "results.csv"), n_boot=0,
    ...                       retry_failed=True)  # measured again (still missing), its row replaced
    >>> import pathlib
    >>> again.retried, again.failed, len(pathlib.Path(d, "results.csv").read_text().splitlines())
    (1, 1, 3)
    """
    from .engine import EngineStats, run_tasks

    _check_batch(options, jobs=jobs, scheduler=scheduler, retry_failed=retry_failed, results=results)
    names = expand_sources(sources)
    if outputs is not None:
        _prepare_outputs(names, outputs)
    plan = _Plan(names, ResultsTable(results) if results is not None else None, _param_values(options),
                 retry_failed=retry_failed, progress=progress)
    tasks = [{"source": names[i], "hash": plan.digests[i], "options": dict(options),
              "outputs": None if outputs is None else os.fspath(outputs), "overlays": overlays,
              "summary": summaries} for i in plan.todo]

    def on_killed(k: int, reason: str) -> None:
        task = tasks[k]
        plan.on_result(k, {"row": _failed_row(task["source"], task["hash"], options, reason), "summary": None})

    try:
        stats = run_tasks(measure_task, tasks, on_result=plan.on_result, on_killed=on_killed, jobs=jobs,
                          scheduler=scheduler, preload=_TASK_MODULES, stats=EngineStats())
    finally:  # the replaced failures out of the file (also when interrupted: the rows written are kept)
        if plan.table is not None and plan.table.superseded:
            plan.table.compact()
    return plan.finish(stats)


def _check_batch(options: dict, *, jobs, scheduler, retry_failed: bool, results) -> None:
    """The options of :func:`measure_batch`, checked before any work."""
    from .engine import check_engine

    unknown = set(options) - set(PARAM_COLUMNS)
    if unknown:
        raise ParameterError(f"measure_batch: unknown option(s) {', '.join(sorted(unknown))}; the options are "
                             f"{', '.join(PARAM_COLUMNS)}")
    check_options(**{k: v for k, v in options.items() if k not in ("roi", "traced")})
    check_engine(jobs=jobs, scheduler=scheduler)
    if retry_failed and results is None:
        raise ParameterError("retry_failed (--retry-failed) measures again the failed rows of a results table: "
                             "give results (--results FILE.csv)")


def _prepare_outputs(names: list, outputs) -> None:
    """Refuse two sources that would write the same outputs; create the outputs folder."""
    stems: dict[str, str] = {}
    for s in names:
        other = stems.setdefault(_output_stem(s), s)
        if other != s:
            raise ParameterError(f"{other} and {s} would write the same outputs ({_output_stem(s)}.*) into "
                                 f"{outputs}; measure them in separate batches or rename one")
    try:
        Path(outputs).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(f"cannot write {outputs}: {exc.strerror or exc}") from None


class _Plan:
    """A batch under way: which sources the table holds already, which to measure, and the rows as they come."""

    def __init__(self, names: list, table: ResultsTable | None, params: dict, *, retry_failed: bool, progress):
        self.names, self.table, self.progress = names, table, progress
        self.digests = [content_hash(s) for s in names]
        self.batch = BatchResult(rows=[None] * len(names))
        self.summaries: dict[int, str] = {}
        held = {_key(r): r for r in table.rows} if table is not None else {}
        ours = tuple(params[k] for k in PARAM_COLUMNS)
        if table is not None:
            self.batch.other_parameters = sum(1 for r in table.rows if tuple(r[k] for k in PARAM_COLUMNS) != ours)
        self.todo = []
        for i, (s, h) in enumerate(zip(names, self.digests)):
            row = held.get((s, h) + ours)
            if row is not None and not (retry_failed and row["status"] != "ok"):
                self.batch.rows[i] = row
                self.batch.skipped += 1
                self.batch.skipped_failed += row["status"] != "ok"
            else:
                self.batch.retried += row is not None
                self.todo.append(i)
        self.done = self.batch.skipped
        if progress is not None and self.done:
            progress(self.done, len(names), "")

    def on_result(self, k: int, out: dict) -> None:
        """Task `k` finished with `out` (its row, its summary): append the row, report progress."""
        i = self.todo[k]
        row = out["row"]
        if self.table is not None:
            self.table.append(row)
        self.batch.rows[i] = row
        self.batch.measured += 1
        if out.get("summary") is not None:
            self.summaries[i] = out["summary"]
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, len(self.names), self.names[i])

    def finish(self, stats) -> BatchResult:
        """The batch's result, with where and how long the tasks ran."""
        batch = self.batch
        batch.where, batch.seconds, batch.cpu_seconds = stats.where, stats.seconds, stats.cpu_seconds
        batch.worker_peak = dict(stats.worker_peak_rss)
        batch.failed = sum(1 for r in batch.rows if r["status"] != "ok")
        batch.summaries = [self.summaries[i] for i in sorted(self.summaries)]
        return batch
