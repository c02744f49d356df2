"""The ``crackvision`` command line: a thin layer over the library.

Each command parses its options, calls one library function and writes the
result. :func:`main` is the one error boundary of every command: errors of the
package's own types, and anything else that escapes, become one line on stderr
and an exit code, never a traceback; warnings of the libraries used are dropped
when the command fails and shown as one line each when it succeeds.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from pathlib import Path

from .errors import CrackvisionError, UsageError, reading

# Exit codes: 0 success; 1 bad input or parameters (a CrackvisionError), or some of several photos could not be
# measured (the others are printed and written); 2 usage errors: an unknown option, a missing argument, a
# command line that contradicts itself (an output onto an input, a UsageError).
EXIT_BAD_INPUT = 1
EXIT_USAGE = 2
# simulate refuses a run estimated above these unless raised (--max-minutes, --max-memory)
DEFAULT_MAX_MINUTES = 30.0
DEFAULT_MAX_MEMORY_GB = 8.0


class _Progress:
    """A one-line progress bar on stderr (``label [#####.....] k/total  text``); silent when disabled.

    Commands enable it only when stderr is a terminal, and not when JSON goes to a pipe.
    """

    WIDTH = 24

    def __init__(self, label: str, total: int, *, enabled: bool):
        self.label, self.total, self.enabled = label, max(int(total), 1), enabled
        self._len = 0

    def update(self, done: int, text: str = "") -> None:
        if not self.enabled:
            return
        filled = int(round(self.WIDTH * min(done, self.total) / self.total))
        line = f"{self.label} [{'#' * filled}{'.' * (self.WIDTH - filled)}] {done}/{self.total}  {text}"
        print("\r" + line.ljust(self._len), end="", file=sys.stderr, flush=True)
        self._len = len(line)

    def close(self) -> None:
        if self.enabled and self._len:
            print("\r" + " " * self._len + "\r", end="", file=sys.stderr, flush=True)
            self._len = 0


def _refuse_outputs_onto_inputs(outputs, inputs) -> None:
    """Refuse, before any work, an output that is one of the inputs, a folder holding one, or inside an input folder.

    `outputs` are (option, path) pairs, `inputs` (option, path) pairs (option "" for the
    command's positional files). Paths are compared resolved (``os.path.realpath``:
    ``./p.png``, ``../x/p.png`` and symlinks followed), and as the same file on disk
    (hard links). An input folder (a run directory) is read as a whole, so nothing
    may be written into it. Raises a UsageError naming both.
    """
    def inside(path: str, folder: str) -> bool:
        return path.startswith(folder.rstrip(os.sep) + os.sep)

    for out_option, out in outputs:
        out_real = os.path.realpath(out)
        for in_option, src in inputs:
            src_real = os.path.realpath(src)
            same = src_real == out_real or inside(src_real, out_real)
            if not same and os.path.exists(src) and os.path.exists(out):
                try:
                    same = os.path.samefile(src, out)
                except OSError:
                    same = False
            what = f"the input {in_option} {src}" if in_option else f"the input {src}"
            if same:
                raise UsageError(f"{out_option} {out} is {what}: writing it would destroy the input; "
                                 f"give {out_option} another name")
            if os.path.isdir(src_real) and inside(out_real, src_real):
                raise UsageError(f"{out_option} {out} is inside {what}, a folder that is read: writing into it "
                                 f"would change the input; give {out_option} a path outside it")


def _check_outputs(paths, suffixes: dict[str, tuple[str, ...]], *, inputs=()) -> None:
    """Refuse output files that cannot be written, before any work is done.

    `paths` are (option, path) pairs; `suffixes` gives the allowed file endings per option;
    `inputs` are the (option, path) pairs of the files read. A target that is an input is
    a UsageError (:func:`_refuse_outputs_onto_inputs`); one that is a folder, in a folder
    that does not exist, with an unknown ending, or named twice, is a ParameterError
    naming the option.
    """
    from .errors import ParameterError

    _refuse_outputs_onto_inputs(paths, inputs)
    seen: dict[str, str] = {}
    for option, path in paths:
        path = Path(path)
        if path.is_dir():
            raise ParameterError(f"{option} {path}: is a folder; give a file name")
        allowed = suffixes.get(option)
        if allowed and path.suffix.lower() not in allowed:
            raise ParameterError(f"{option} {path}: use a file ending in {', '.join(allowed)}")
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise ParameterError(f"{option} {path}: the folder {parent} does not exist")
        key = str(path.resolve())
        if key in seen:
            raise ParameterError(f"{option} {path} would be written twice ({seen[key]}); photos with the same "
                                 "name need separate runs or different output names")
        seen[key] = option


def _memory_hint(source) -> str:
    """What to try when measuring `source` runs out of memory."""
    from .measure import is_mosaic_file

    if is_mosaic_file(source):
        return "the file declares more cells, nodes or array elements than fit (is it corrupt, or crafted?)"
    return "try --preset fast, or a smaller image (--max-pixels refuses larger ones before decoding)"


def _show_progress(json_out: bool = False, quiet: bool = False) -> bool:
    return not quiet and sys.stderr.isatty() and not (json_out and not sys.stdout.isatty())


def simulate(*, out: Path, a: float, b: float, N: int, kappa: float, seeds: int, size: float,
             rng_seed: int | None, tol: float | None, max_cycles: int, from_file: Path | None, snapshot_every: int,
             animate: bool, tau: float, gamma: float, eta: float, hausdorff: bool, metrics_every: int,
             hausdorff_every: int, quiet: bool, max_minutes: float = DEFAULT_MAX_MINUTES,
             max_memory: float = DEFAULT_MAX_MEMORY_GB, ensemble: int | None = None, jobs: int | None = None,
             scheduler: str | None = None, stop: str = "residual", fixed_topology: bool = False,
             directions: str = "uniform") -> int | None:
    """Run the wetting-drying spring model and write a run directory.

    Starts from a Gilbert tessellation, or --from a mosaic file or a photo.

    --ensemble K runs K seeds (--rng-seed, +1, ...), and comma-separated values of
    --a, --b, --N, --kappa sweep them: one run directory per member under
    OUT/members, and OUT/summary.csv, OUT/bands.png with the per-cycle mean, sd and
    quantile bands; the same command again runs only the missing members. --jobs N
    runs them on a Dask LocalCluster, --scheduler on an existing cluster
    (docs/scale-out.md). With --from, the members start from that mosaic and
    differ only by the sweep (--ensemble K > 1 is refused: identical members).

    Writes trajectory.csv, run.json, nodes.npz (the node positions of every recorded cycle),
    initial.geojson, final.geojson and plots (docs/simulation.md).

    Every row of the trajectory has the maturity time T (cycles times the
    dimensionless gain of one cycle): runs with other a, b, N, kappa are compared at
    equal T. A cell that a cycle would turn inside out is removed by a T2 event
    (its nodes merge) and the run goes on; --fixed-topology stops instead.

    Before any cycle the run's time and memory are estimated (all --max-cycles counted);
    a run estimated above --max-minutes or --max-memory is refused (docs/bad-input.md).
    """
    from sim.ensemble import load_initial
    from sim.output import check_run_directory, write_run
    from sim.run import estimate_work, run_simulation
    from sim.springs import InstabilityError

    from .errors import ParameterError

    for option, value in (("--max-minutes", max_minutes), ("--max-memory", max_memory)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"{option} must be a positive number, got {value:g}")
    swept = {k: v for k, v in (("a", a), ("b", b), ("N", N), ("kappa", kappa)) if isinstance(v, list) and len(v) > 1}
    a, b, N, kappa = (v[0] if isinstance(v, list) else v for v in (a, b, N, kappa))
    if ensemble is not None or swept or jobs is not None or scheduler is not None:
        return _simulate_ensemble(out=out, ensemble=1 if ensemble is None else ensemble, sweep=swept,
                                  from_file=from_file, animate=animate, quiet=quiet, jobs=jobs, scheduler=scheduler,
                                  rng_seed=rng_seed, max_minutes=max_minutes, max_memory=max_memory,
                                  options=dict(a=a, b=b, N=N, kappa=kappa, n_seeds=seeds, size=size,
                                               directions=directions, stop=stop, tol=tol,
                                               max_cycles=max_cycles, fixed_topology=fixed_topology, tau=tau,
                                               gamma=gamma, eta=eta,
                                               hausdorff=hausdorff, metrics_every=metrics_every,
                                               hausdorff_every=hausdorff_every,
                                               snapshot_every=snapshot_every or (1 if animate else 0)))

    if from_file is not None:
        _refuse_outputs_onto_inputs([("--out", out)], [("--from", from_file)])
    check_run_directory(out)
    initial, source, frame = load_initial(from_file, with_frame=True) if from_file is not None else \
        (None, None, "cartesian")
    work = estimate_work(initial, n_seeds=seeds, size=size, max_cycles=max_cycles, metrics=True, hausdorff=hausdorff,
                         metrics_every=metrics_every, hausdorff_every=hausdorff_every,
                         snapshot_every=snapshot_every or (1 if animate else 0))
    _refuse_above_limits(work, max_minutes=max_minutes, max_memory=max_memory)
    show = _show_progress(quiet=quiet)
    if show and work.seconds > 60:
        print(f"crackvision simulate: {work.describe()} (estimated)", file=sys.stderr)
    bar = _Progress("crackvision simulate", max_cycles, enabled=show)

    from sim.run import DEFAULT_TOL

    limit = DEFAULT_TOL[stop] if tol is None and stop in DEFAULT_TOL else tol
    what = "residual" if stop == "residual" else "change"

    def progress(cycle: int, disp: float, residual: float) -> None:
        bar.update(cycle, f"max displacement {disp:.3e}  {what} {residual:.3e} (stop at <= {limit:g})")

    opts = dict(a=a, b=b, N=N, kappa=kappa, n_seeds=seeds, size=size, rng=rng_seed, directions=directions,
                stop=stop, tol=tol, max_cycles=max_cycles, fixed_topology=fixed_topology, tau=tau, gamma=gamma,
                eta=eta, hausdorff=hausdorff, metrics_every=metrics_every,
                hausdorff_every=hausdorff_every,
                snapshot_every=snapshot_every or (1 if animate else 0), callback=progress if show else None,
                source=source, frame=frame)
    try:
        result = run_simulation(initial, **opts)
    except InstabilityError as exc:
        bar.close()
        partial = getattr(exc, "result", None)
        if partial is None:
            raise
        write_run(partial, out, animate=animate)
        raise InstabilityError(f"{exc}; the run up to cycle {partial.n_cycles} was written to {out}") from None
    bar.close()
    write_run(result, out, animate=animate)
    t = result.trajectory
    for w in result.warnings:
        print(f"crackvision: warning: {w}", file=sys.stderr)
    how = f"converged after {result.n_cycles} cycles (T = {t['T'][-1]:.3g})" if result.converged else \
        f"not converged after {result.n_cycles} cycles (max_cycles, T = {t['T'][-1]:.3g})"
    if result.events:
        how += f", {len(result.events)} T2 event(s)"
    print(f"{how}: lambda {t['lambda'][0]:.3f} -> {t['lambda'][-1]:.3f}, n {t['n'][0]:.2f} -> {t['n'][-1]:.2f}, "
          f"v {t['v'][0]:.2f} -> {t['v'][-1]:.2f}; wrote {out}")


def _refuse_above_limits(work, *, max_minutes: float, max_memory: float) -> None:
    """Raise WorkLimitError if the estimated `work` of one run is above --max-minutes or --max-memory."""
    from .errors import WorkLimitError

    over = [f"{option} {limit:g}" for option, limit, need in (("--max-minutes", max_minutes, work.seconds / 60),
                                                              ("--max-memory", max_memory, work.bytes / 1e9))
            if need > limit]
    if over:
        raise WorkLimitError(f"refused before starting: {work.describe()} (at the rates of docs/performance.md), "
                             f"above {' and '.join(over)}; lower --max-cycles or --seeds, record fewer metrics "
                             "(--metrics-every, --hausdorff-every, --no-hausdorff), or raise "
                             f"{' and '.join(o.split()[0] for o in over)}")


def measure(*, photos: list[Path], json_out: bool, geojson: Path | None, csv_out: Path | None,
            overlay: Path | None, preset: str, cracks: str, scale: str | None, roi: Path | None, tau: float,
            r_min: float | None, eps_p: float, n_boot: int, max_pixels: int, network: str = "all",
            scene: str = "auto", traced: bool = False, results: Path | None = None, outputs: Path | None = None,
            overlays: bool = False, retry_failed: bool = False, jobs: int | None = None,
            scheduler: str | None = None, geojson_nodes: Path | None = None,
            geojson_edges: Path | None = None) -> int:
    """Measure the polygonal crack mosaic of photos (or hand-traced GeoJSON cells).

    Folders (their photos) and globs ('tiles/*.png', quoted) are expanded.
    A photo that cannot be measured is one line on stderr; the others are still
    printed and written, and the exit code is 1.

    A batch (--results, --outputs, --jobs or --scheduler) writes one row per photo
    to --results as each finishes, skips the photos already there with the same
    content hash and parameters (re-run the command to resume; --retry-failed
    measures the failed ones again), and runs on a LocalCluster of --jobs worker
    processes or an existing Dask cluster (docs/scale-out.md).
    """
    import importlib
    import json as _json

    from .batch import expand_sources
    from .io import atomic_write

    _m = importlib.import_module("crackvision.measure")  # the module (the package's `measure` is the function)

    _m.check_options(preset=preset, cracks=cracks, scale=scale, tau=tau, r_min=r_min, eps_p=eps_p, n_boot=n_boot,
                     max_pixels=max_pixels, network=network, scene=scene)
    patterns = photos
    photos = [Path(s) for s in expand_sources(patterns)]
    if (results is not None or outputs is not None or overlays or retry_failed or jobs is not None
            or scheduler is not None):
        return _measure_batch(patterns, photos, json_out=json_out, csv_out=csv_out,
                              geojson={"--geojson": geojson, "--geojson-nodes": geojson_nodes,
                                       "--geojson-edges": geojson_edges},
                              overlay=overlay, results=results, outputs=outputs, overlays=overlays,
                              retry_failed=retry_failed, jobs=jobs, scheduler=scheduler, roi=roi,
                              options=dict(preset=preset, cracks=cracks, scale=scale, roi=roi, tau=tau, r_min=r_min,
                                           eps_p=eps_p, n_boot=n_boot, max_pixels=max_pixels, network=network,
                                           scene=scene, traced=traced))
    several = len(photos) > 1
    layers = [(option, layer, template) for option, layer, template in (
        ("--geojson", "cells", geojson), ("--geojson-nodes", "nodes", geojson_nodes),
        ("--geojson-edges", "edges", geojson_edges)) if template is not None]
    targets = [(option, _m.output_path(template, str(p), several)) for option, _, template in layers for p in photos]
    targets += [("--overlay", _m.output_path(overlay, str(p), several)) for p in photos if overlay is not None]
    targets += [("--csv", csv_out)] if csv_out is not None else []
    inputs = [("", p) for p in photos] + ([("--roi", roi)] if roi is not None else [])
    geojson_suffixes = (".geojson", ".json")
    _check_outputs(targets, {"--geojson": geojson_suffixes, "--geojson-nodes": geojson_suffixes,
                             "--geojson-edges": geojson_suffixes, "--overlay": (".png",), "--csv": (".csv",)},
                   inputs=inputs)
    bar = _Progress("crackvision measure", len(photos), enabled=_show_progress(json_out))
    results, failed = [], 0
    for k, photo in enumerate(photos):
        bar.update(k, f"{photo.name} ...")
        try:
            with reading(photo, memory_hint=_memory_hint(photo)):
                results.append(_m.measure(photo, preset=preset, cracks=cracks, scale=scale, roi=roi, tau=tau,
                                          r_min=r_min, eps_p=eps_p, n_boot=n_boot, max_pixels=max_pixels,
                                          network=network, scene=scene, traced=traced,
                                          keep_image=overlay is not None))
        except CrackvisionError as exc:
            bar.close()
            if not several:
                raise
            failed += 1
            message = str(exc)
            _report(message if str(photo) in message else f"{photo}: {message}")
    bar.close()
    # the photos measured: render every output in memory, then write each atomically
    outputs: list[tuple[str, str, object]] = []
    for r in results:
        for _, layer, template in layers:
            outputs.append((_m.output_path(template, r.source, several), "w",
                            _json.dumps(r.geojson(layer), allow_nan=False)))
        if overlay is not None:
            from .overlay import overlay_png

            outputs.append((_m.output_path(overlay, r.source, several), "wb", overlay_png(r)))
    if csv_out is not None and results:
        outputs.append((str(csv_out), "w", _m.cells_csv_text(results, tau=tau)))
    for path, mode, data in outputs:
        with atomic_write(path, mode) as fh:
            fh.write(data)
    if results and json_out:
        data = [r.to_dict() for r in results]
        print(_json.dumps(data if several else data[0], allow_nan=False))
    elif results:
        print("\n\n".join(_m.format_summary(r) for r in results))
    return EXIT_BAD_INPUT if failed else 0


def _simulate_ensemble(*, out, ensemble, sweep, from_file, animate, quiet, jobs, scheduler, rng_seed, max_minutes,
                       max_memory, options) -> int:
    """`crackvision simulate` of an ensemble or a sweep (sim.ensemble.run_ensemble).

    The work limit: each member's estimate (sim.run.estimate_work) against --max-memory (a worker holds one
    member at a time), and the members' minutes in rounds of as many members as there are workers (--jobs, or
    the workers the scheduler reports now) against --max-minutes; a scheduler with no worker yet (a cluster
    that scales up) gets the per-member check alone.
    """
    import time

    from sim.ensemble import ensemble_members, load_initial, run_ensemble
    from sim.run import estimate_work

    from .engine import check_engine, scheduler_workers
    from .errors import WorkLimitError

    check_engine(jobs=jobs, scheduler=scheduler)
    if from_file is not None:
        _refuse_outputs_onto_inputs([("--out", out)], [("--from", from_file)])
    options = {k: v for k, v in options.items() if k not in sweep}
    members = ensemble_members(ensemble=ensemble, sweep=sweep, rng_seed=0 if rng_seed is None else rng_seed,
                               seeded=from_file is None)
    initial = load_initial(from_file)[0] if from_file is not None else None
    work = estimate_work(initial, n_seeds=options["n_seeds"], size=options["size"], max_cycles=options["max_cycles"],
                         hausdorff=options["hausdorff"], metrics_every=options["metrics_every"],
                         hausdorff_every=options["hausdorff_every"], snapshot_every=options["snapshot_every"])
    workers = jobs or (scheduler_workers(scheduler) if scheduler is not None else 1)
    rounds = math.ceil(len(members) / workers) if workers else 1
    minutes = work.seconds * rounds / 60
    over = [f"{o} {lim:g}" for o, lim, need in (("--max-minutes", max_minutes, minutes),
                                                ("--max-memory", max_memory, work.bytes / 1e9)) if need > lim]
    if over:
        where = (f"on {workers} worker(s): up to about {minutes:.0f} min" if workers else
                 f"each up to about {minutes:.0f} min (the scheduler has no worker yet: each member counted alone)")
        raise WorkLimitError(f"refused before starting: {len(members)} runs of {work.describe()} {where} (at the "
                             f"rates of docs/performance.md), above {' and '.join(over)}; lower --max-cycles, "
                             "--seeds or --ensemble, use more workers, or raise "
                             f"{' and '.join(o.split()[0] for o in over)}")
    bar = _Progress("crackvision simulate", len(members), enabled=_show_progress(quiet=quiet))
    start = time.perf_counter()

    def progress(done: int, total: int, name: str) -> None:
        rate = done / (time.perf_counter() - start)
        bar.update(done, f"{rate * 60:.1f} runs/min  ETA {_duration((total - done) / rate) if rate else '?'}  {name}")

    try:
        result = run_ensemble(out, ensemble=ensemble, sweep=sweep, rng_seed=rng_seed, initial=from_file, jobs=jobs,
                              scheduler=scheduler, animate=animate, progress=progress, **options)
    finally:
        bar.close()
    for m in result.members:
        if m.get("error"):
            _report(f"{out}/members/{m['name']}: {m['error']}")
    for group, entry in result.summary.items():
        lam, mean, sd = entry["count"]["lambda"], entry["mean"]["lambda"], entry["sd"]["lambda"]
        runs = [m for m in result.members if m["group"] == group]
        conv = sum(1 for m in runs if m.get("status") == "converged")
        print(f"{group}: {len(runs)} runs ({conv} converged), lambda {mean[0]:.3f} -> {mean[-1]:.3f} "
              f"(sd {sd[-1]:.3f} at cycle {int(entry['cycle'][-1])}, {int(lam[-1])} runs)")
    print(f"{result.ran} runs, {result.skipped} already done ({result.where}, {result.seconds:.1f} s); wrote {out}")
    return EXIT_BAD_INPUT if result.failed else 0


def _typed(text: str):
    """A results-table cell as a JSON value: numbers, true/false, empty as None, else the text."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _measure_batch(patterns, photos, *, json_out, geojson, csv_out, overlay, results, outputs, overlays,
                   retry_failed, jobs, scheduler, roi, options) -> int:
    """`crackvision measure` as a batch: rows to --results, outputs to --outputs, on a Dask cluster if asked."""
    import json as _json
    import time

    from .batch import measure_batch
    from .engine import check_engine
    from .errors import ParameterError

    single = [o for o, v in (*geojson.items(), ("--overlay", overlay), ("--csv", csv_out)) if v is not None]
    if single:
        raise ParameterError(f"{', '.join(single)} write(s) files for a few photos; in a batch (--results, --outputs, "
                             "--jobs, --scheduler) give --outputs DIR (per photo .json and .geojson, and .png with "
                             "--overlays)")
    if overlays and outputs is None:
        raise ParameterError("--overlays writes the overlay of each photo into the --outputs folder: give --outputs DIR")
    if retry_failed and results is None:
        raise ParameterError("--retry-failed measures again the photos whose row in --results is a failure: give "
                             "--results FILE.csv")
    check_engine(jobs=jobs, scheduler=scheduler)
    if results is not None:
        _check_outputs([("--results", results)], {"--results": (".csv",)}, inputs=[("", p) for p in photos])
    inputs = [("", p) for p in patterns if os.path.isdir(p)] + [("", p) for p in photos]
    inputs += [("--roi", roi)] if roi is not None else []
    outs = [("--results", results)] if results is not None else []
    outs += [("--outputs", outputs)] if outputs is not None else []
    _refuse_outputs_onto_inputs(outs, inputs)
    if outputs is not None and Path(outputs).exists() and not Path(outputs).is_dir():
        raise ParameterError(f"--outputs {outputs}: is a file; give a folder (created if absent)")
    bar = _Progress("crackvision measure", len(photos), enabled=_show_progress(json_out))
    start, first = time.perf_counter(), [None]

    def progress(done: int, total: int, source: str) -> None:
        now = time.perf_counter()
        if first[0] is None:
            first[0] = (done, now)
        k0, t0 = first[0]
        rate = (done - k0) / (now - start) if now > start and done > k0 else 0.0
        eta = f"ETA {_duration((total - done) / rate)}" if rate > 0 else "ETA ?"
        bar.update(done, f"{rate * 60:.1f}/min  {eta}  {Path(source).name if source else ''}")

    try:
        batch = measure_batch([str(p) for p in patterns], results=results, outputs=outputs, overlays=overlays,
                              retry_failed=retry_failed, jobs=jobs, scheduler=scheduler, progress=progress, **options)
    finally:
        bar.close()
    for r in batch.rows:
        if r["status"] != "ok":
            _report(r["error"])
    notes = []
    if batch.retried:
        notes.append(f"{batch.retried} failed before and measured again, their rows replaced")
    if batch.skipped:
        stale = batch.skipped_failed
        notes.append(f"skipped: already in {results} with the same content and parameters"
                     + (f" ({stale} of them failed rows: --retry-failed measures them again)" if stale else ""))
    if batch.other_parameters:
        notes.append(f"{results} also holds {batch.other_parameters} rows measured with other parameters, kept")
    if json_out:
        print(_json.dumps([{k: _typed(v) for k, v in r.items()} for r in batch.rows], allow_nan=False))
    else:
        for r in batch.rows:
            if r["status"] == "ok":
                conf = r["confidence.confidence"]
                print(f"{r['source']}  ok  n {r['n'] or 'n/a'}  v {r['v'] or 'n/a'}  D {r['D'] or 'n/a'}  "
                      f"lambda {r['lambda'] or 'n/a'}  cells {r['cells']}" + (f"  confidence {conf}" if conf else ""))
            else:
                print(f"{r['source']}  failed  {r['error']}")
    wrote = [str(x) for x in (results, outputs) if x is not None]
    print(f"crackvision measure: {batch.measured} measured, {batch.skipped} skipped, {batch.failed} failed "
          f"({batch.where}, {batch.seconds:.1f} s)" + (f"; wrote {', '.join(wrote)}" if wrote else "")
          + (f"; {'; '.join(notes)}" if notes else ""), file=sys.stderr)
    return EXIT_BAD_INPUT if batch.failed else 0


