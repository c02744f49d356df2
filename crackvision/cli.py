"""The ``crackvision`` command line: a thin layer over the library, on typer.

Each command is a function whose annotated keyword arguments are its options (their
help texts in the classes ``_Sim``, ``_Measure``, ``_Compare``); it calls one library
function and writes the result. Typer builds the parser, its plain help and the shell
completion (``crackvision --install-completion``); no library module imports typer.

:func:`main` is the one error boundary of every command: errors of the
package's own types, and anything else that escapes, become one line on stderr
and an exit code, never a traceback; warnings of the libraries used are dropped
when the command fails and shown as one line each when it succeeds.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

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


def simulate(*, out: _Sim.out, a: _Sim.a = 0.05, b: _Sim.b = 1.2, N: _Sim.N = 25, kappa: _Sim.kappa = 1.0,
             ensemble: _Sim.ensemble = None, jobs: _Engine.jobs = None, scheduler: _Engine.scheduler = None,
             seeds: _Sim.seeds = 120, size: _Sim.size = 100.0, rng_seed: _Sim.rng_seed = None,
             directions: _Sim.directions = "uniform", stop: _Sim.stop = "residual", tol: _Sim.tol = None,
             fixed_topology: _Sim.fixed_topology = False, max_cycles: _Sim.max_cycles = 1000,
             from_file: _Sim.from_file = None, snapshot_every: _Sim.snapshot_every = 0, animate: _Sim.animate = False,
             tau: _Sim.tau = 10.0, gamma: _Sim.gamma = 0.0, eta: _Sim.eta = 1.0, hausdorff: _Sim.hausdorff = True,
             metrics_every: _Sim.metrics_every = 1, hausdorff_every: _Sim.hausdorff_every = 1,
             quiet: _Sim.quiet = False, max_minutes: _Sim.max_minutes = DEFAULT_MAX_MINUTES,
             max_memory: _Sim.max_memory = DEFAULT_MAX_MEMORY_GB) -> int | None:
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
                                               directions=directions, stop=stop, tol=tol, max_cycles=max_cycles,
                                               fixed_topology=fixed_topology, tau=tau, gamma=gamma, eta=eta,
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
                eta=eta, hausdorff=hausdorff, metrics_every=metrics_every, hausdorff_every=hausdorff_every,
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


def measure(photos: _Measure.photos, *, json_out: _Measure.json_out = False, geojson: _Measure.geojson = None,
            geojson_nodes: _Measure.geojson_nodes = None, geojson_edges: _Measure.geojson_edges = None,
            csv_out: _Measure.csv_out = None, overlay: _Measure.overlay = None, preset: _Measure.preset = "balanced",
            cracks: _Measure.cracks = "auto", scale: _Measure.scale = None, roi: _Measure.roi = None,
            tau: _Measure.tau = 10.0, r_min: _Measure.r_min = None, eps_p: _Measure.eps_p = 0.01,
            n_boot: _Measure.n_boot = 1000, max_pixels: _Measure.max_pixels = 100_000_000,
            network: _Measure.network = "all", scene: _Measure.scene = "auto", traced: _Measure.traced = False,
            results: _Measure.results = None, outputs: _Measure.outputs = None, overlays: _Measure.overlays = False,
            retry_failed: _Measure.retry_failed = False, jobs: _Engine.jobs = None,
            scheduler: _Engine.scheduler = None) -> int:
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
    if overlays or retry_failed or any(x is not None for x in (results, outputs, jobs, scheduler)):  # a batch
        return _measure_batch(patterns, photos, json_out=json_out, csv_out=csv_out,
                              geojson={"--geojson": geojson, "--geojson-nodes": geojson_nodes,
                                       "--geojson-edges": geojson_edges}, overlay=overlay, results=results,
                              outputs=outputs, overlays=overlays, retry_failed=retry_failed, jobs=jobs,
                              scheduler=scheduler, roi=roi,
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
    suffixes = dict.fromkeys(("--geojson", "--geojson-nodes", "--geojson-edges"), (".geojson", ".json"))
    _check_outputs(targets, {**suffixes, "--overlay": (".png",), "--csv": (".csv",)}, inputs=inputs)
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


def compare(sources: _Compare.sources, *, json_out: _Compare.json_out = False, plot: _Compare.plot = None,
            preset: _Compare.preset = "balanced", cracks: _Compare.cracks = "auto", scale: _Compare.scale = None,
            tau: _Compare.tau = 10.0, n_boot: _Compare.n_boot = 1000, systematics: _Compare.systematics = False) -> None:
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


def _option(*decls: str, help: str, metavar: str | None = None, parser=None, choices=None):
    """A typer option; its help text states its default (typer's ``[default: ...]`` is off)."""
    return typer.Option(*decls, help=help, metavar=metavar, show_default=False, parser=parser,
                        autocompletion=(lambda: list(choices)) if choices else None)


def _values(kind):
    """An option parser: one value, or a comma-separated list of values (a sweep)."""
    def parse(text):
        if not isinstance(text, str):  # a default, already a value
            return text
        parts = [t.strip() for t in text.split(",")]
        try:
            values = [kind(t) for t in parts]
        except ValueError:
            raise typer.BadParameter(f"invalid {kind.__name__} value(s): {text!r}") from None
        return values if len(values) > 1 else values[0]

    return parse


def _choice(*names: str):
    """An option parser that accepts one of `names`, and names them when given another."""
    def parse(text: str) -> str:
        if text not in names:
            raise typer.BadParameter(f"invalid choice: {text!r} (choose from {', '.join(map(repr, names))})")
        return text

    return parse


class _Engine:
    """The options of the commands that run on a Dask cluster."""

    jobs = Annotated[int | None, _option("--jobs", metavar="N", help="Run on a Dask LocalCluster of N worker "
                                         "processes on this machine (pip install 'crackvision[dask]').")]
    scheduler = Annotated[str | None, _option("--scheduler", metavar="ADDRESS", help="Run on an existing Dask "
                                              "cluster, e.g. tcp://10.0.0.5:8786 (docs/scale-out.md).")]


class _Sim:
    """The options of ``crackvision simulate`` (their defaults are those of :func:`simulate`).

    Length: one declaration per option, in the order ``--help`` shows them.
    """

    out = Annotated[Path, _option("--out", metavar="DIR", help="Run directory to create (must not exist, or be "
                                  "empty).")]
    a = Annotated[float, _option("--a", metavar="A", parser=_values(float), help="Shrinkage amplitude a (0 < a < b); "
                                 "several comma-separated values sweep it. Default 0.05.")]
    b = Annotated[float, _option("--b", metavar="B", parser=_values(float), help="Decay base b of the drying steps "
                                 "(b > 1); a list sweeps it. Default 1.2.")]
    N = Annotated[int, _option("--N", metavar="N", parser=_values(int), help="Drying steps per cycle (N >= 1); a "
                               "list sweeps it. Default 25.")]
    kappa = Annotated[float, _option("--kappa", metavar="KAPPA", parser=_values(float), help="Spring constant kappa "
                                     "(> 0); a list sweeps it. Default 1. It must be below the stable bound (2.569 "
                                     "at the default a, b, N for T/Y junctions, 1.927 with X junctions) and, from a "
                                     "Gilbert start, below the no-overshoot bound (1.505 at the defaults); the error "
                                     "names both for the given a, b, N.")]
    ensemble = Annotated[int | None, _option("--ensemble", metavar="K", help="Run K seeds (--rng-seed, +1, ...) into "
                                             "OUT/members, with OUT/summary.csv and OUT/bands.png (mean, sd, "
                                             "quantile bands per cycle); resumable.")]
    seeds = Annotated[int, _option("--seeds", metavar="M", help="Gilbert seeds M (>= 2), without --from. Default "
                                   "120.")]
    size = Annotated[float, _option("--size", metavar="L", help="Side L of the Gilbert square, without --from. "
                                    "Default 100.")]
    rng_seed = Annotated[int | None, _option("--rng-seed", metavar="SEED", help="Seed of the Gilbert tessellation; "
                                             "drawn and recorded in run.json when not given.")]
    directions = Annotated[str, _option("--directions", metavar="{uniform,orthogonal}",
                                        parser=_choice("uniform", "orthogonal"), choices=("uniform", "orthogonal"),
                                        help="Crack directions of the Gilbert tessellation: uniform, or two "
                                        "perpendicular families as in drying mud. Default uniform.")]
    stop = Annotated[str, _option("--stop", metavar="{residual,paper}", parser=_choice("residual", "paper"),
                                  choices=("residual", "paper"), help="Stopping rule: residual (every node within "
                                  "tol mean cell sizes of the mean of its cells' centroids, its fixed point) or paper "
                                  "(max |dx_t - dx_(t-1)| <= tol in mosaic units). Default residual.")]
    tol = Annotated[float | None, _option("--tol", metavar="TOL", help="Tolerance of the stopping rule. Default "
                                          "1e-3.")]
    fixed_topology = Annotated[bool, _option("--fixed-topology", help="Stop on a cell that a cycle would turn inside "
                                             "out, instead of removing it by a T2 event.")]
    max_cycles = Annotated[int, _option("--max-cycles", metavar="N", help="Stop after this many cycles at most. "
                                        "Default 1000.")]
    from_file = Annotated[Path | None, _option("--from", metavar="FILE", help="Start from a mosaic file (.geojson, "
                                               ".json, .npz written by crackvision) or a photo (.png, .jpg, .tif, "
                                               ".bmp).")]
    snapshot_every = Annotated[int, _option("--snapshot-every", metavar="K", help="Also write the mosaic every k "
                                            "cycles (0: never). Default 0.")]
    animate = Annotated[bool, _option("--animate", help="Write evolution.gif (snapshots every cycle unless "
                                      "--snapshot-every is given).")]
    tau = Annotated[float, _option("--tau", metavar="DEG", help="Corner tolerance tau of the metrics, degrees. "
                                   "Default 10.")]
    gamma = Annotated[float, _option("--gamma", metavar="GAMMA", help="Crack energy E = gamma * (cell areas) + eta * "
                                     "(crack length): gamma. Default 0 (the areas sum to the constant box area).")]
    eta = Annotated[float, _option("--eta", metavar="ETA", help="Crack energy coefficient eta of the crack length. "
                                   "Default 1.")]
    hausdorff = Annotated[bool, _option("--hausdorff/--no-hausdorff", help="Record d_H and d_M every cycle (the "
                                        "costliest metrics). Default on.")]
    metrics_every = Annotated[int, _option("--metrics-every", metavar="K", help="Record the metrics every k cycles. "
                                           "Default 1.")]
    hausdorff_every = Annotated[int, _option("--hausdorff-every", metavar="K", help="Compute d_H and d_M only every k "
                                             "cycles. Default 1.")]
    quiet = Annotated[bool, _option("--quiet", "-q", help="No progress bar.")]
    max_minutes = Annotated[float, _option("--max-minutes", metavar="MIN", help="Refuse, before starting, a run "
                                           "estimated to take longer (every --max-cycles counted). Default "
                                           f"{DEFAULT_MAX_MINUTES:g}.")]
    max_memory = Annotated[float, _option("--max-memory", metavar="GB", help="Refuse, before starting, a run "
                                          f"estimated to need more memory. Default {DEFAULT_MAX_MEMORY_GB:g}.")]


class _Measure:
    """The file arguments and options of ``crackvision measure`` (their defaults are those of :func:`measure`).

    Length: one declaration per option, in the order ``--help`` shows them.
    """

    photos = Annotated[list[Path], typer.Argument(metavar="PHOTO", show_default=False, help="Photos (PNG, JPEG, "
                                                  "TIFF, BMP) or GeoJSON cell polygons.")]
    json_out = Annotated[bool, _option("--json", help="Print one JSON object per photo (a list when several).")]
    geojson = Annotated[Path | None, _option("--geojson", metavar="FILE", help="Write the cells (polygons with their "
                                             "metrics) as GeoJSON, y up (the photo's top at the map's top; "
                                             "docs/image.md).")]
    geojson_nodes = Annotated[Path | None, _option("--geojson-nodes", metavar="FILE", help="Write the nodes (points "
                                                   "with their junction type) as GeoJSON.")]
    geojson_edges = Annotated[Path | None, _option("--geojson-edges", metavar="FILE", help="Write the edges (the "
                                                   "traced cracks, with width and generation) as GeoJSON.")]
    csv_out = Annotated[Path | None, _option("--csv", metavar="FILE", help="Write one row per cell as CSV (interior "
                                             "true/false, units in the column names: area_px2, ...).")]
    overlay = Annotated[Path | None, _option("--overlay", metavar="FILE", help="Write the photo with the network "
                                             "drawn (PNG).")]
    preset = Annotated[str, _option("--preset", metavar="NAME", choices=("fast", "balanced", "accurate"),
                                    help="fast | balanced | accurate. Default balanced.")]
    cracks = Annotated[str, _option("--cracks", metavar="POLARITY", choices=("auto", "dark", "light"),
                                    help="Crack polarity: auto | dark | light. Default auto.")]
    scale = Annotated[str | None, _option("--scale", metavar="UNITS", help="Units per pixel, e.g. 0.05mm. Default: "
                                          "pixels.")]
    roi = Annotated[Path | None, _option("--roi", metavar="FILE", help="Region of interest: mask image or GeoJSON "
                                         "polygon.")]
    tau = Annotated[float, _option("--tau", metavar="DEG", help="Corner tolerance, degrees. Default 10.")]
    r_min = Annotated[float | None, _option("--r-min", metavar="LENGTH", help="Resolution: merge the ends of shorter "
                                            "edges before measuring (mosaic units). Default: a photo's own (about "
                                            "one crack width), 0 for mosaic files.")]
    eps_p = Annotated[float, _option("--eps-p", metavar="EPS", help="Relative tolerance of p (1e-9: exact "
                                     "arithmetic). Default 0.01.")]
    n_boot = Annotated[int, _option("--n-boot", metavar="K", help="Bootstrap resamples for the CIs (0: none). "
                                    "Default 1000.")]
    max_pixels = Annotated[int, _option("--max-pixels", metavar="N", help="Refuse larger images. Default "
                                        "100000000.")]
    network = Annotated[str, _option("--network", metavar="LEVEL", help="Crack generations that bound the cells: all "
                                     "| primary | a generation number (younger cracks removed, their cells merged). "
                                     "Default all.")]
    scene = Annotated[str, _option("--scene", metavar="KIND", choices=("auto", "cracks", "packing"),
                                   help="Read photos as cracks | packing (walled cells: comb, foam) | auto. Default "
                                   "auto.")]
    traced = Annotated[bool, _option("--traced", help="Also measure the polygons along the traced cracks (lambda, "
                                     "area, perimeter); the core metrics use the chord polygons.")]
    results = Annotated[Path | None, _option("--results", metavar="FILE.csv", help="A batch: append one row per photo "
                                             "to this table as each finishes; photos already in it (same content "
                                             "and parameters) are skipped (resume).")]
    outputs = Annotated[Path | None, _option("--outputs", metavar="DIR", help="A batch: write each photo's "
                                             "<stem>.json and <stem>.geojson into this folder.")]
    overlays = Annotated[bool, _option("--overlays", help="With --outputs: also write each photo's overlay "
                                       "<stem>.png.")]
    retry_failed = Annotated[bool, _option("--retry-failed", help="With --results: measure again the photos whose "
                                           "row is a failure (same content and parameters), replacing the row; "
                                           "without it they are skipped like the others.")]


class _Compare:
    """The sources and options of ``crackvision compare`` (their defaults are those of :func:`compare`)."""

    sources = Annotated[list[Path], typer.Argument(metavar="SOURCE", show_default=False, help="Two or more photos, "
                                                   "mosaic files (.geojson, .json, .npz) or run directories of "
                                                   "'crackvision simulate'.")]
    json_out = Annotated[bool, _option("--json", help="Print the comparison as JSON.")]
    plot = Annotated[Path | None, _option("--plot", metavar="FILE", help="Write the (n, v, D, lambda) map (PNG, PDF, "
                                          "SVG).")]
    preset = Annotated[str, _option("--preset", metavar="NAME", choices=("fast", "balanced", "accurate"),
                                    help="Image preset for photos: fast | balanced | accurate. Default balanced.")]
    cracks = Annotated[str, _option("--cracks", metavar="POLARITY", choices=("auto", "dark", "light"),
                                    help="Crack polarity of photos: auto | dark | light. Default auto.")]
    scale = Annotated[str | None, _option("--scale", metavar="UNITS", help="Units per pixel of photos, e.g. 0.05mm. "
                                          "Default: pixels.")]
    tau = _Measure.tau
    n_boot = Annotated[int, _option("--n-boot", metavar="K", help="Bootstrap resamples for the standard errors "
                                    "(>= 2). Default 1000.")]
    systematics = Annotated[bool, _option("--systematics", help="Also measure every photo with the presets fast, "
                                          "balanced, accurate and tau 5, 10, 15 degrees (a mosaic file: tau only), "
                                          "and widen its maturity range by the spread (docs/compare.md).")]


def _show_version(value: bool) -> None:
    if value:
        from . import __version__

        print(f"crackvision {__version__}")
        raise typer.Exit()


def _crackvision(version: Annotated[bool, typer.Option("--version", callback=_show_version, is_eager=True,
                                                       help="Show the version and exit.")] = False) -> None:
    """Measure, simulate and compare polygonal crack mosaics."""


# The usage errors of the parser typer runs on: click's UsageError (which newer typer versions vendor), the base
# class of typer.BadParameter, so that no click module is named.
_ParserUsageError = typer.BadParameter.__mro__[1]
_COMMANDS = ("simulate", "measure", "compare")
_COMPLETE_VAR = "_CRACKVISION_COMPLETE"  # click's shell-completion variable for the program crackvision


@functools.lru_cache(maxsize=1)
def _command():
    """The command line as a click group, built by typer from the commands' signatures (once per process).

    Plain help (no rich panels, no markup) and no pretty tracebacks: :func:`main` is the one error boundary.
    """
    app = typer.Typer(name="crackvision", rich_markup_mode=None, pretty_exceptions_enable=False,
                      context_settings={"help_option_names": ["-h", "--help"]}, add_completion=True)
    app.callback()(_crackvision)
    app.command("simulate", short_help="Run the wetting-drying spring model and write a run directory.")(simulate)
    app.command("measure", short_help="Measure the polygonal crack mosaic of photos (or hand-traced GeoJSON "
                "cells).")(measure)
    app.command("compare", short_help="Place photos on simulated trajectories, and compare photos or runs.")(compare)
    return typer.main.get_command(app)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit code (used by the console script).

    The error boundary of every command: nothing but one line per error reaches stderr.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")  # recorded, never raised (even under -W error): the one line says it
        code = _main([str(a) for a in (sys.argv[1:] if argv is None else argv)])
    if code == 0:  # a library's warnings on success: one line each; on failure the error line says it all
        for text in dict.fromkeys(" ".join(str(w.message).split()) for w in caught):
            print(f"crackvision: warning: {text}", file=sys.stderr)
    return code


def _main(argv: list[str]) -> int:
    command = next((a for a in argv if a in _COMMANDS), None)
    try:
        cli = _command()
        if os.environ.get(_COMPLETE_VAR):  # the shell asks for completions (crackvision --install-completion)
            return _complete(cli, argv)
        if not argv:  # no command: the list of commands
            print(cli.get_help(cli.make_context("crackvision", ["--help"], resilient_parsing=True)))
            return EXIT_USAGE
        with cli.make_context("crackvision", argv) as ctx:
            code = cli.invoke(ctx) or 0
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except typer.Exit as exc:  # --help, --version
        return exc.exit_code
    except SystemExit as exc:  # --show-completion, --install-completion (typer exits after printing)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    except _ParserUsageError as exc:  # an unknown option, a missing argument, a bad value
        prog = exc.ctx.command_path if getattr(exc, "ctx", None) is not None else \
            " ".join(["crackvision"] + ([command] if command else []))
        return _report(f"{_usage_message(exc)} (see {prog} --help)", prog=prog, code=EXIT_USAGE)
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



def _complete(cli, argv: list[str]) -> int:
    """Answer the shell's completion request (the shell sets _CRACKVISION_COMPLETE, click prints the candidates)."""
    try:
        cli.main(args=argv, prog_name="crackvision")
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    return 0


def _usage_message(exc) -> str:
    """The one-line text of a parser's usage error; an unknown option as argparse names it."""
    option = getattr(exc, "option_name", None)
    if type(exc).__name__ == "NoSuchOption" and option:
        return f"unrecognized arguments: {option}"
    return " ".join(exc.format_message().split())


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
