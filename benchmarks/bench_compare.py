"""Every sample photo against a 30-seed ensemble at the paper's parameters, with and without --systematics.

Runs (or resumes) the ensemble ``crackvision simulate --ensemble 30 --rng-seed 1 --snapshot-every 5`` (the
default options of simulate otherwise: 120 Gilbert seeds in a box of 100, a = 0.05, b = 1.2, N = 25, kappa = 1,
tol 1e-3, at most 1000 cycles), then places every photo of sample_images/ on it with
``crackvision.compare(photo, ensemble, systematics=True)`` and prints one row per photo: where it lies without and
with the systematics, the nearest T, the range of T from the bootstrap alone (the photo's and the runs' own
standard errors, as a single run is compared), with the seed-to-seed spread (the default) and with the systematics
too, how much wider the honest ranges are, and chi2.

    python benchmarks/bench_compare.py [--ensemble DIR] [--seeds 30] [--max-cycles N] [--kappa K] [--no-hausdorff]
                                       [--jobs 2] [--photos NAME ...]

The ensemble directory is kept (default /tmp/crackvision-bench-compare/ens30): a second run reuses it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import machine_line  # noqa: E402

PHOTO_OPTIONS = {"rock_joints_orkney.tiff": {"cracks": "dark"}}  # the automatic polarity chooses dark too


def _range(r) -> str:
    return "–" if r is None else f"{r[0]:.3g}–{r[1]:.3g}"


def main() -> None:
    import numpy as np

    import crackvision
    from crackvision.compare import compare
    from crackvision.errors import CrackvisionError
    from crackvision.measure import PHOTO_SUFFIXES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ensemble", type=Path, default=Path("/tmp/crackvision-bench-compare/ens30"))
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--max-cycles", type=int, default=None, help="Bound the runs (default: simulate's, 1000).")
    ap.add_argument("--kappa", type=float, default=None, help="Another kappa (a smaller gain per cycle: more points "
                    "along the same curve in T).")
    ap.add_argument("--no-hausdorff", action="store_true", help="Runs without d_H, d_M (compare does not use them).")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--photos", nargs="*", default=None, help="Only these sample photos (file names).")
    args = ap.parse_args()

    simulate = [sys.executable, "-m", "crackvision", "simulate", "--out", str(args.ensemble), "--ensemble",
                str(args.seeds), "--rng-seed", "1", "--snapshot-every", "5", "--quiet"]
    if args.max_cycles is not None:
        simulate += ["--max-cycles", str(args.max_cycles)]
    if args.kappa is not None:
        simulate += ["--kappa", str(args.kappa)]
    if args.no_hausdorff:
        simulate += ["--no-hausdorff"]
    if args.jobs is not None:
        simulate += ["--jobs", str(args.jobs)]
    t0 = time.perf_counter()
    done = subprocess.run(simulate, cwd=ROOT, capture_output=True, text=True)  # runs the missing members only
    seconds = time.perf_counter() - t0
    if done.returncode != 0 and not (args.ensemble / "ensemble.json").is_file():
        sys.exit(f"the ensemble could not be run: {done.stderr.strip()}")
    members = json.loads((args.ensemble / "ensemble.json").read_text())["members"]
    statuses = {}
    for m in members:
        statuses[m.get("status")] = statuses.get(m.get("status"), 0) + 1
    print(f"machine: {machine_line(numpy=np.__version__)}, crackvision {crackvision.__version__}")
    print("command: python " + " ".join(["benchmarks/bench_compare.py"] + sys.argv[1:]))
    print(f"ensemble: crackvision {' '.join(simulate[3:])}: {len(members)} members "
          f"({', '.join(f'{v} {k}' for k, v in statuses.items())}); {seconds:.0f} s for this call (members already "
          f"complete are skipped)")
    for line in done.stderr.strip().splitlines():  # simulate's summary, and the error of every member that stopped
        print(f"  {line}")
    photos = sorted(p for p in (ROOT / "sample_images").iterdir() if p.suffix.lower() in PHOTO_SUFFIXES)
    if args.photos:
        photos = [p for p in photos if p.name in args.photos]
    header = ("| photo | position without / with systematics | T best | T range: bootstrap alone | "
              "+ seed spread | + systematics | σ honest / σ bootstrap: n, v, D, λ | χ² without / with | s |")
    print()
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    rows = []
    for photo in photos:
        t = time.perf_counter()
        try:
            c = compare(photo, args.ensemble, systematics=True, measure_kwargs=PHOTO_OPTIONS.get(photo.name, {}))
        except CrackvisionError as exc:
            print(f"| {photo.name} | not measured: {' '.join(str(exc).split())} | | | | | | | |")
            continue
        p = c.placements[0]
        w = p["without_systematics"]
        boot = (w["T_range_by_uncertainty"] or {}).get("bootstrap")
        best = p["nearest_T"] if p["nearest_T"] is not None else w["nearest_T"]
        ratios = []
        per_metric = p["uncertainty"]["per_metric"]  # at the nearest (closest) T
        for k in ("n", "v", "D", "lambda"):  # a metric the photo lacks (no finite value) is a dash
            u = per_metric.get(k)
            if u is None:
                ratios.append("–")
                continue
            boot_sigma = np.hypot(u["se_obs"], u["se_run"] or 0.0)
            ratios.append(f"{u['sigma'] / boot_sigma:.1f}")
        print(f"| {photo.name} | {w['position']} / {p['position']} | "
              f"{'–' if best is None else f'{best:.3g}'} | {_range(boot)} | {_range(w['T_range'])} | "
              f"{_range(p['T_range'])} | {', '.join(ratios)} | {w['chi2']:.1f} / {p['chi2']:.1f} | "
              f"{time.perf_counter() - t:.0f} |", flush=True)
        rows.append({"photo": photo.name, "placement": p})
        if len(rows) == 1:  # the spread between seeds against a member's own bootstrap se, at the band's last T
            band = c.bands[0]
            own = {k: np.nanmean([m.final.se.get(k, np.nan) for m in band.members]) for k in band.sd}
            spread = ", ".join(f"{k} {band.sd[k][-1]:.3g} / {own[k]:.3g} = {band.sd[k][-1] / own[k]:.2f}"
                               for k in band.sd)

    print()
    if rows:
        print(f"sd between seeds / members' own bootstrap se (mean), at the band's last {band.time} "
              f"({band.T[-1]:.4g}), measured at the resolution of {rows[0]['photo']}: {spread}")
    print(f"time axis: {rows[0]['placement']['time'] if rows else '?'}; "
          f"notes of the first photo: {json.dumps(rows[0]['placement']['notes']) if rows else ''}")


if __name__ == "__main__":
    main()