def _duration(seconds: float) -> str:
    seconds = max(0.0, float(seconds))
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def compare(*, sources: list[Path], json_out: bool, plot: Path | None, preset: str, cracks: str,
            scale: str | None, tau: float, n_boot: int, systematics: bool) -> None:
    """Place photos on simulated trajectories or ensembles (maturity time T), and compare photos or runs with each other."""
    import json as _json

    from .compare import compare as compare_sources
    from .measure import check_options

    check_options(preset=preset, cracks=cracks, scale=scale, tau=tau, n_boot=n_boot)
    if plot is not None:
        _check_outputs([("--plot", plot)], {"--plot": (".png", ".pdf", ".svg")}, inputs=[("", s) for s in sources])
    bar = _Progress("crackvision compare", len(sources), enabled=_show_progress(json_out))
    try:
        result = compare_sources(*sources, measure_kwargs={"preset": preset, "cracks": cracks, "scale": scale,
                                                           "tau": tau, "n_boot": n_boot},
                                 systematics=systematics, progress=lambda k, name: bar.update(k, f"{Path(name).name} ..."))
    finally:
        bar.close()
    if plot is not None:
        from .plots import figure_comparison, save_figure

        save_figure(figure_comparison(result), plot)
    if json_out:
        print(_json.dumps(result.to_dict(), allow_nan=False))
    else:
        print(result.format())


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors as one line on stderr (exit code 2), never the usage block.

    A command's options may come between its files (``measure a.jpg --n-boot 0 b.jpg``).
    """

    _intermixing = False

    def parse_known_args(self, args=None, namespace=None):
        if self._subparsers is None and not self._intermixing:
            self._intermixing = True
            try:
                return self.parse_known_intermixed_args(args, namespace)
            finally:
                self._intermixing = False
        return super().parse_known_args(args, namespace)

    def error(self, message: str):
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _values(kind):
    """An argparse type: one value, or a comma-separated list of values (a sweep)."""
    def parse(text: str):
        parts = [t.strip() for t in str(text).split(",")]
        try:
            values = [kind(t) for t in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid {kind.__name__} value(s): {text!r}") from None
        return values if len(values) > 1 else values[0]

    parse.__name__ = kind.__name__
    return parse


def _engine_options(arg) -> None:
    arg("--jobs", type=int, default=None, metavar="N", help="Run on a Dask LocalCluster of N worker processes on "
        "this machine (pip install 'crackvision[dask]').")
    arg("--scheduler", default=None, metavar="ADDRESS", help="Run on an existing Dask cluster, e.g. "
        "tcp://10.0.0.5:8786 (docs/scale-out.md).")


def _parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The command line and its commands' parsers: one per library entry point (argparse: nothing to import).

    Length: one declaration per option of every command, in the order ``--help``
    shows them; split into pieces, the options of one command would be scattered.
    """
    p = _Parser(prog="crackvision", description="Measure, simulate and compare polygonal crack mosaics.",
                allow_abbrev=False)
    from . import __version__

    p.add_argument("--version", action="version", version=f"crackvision {__version__}")
    commands = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subs: dict[str, argparse.ArgumentParser] = {}

    def command(func, help_text):
        doc = func.__doc__ or ""
        sub = commands.add_parser(func.__name__, help=help_text, description=doc.strip().replace("\n    ", "\n"),
                                  formatter_class=argparse.RawDescriptionHelpFormatter, allow_abbrev=False)
        sub.set_defaults(func=func)
        subs[func.__name__] = sub
        return sub.add_argument

    arg = command(simulate, "Run the wetting-drying spring model and write a run directory.")
    arg("--out", type=Path, required=True, metavar="DIR", help="Run directory to create (must not exist, or be empty).")
    arg("--a", type=_values(float), default=0.05, help="Shrinkage amplitude a (0 < a < b); several "
        "comma-separated values sweep it. Default 0.05.")
    arg("--b", type=_values(float), default=1.2, help="Decay base b of the drying steps (b > 1); a list sweeps it. "
        "Default 1.2.")
    arg("--N", type=_values(int), default=25, help="Drying steps per cycle (N >= 1); a list sweeps it. Default 25.")
    arg("--kappa", type=_values(float), default=1.0, help="Spring constant kappa (> 0); a list sweeps it. Default 1. "
        "It must be below the stable bound (2.569 at the default a, b, N for T/Y junctions, 1.927 with X "
        "junctions) and, from a Gilbert start, below the no-overshoot bound (1.505 at the defaults); the error "
        "names both for the given a, b, N.")
    arg("--ensemble", type=int, default=None, metavar="K", help="Run K seeds (--rng-seed, +1, ...) into OUT/members, "
        "with OUT/summary.csv and OUT/bands.png (mean, sd, quantile bands per cycle); resumable.")
    _engine_options(arg)
    arg("--seeds", type=int, default=120, metavar="M", help="Gilbert seeds M (>= 2), without --from. Default 120.")
    arg("--size", type=float, default=100.0, metavar="L",
        help="Side L of the Gilbert square, without --from. Default 100.")
    arg("--rng-seed", type=int, default=None, metavar="SEED",
        help="Seed of the Gilbert tessellation; drawn and recorded in "
        "run.json when not given.")
    arg("--directions", choices=("uniform", "orthogonal"), default="uniform", help="Crack directions of the "
        "Gilbert tessellation: uniform, or two perpendicular families as in drying mud. Default uniform.")
    arg("--stop", choices=("residual", "paper"), default="residual", help="Stopping rule: residual (every node "
        "within tol mean cell sizes of the mean of its cells' centroids, its fixed point) or paper "
        "(max |dx_t - dx_(t-1)| <= tol in mosaic units). Default residual.")
    arg("--tol", type=float, default=None, help="Tolerance of the stopping rule. Default 1e-3.")
    arg("--fixed-topology", action="store_true", help="Stop on a cell that a cycle would turn inside out, instead "
        "of removing it by a T2 event.")
    arg("--max-cycles", type=int, default=1000, metavar="N", help="Stop after this many cycles at most. Default 1000.")
    arg("--from", dest="from_file", type=Path, default=None, metavar="FILE",
        help="Start from a mosaic file (.geojson, .json, "
        ".npz written by crackvision) or a photo (.png, .jpg, .tif, .bmp).")
    arg("--snapshot-every", type=int, default=0, metavar="K", help="Also write the mosaic every k cycles (0: "
        "never). Default 0.")
    arg("--animate", action="store_true", help="Write evolution.gif (snapshots every cycle unless "
        "--snapshot-every is given).")
    arg("--tau", type=float, default=10.0, metavar="DEG",
        help="Corner tolerance tau of the metrics, degrees. Default 10.")
    arg("--gamma", type=float, default=0.0, help="Crack energy E = gamma * (cell areas) + eta * (crack length): "
        "gamma. Default 0 (the areas sum to the constant box area).")
    arg("--eta", type=float, default=1.0, help="Crack energy coefficient eta of the crack length. Default 1.")
    arg("--hausdorff", action=argparse.BooleanOptionalAction, default=True, help="Record d_H and d_M every cycle "
        "(the costliest metrics). Default on.")
    arg("--metrics-every", type=int, default=1, metavar="K", help="Record the metrics every k cycles. Default 1.")
    arg("--hausdorff-every", type=int, default=1, metavar="K", help="Compute d_H and d_M only every k cycles. "
        "Default 1.")
    arg("--quiet", "-q", action="store_true", help="No progress bar.")
    arg("--max-minutes", type=float, default=DEFAULT_MAX_MINUTES, metavar="MIN", help="Refuse, before starting, a "
        f"run estimated to take longer (every --max-cycles counted). Default {DEFAULT_MAX_MINUTES:g}.")
    arg("--max-memory", type=float, default=DEFAULT_MAX_MEMORY_GB, metavar="GB", help="Refuse, before starting, a "
        f"run estimated to need more memory. Default {DEFAULT_MAX_MEMORY_GB:g}.")

    arg = command(measure, "Measure the polygonal crack mosaic of photos (or hand-traced GeoJSON cells).")
    arg("photos", type=Path, nargs="+", metavar="PHOTO", help="Photos (PNG, JPEG, TIFF, BMP) or GeoJSON cell "
        "polygons.")
    arg("--json", dest="json_out", action="store_true", help="Print one JSON object per photo (a list when "
        "several).")
    arg("--geojson", type=Path, default=None, metavar="FILE", help="Write the cells (polygons with their metrics) "
        "as GeoJSON, y up (the photo's top at the map's top; docs/image.md).")
    arg("--geojson-nodes", type=Path, default=None, metavar="FILE", help="Write the nodes (points with their "
        "junction type) as GeoJSON.")
    arg("--geojson-edges", type=Path, default=None, metavar="FILE", help="Write the edges (the traced cracks, with "
        "width and generation) as GeoJSON.")
    arg("--csv", dest="csv_out", type=Path, default=None, metavar="FILE", help="Write one row per cell as CSV "
        "(interior true/false, units in the column names: area_px2, ...).")
    arg("--overlay", type=Path, default=None, metavar="FILE", help="Write the photo with the network drawn (PNG).")
    arg("--preset", default="balanced", metavar="NAME", help="fast | balanced | accurate. Default balanced.")
    arg("--cracks", default="auto", metavar="POLARITY", help="Crack polarity: auto | dark | light. Default auto.")
    arg("--scale", default=None, metavar="UNITS", help="Units per pixel, e.g. 0.05mm. Default: pixels.")
    arg("--roi", type=Path, default=None, metavar="FILE", help="Region of interest: mask image or GeoJSON polygon.")
    arg("--tau", type=float, default=10.0, metavar="DEG", help="Corner tolerance, degrees. Default 10.")
    arg("--r-min", type=float, default=None, metavar="LENGTH", help="Resolution: merge the ends of shorter edges "
        "before measuring (mosaic units). Default: a photo's own (about one crack width), 0 for mosaic files.")
    arg("--eps-p", type=float, default=0.01, metavar="EPS", help="Relative tolerance of p (1e-9: exact "
        "arithmetic). Default 0.01.")
    arg("--n-boot", type=int, default=1000, metavar="K",
        help="Bootstrap resamples for the CIs (0: none). Default 1000.")
    arg("--max-pixels", type=int, default=100_000_000, metavar="N", help="Refuse larger images. Default 100000000.")
    arg("--network", default="all", metavar="LEVEL", help="Crack generations that bound the cells: all | primary "
        "| a generation number (younger cracks removed, their cells merged). Default all.")
    arg("--scene", default="auto", metavar="KIND", help="Read photos as cracks | packing (walled cells: comb, "
        "foam) | auto. Default auto.")
    arg("--traced", action="store_true", help="Also measure the polygons along the traced cracks (lambda, area, "
        "perimeter); the core metrics use the chord polygons.")
    arg("--results", type=Path, default=None, metavar="FILE.csv", help="A batch: append one row per photo to this "
        "table as each finishes; photos already in it (same content and parameters) are skipped (resume).")
    arg("--outputs", type=Path, default=None, metavar="DIR", help="A batch: write each photo's <stem>.json and "
        "<stem>.geojson into this folder.")
    arg("--overlays", action="store_true", help="With --outputs: also write each photo's overlay <stem>.png.")
    arg("--retry-failed", action="store_true", help="With --results: measure again the photos whose row is a "
        "failure (same content and parameters), replacing the row; without it they are skipped like the others.")
    _engine_options(arg)

    arg = command(compare, "Place photos on simulated trajectories, and compare photos or runs.")
    arg("sources", type=Path, nargs="+", metavar="SOURCE", help="Two or more photos, mosaic files (.geojson, "
        ".json, .npz) or run directories of 'crackvision simulate'.")
    arg("--json", dest="json_out", action="store_true", help="Print the comparison as JSON.")
    arg("--plot", type=Path, default=None, metavar="FILE", help="Write the (n, v, D, lambda) map (PNG, PDF, SVG).")
    arg("--preset", default="balanced", metavar="NAME", help="Image preset for photos: fast | balanced | "
        "accurate. Default balanced.")
    arg("--cracks", default="auto", metavar="POLARITY", help="Crack polarity of photos: auto | dark | "
        "light. Default auto.")
    arg("--scale", default=None, metavar="UNITS", help="Units per pixel of photos, e.g. 0.05mm. "
        "Default: pixels.")
    arg("--tau", type=float, default=10.0, metavar="DEG", help="Corner tolerance, degrees. Default 10.")
    arg("--n-boot", type=int, default=1000, metavar="K", help="Bootstrap resamples for the standard errors (>= 2). "
        "Default 1000.")
    arg("--systematics", action="store_true", help="Also measure every photo with the presets fast, balanced, "
        "accurate and tau 5, 10, 15 degrees (a mosaic file: tau only), and widen its maturity range by the spread "
        "(docs/compare.md).")
    return p, subs


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit code (used by the console script).

    The error boundary of every command: nothing but one line per error reaches stderr.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")  # recorded, never raised (even under -W error): the one line says it
        code = _main(argv)
    if code == 0:  # a library's warnings on success: one line each; on failure the error line says it all
        for text in dict.fromkeys(" ".join(str(w.message).split()) for w in caught):
            print(f"crackvision: warning: {text}", file=sys.stderr)
    return code


def _main(argv: list[str] | None) -> int:
    parser, subs = _parser()
    command = None
    try:
        ns, extra = parser.parse_known_args(argv)
        args = vars(ns)
        command = args.pop("command")
        func = args.pop("func", None)
        if func is None:  # no command: the list of commands
            parser.print_help()
            return EXIT_USAGE
        if extra:  # named by the command whose options they are not
            subs[command].error(f"unrecognized arguments: {' '.join(extra)}")
        code = func(**args) or 0
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except SystemExit as exc:  # --help (0) or a usage error (2)
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except UsageError as exc:
        return _report(str(exc), prog=f"crackvision {command}", code=EXIT_USAGE)
    except CrackvisionError as exc:
        return _report(str(exc))
    except KeyboardInterrupt:
        print("crackvision: interrupted", file=sys.stderr)
        return 130
    except MemoryError:  # outside the reading of one input (whose error names it)
        return _report(f"{command or 'crackvision'} ran out of memory: the inputs or the parameters ask for more "
                       "than this machine has")
    except BrokenPipeError:  # the reader went away (| head): not an error; say nothing (Python docs, SIGPIPE)
        _stdout_to_devnull()
        return 0
    except OSError as exc:  # the file system refused (permissions, a full disk, ...): one line, no traceback
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return _report(f"{where}{exc.strerror or exc}")
    except Exception as exc:  # anything else: still one line, never a traceback
        return _report(f"{command or 'crackvision'} failed ({type(exc).__name__}: {exc}); an input or parameter "
                       "outside what crackvision checks: please report it with the command line")


def _stdout_to_devnull() -> None:
    """Point stdout at os.devnull, so that the flush at exit does not fail again on the closed pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout is no file (captured, replaced): nothing to redirect
        pass


def _report(message: str, *, prog: str = "crackvision", code: int = EXIT_BAD_INPUT) -> int:
    line = " ".join(str(message).split())
    print(f"{prog}: error: {line}", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
