"""Speed, memory and accuracy of the image pipeline, per preset, on 1, 4 and 12 megapixel photos.

For each scene (a honeycomb and a Poisson–Voronoi mud-crack pattern, the same cells
rendered at each resolution with cracks 0.35 % of the width wide, light blur,
noise, a lighting gradient and JPEG compression; and the Poisson–Voronoi pattern
with cracks 3 px wide at every resolution, which keeps the working scale of the
fast and balanced presets high; and two Poisson–Voronoi mosaics whose cells keep the
same size in pixels at every resolution, ``voronoi_90px`` with cells about 90 px across
(sqrt of the mean cell area) and cracks 6 px wide, ``voronoi_50px`` with cells about
50 px across and cracks 4 px wide: the number of cells grows with the image, about
1500 and 4800 cells at 12 MP), each file format (``--formats``: JPEG by default; PNG
and TIFF are written by cv2.imwrite from the same rendered pixels, lossless; the TIFF
uncompressed, since OpenCV's default LZW needs the optional ``imagecodecs`` package in
tifffile, which crackvision reads TIFFs with) and each preset, the whole
``crackvision measure PHOTO --json`` process (defaults: 1000 bootstrap resamples, d_H) is timed (wall clock, imports
included) and its peak memory read; the metrics it prints are compared with the
true mosaic's. The floor, measured in the same run on the same files, is a minimal
Python process that reads the photo with cv2.imread, thresholds it (Otsu) and runs
skimage.morphology.skeletonize; it is measured on every file (each scene, size and format).

Targets (issue 3) for the whole process, as a ratio to the floor: fast ≤ 1×, balanced
≤ 2×, accurate ≤ 4× (column "target": ✓ met, ✗ not met; they are stated for 12 MP
photos, and the mark is printed at every size).

The package's bytecode is compiled first (``compileall``), as ``pip install .``
does: with an editable install and ``PYTHONDONTWRITEBYTECODE=1`` (this machine)
every process would otherwise compile crackvision's sources again, about 0.1 s,
which an installed package does not pay.

Reference metrics: ``crackvision measure`` measures the photo's mosaic at the
resolution its pipeline states (``resolution.r_min`` in the JSON, the junction merge
width, about one crack width: two Y's closer than that are one X in a photo), and the
reference is the true mosaic measured at the same r_min (``docs/metrics.md``,
"Resolution"). The columns marked "(r=0)" compare the same measurement with the true
mosaic at r_min = 0, uncontracted.

Usage::

    python benchmarks/bench_image.py [--sizes 1 4 12] [--repeat 2] [--out DIR]
        [--formats jpg png tif] [--scenes honeycomb voronoi voronoi_thin voronoi_90px voronoi_50px]

Prints the command line's start-up (``import crackvision.cli`` under ``python -X importtime``,
and the share of it that is the CLI module with typer; the wall time of the processes
``python -m crackvision.cli --version`` and ``... measure --help``, which builds the measure
command's parser as every ``measure`` does; best of ``--repeat``), then a Markdown table
(docs/performance.md quotes it), the ratios to the floor with the targets per (scene, MP,
format), in wall-clock and in CPU seconds (user + system of every thread of the process,
which other work on a shared machine disturbs less than the wall clock), and the
pipeline's own stage times (the ``seconds`` of the JSON, of the fastest run) per preset.
``--cli-only`` prints the start-up alone. The load average (/proc/loadavg) is printed
before and after the run.
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import platform
import re
import subprocess
import sys
import tempfile

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
# the package from this checkout, here and in the timed child processes (also without an install)
sys.path.insert(0, ROOT)
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (ROOT, os.environ.get("PYTHONPATH")) if p)

from _machine import cpu_model  # noqa: E402  (beside this script)
from crackvision.metrics import compute_metrics  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from crackvision.synth import hexagon_lattice, poisson_voronoi  # noqa: E402

KEYS = ("n", "v", "D", "lambda", "p", "d_H_rel")
KEYS0 = ("n", "v", "p")   # against the uncontracted truth
FLOOR = ("import cv2, sys\nfrom skimage.morphology import skeletonize\n"
         "im = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE)\n"
         "_, m = cv2.threshold(im, 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)\n"
         "skeletonize(m > 0)\n")
WRAP = ("import resource, subprocess, sys, time\n"
        "t = time.perf_counter()\n"
        "r = subprocess.run(sys.argv[1:], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)\n"
        "dt = time.perf_counter() - t\n"
        "u = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
        "sys.stderr.write(f'{dt} {u.ru_maxrss} {r.returncode} {u.ru_utime + u.ru_stime}\\n')\n"
        "sys.stdout.buffer.write(r.stdout)\n")


def timed(cmd: list[str]) -> tuple[float, float, str, float]:
    """Wall seconds, peak RSS (MB), stdout and CPU seconds (user + system, all threads) of one child process."""
    p = subprocess.run([sys.executable, "-c", WRAP, *cmd], capture_output=True)
    dt, rss, code, cpu = p.stderr.decode().strip().splitlines()[-1].split()
    if int(code) != 0:
        raise RuntimeError(f"{cmd} failed")
    return float(dt), float(rss) / 1024.0, p.stdout.decode(), float(cpu)


#: Target ratio to the floor per preset (issue 3).
TARGETS = {"fast": 1.0, "balanced": 2.0, "accurate": 4.0}
#: File formats: extension -> cv2.imwrite parameters.
FORMATS = {"jpg": [cv2.IMWRITE_JPEG_QUALITY, 95], "png": [],
           "tif": [cv2.IMWRITE_TIFF_COMPRESSION, cv2.IMWRITE_TIFF_COMPRESSION_NONE]}
#: Scenes whose cells keep their size in pixels at every resolution: name -> (cell size px, crack width px).
FIXED_PX = {"voronoi_90px": (90.0, 6.0), "voronoi_50px": (50.0, 4.0)}
SCENES = ("honeycomb", "voronoi", "voronoi_thin", *FIXED_PX)


def scenes():
    # the same cells at every resolution: a 4 x 3 box
    hexes = hexagon_lattice(domain=(0, 0, 4.0, 3.0), side=0.085, rotation=9.0, offset=(0.013, 0.021))
    pv = poisson_voronoi(500, size=(4.0, 3.0), rng=11)
    return {"honeycomb": hexes, "voronoi": pv, "voronoi_thin": pv}


def fixed_px_scene(cell_px: float, k: float):
    """A Poisson–Voronoi mosaic in the 4 x 3 box whose cells are `cell_px` px across at `k` px per unit.

    The box is 12 k² px², so n = 12 k² / cell_px² cells make sqrt(mean cell area) = cell_px.
    """
    n = max(2, round(12.0 * k * k / cell_px ** 2))
    return poisson_voronoi(n, size=(4.0, 3.0), rng=11)


def scene_at(name: str, mp: float, fixed: dict):
    """(mosaic, px per unit, crack width px) of scene `name` at `mp` megapixels."""
    k = float(np.sqrt(mp * 1e6 / 12.0))  # px per unit: the box is 4 x 3
    if name in FIXED_PX:
        cell_px, crack = FIXED_PX[name]
        return fixed_px_scene(cell_px, k), k, crack
    crack = 3.0 if name == "voronoi_thin" else 0.0035 * 4.0 * k   # thin: 3 px at every size
    return fixed[name], k, crack


def mark(preset: str, ratio: float) -> str:
    """'≤ 2× ✓' when `ratio` meets the preset's target, '≤ 2× ✗' when not, '' for other presets."""
    if preset not in TARGETS:
        return ""
    return f"≤ {TARGETS[preset]:g}× {'✓' if ratio <= TARGETS[preset] else '✗'}"


def loadavg() -> str:
    try:
        with open("/proc/loadavg") as f:
            return f.read().strip()
    except OSError:
        return "unknown"


def reference(truth, r_min: float, cache: dict) -> dict:
    """The true mosaic's metrics at resolution `r_min` (px), computed once per r_min."""
    if r_min not in cache:
        cache[r_min] = compute_metrics(truth, n_boot=0, r_min=r_min).to_dict()
    return cache[r_min]


def delta(d: dict, ref: dict, keys) -> dict:
    """measured - true for each of `keys` (NaN where either is undefined)."""
    return {k: (d[k] - ref[k]) if d[k] is not None and ref[k] is not None else float("nan") for k in keys}


def cli_startup(repeat: int) -> str:
    """One line: the import time of crackvision.cli, its CLI-and-typer share, and the wall time of --version.

    Best of `repeat` processes each. ``python -X importtime`` reports a module's cumulative
    import time; the share is crackvision.cli's minus the crackvision package's (numpy,
    scipy, shapely, ... are the package's).
    """
    totals, shares, version_s, help_s = [], [], [], []
    for _ in range(repeat):
        err = subprocess.run([sys.executable, "-X", "importtime", "-c", "import crackvision.cli"],
                             capture_output=True, text=True, check=True).stderr
        us = {name.strip(): int(cum) for cum, name in re.findall(r"\|\s*(\d+) \|( *\S+)\n", err)}
        totals.append(us["crackvision.cli"] / 1e6)
        shares.append((us["crackvision.cli"] - us["crackvision"]) / 1e6)
        version_s.append(timed([sys.executable, "-m", "crackvision.cli", "--version"])[0])
        help_s.append(timed([sys.executable, "-m", "crackvision.cli", "measure", "--help"])[0])
    typer_version = subprocess.run([sys.executable, "-c", "import typer; print(typer.__version__)"],
                                   capture_output=True, text=True).stdout.strip()
    return (f"CLI start-up (typer {typer_version}, best of {repeat}): import crackvision.cli {min(totals):.3f} s, "
            f"of which the CLI module and typer {min(shares):.3f} s; processes `crackvision --version` "
            f"{min(version_s):.3f} s, `crackvision measure --help` {min(help_s):.3f} s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[1, 4, 12], help="megapixels")
    ap.add_argument("--presets", nargs="+", default=["fast", "balanced", "accurate"])
    ap.add_argument("--repeat", type=int, default=2, help="timings per run (the minimum is kept)")
    ap.add_argument("--out", default=None, help="folder for the rendered photos (default: a temporary one)")
    ap.add_argument("--formats", nargs="+", default=["jpg"], choices=list(FORMATS),
                    help="file formats each scene is written and timed in (default: jpg)")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES),
                    help="scenes to run (default: all)")
    ap.add_argument("--cli-only", action="store_true", help="print the command line's start-up only")
    args = ap.parse_args(argv)
    # timed as installed: pip compiles the package's bytecode at install time
    compileall.compile_dir(os.path.join(HERE, "..", "crackvision"), quiet=1)
    if args.cli_only:
        print(f"load average before: {loadavg()}")
        print(cli_startup(max(args.repeat, 5)))
        print(f"load average after: {loadavg()}")
        return 0
    out = args.out or tempfile.mkdtemp(prefix="bench_image_")
    os.makedirs(out, exist_ok=True)
    cpu = cpu_model()
    print(f"machine: {os.cpu_count()} CPUs, {cpu}, Python {platform.python_version()}, "
          f"OpenCV {cv2.__version__}, numpy {np.__version__}")
    print(f"load average before: {loadavg()}")
    print(f"command: python benchmarks/bench_image.py --sizes {' '.join(f'{s:g}' for s in args.sizes)} "
          f"--repeat {args.repeat} --formats {' '.join(args.formats)} --scenes {' '.join(args.scenes)}")
    print(cli_startup(args.repeat))
    print()
    rows = []
    fixed = scenes()
    for name in args.scenes:
        for mp in args.sizes:
            mos, k, crack = scene_at(name, mp, fixed)
            img, truth = render_mosaic(mos, px_per_unit=k, crack_width=crack, blur=0.25 * crack, noise=0.02,
                                       gradient=0.2, jpeg=90, supersample=1, rng=1)
            refs = {}
            ref0 = reference(truth, 0.0, refs)
            cell_px = float(np.sqrt(truth.cell_areas.mean()))
            for fmt in args.formats:
                path = os.path.join(out, f"{name}_{mp:g}mp.{fmt}")
                cv2.imwrite(path, img, FORMATS[fmt])
                floor, _, _, floor_cpu = min(timed([sys.executable, "-c", FLOOR, path]) for _ in range(args.repeat))
                floor_rss = timed([sys.executable, "-c", FLOOR, path])[1]
                print(f"  {name} {mp:g} MP {fmt} ({os.path.getsize(path) / 1e6:.1f} MB file, {mos.n_cells} cells "
                      f"{cell_px:.1f} px across, cracks {crack:.1f} px): floor {floor:.2f} s", file=sys.stderr)
                rows.append(dict(scene=name, mp=mp, fmt=fmt, preset="floor", seconds=floor, ratio=1.0, rss=floor_rss,
                                 cpu=floor_cpu, cpu_ratio=1.0, err={}, cells=None, true_cells=ref0["cells"]))
                for preset in args.presets:
                    best = None
                    for _ in range(args.repeat):
                        run = timed([sys.executable, "-m", "crackvision.cli", "measure", path, "--json",
                                     "--preset", preset])
                        if best is None or run[0] < best[0]:
                            best = run
                    dt, rss, text, cpu = best
                    d = json.loads(text)
                    res = d["resolution"]
                    ref = reference(truth, res["r_min"], refs)
                    rows.append(dict(scene=name, mp=mp, fmt=fmt, preset=preset, seconds=dt, ratio=dt / floor, rss=rss,
                                     cpu=cpu, cpu_ratio=cpu / floor_cpu,
                                     err=delta(d, ref, KEYS), err0=delta(d, ref0, KEYS0), cells=d["cells"],
                                     true_cells=ref["cells"], true_cells0=ref0["cells"], crack=crack,
                                     scale=d["working_scale"], r_px=res["px"], r_w=res["crack_widths"],
                                     stages=d.get("seconds") or {}))
                    print(f"  {name} {mp:g} MP {fmt} {preset}: {dt:.2f} s ({dt / floor:.2f}x floor)", file=sys.stderr)
    print("| scene | MP | format | preset | seconds | × floor | target | peak MB | working scale | r_min px (w) "
          "| Δn | Δv | ΔD | Δλ | Δp "
          "| Δd_H_rel | interior cells (true) | Δn (r=0) | Δv (r=0) | Δp (r=0) | true cells (r=0) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["preset"] == "floor":
            print(f"| {r['scene']} | {r['mp']:g} | {r['fmt']} | floor | {r['seconds']:.2f} | 1.00 | | {r['rss']:.0f} "
                  f"| | | | | | | | | | | | | ({r['true_cells']}) |")
            continue
        e, e0 = r["err"], r["err0"]
        print(f"| {r['scene']} | {r['mp']:g} | {r['fmt']} | {r['preset']} | {r['seconds']:.2f} | {r['ratio']:.2f} | "
              f"{mark(r['preset'], r['ratio'])} | {r['rss']:.0f} | {r['scale']:.2f} | "
              f"{r['r_px']:.1f} ({r['r_w']:.2f}) | "
              + " | ".join(f"{e[k]:+.3f}" for k in KEYS)
              + f" | {r['cells']} ({r['true_cells']}) | " + " | ".join(f"{e0[k]:+.3f}" for k in KEYS0)
              + f" | ({r['true_cells0']}) |")
    print_targets(rows, args.presets)
    print_stages(rows)
    print()
    print(f"load average after: {loadavg()}")
    return 0


def print_targets(rows, presets):
    """Per (scene, MP, format): the floor's seconds and each preset's ratio to it, with its target; then the
    same with CPU seconds (user + system of all threads), which a machine shared with other work disturbs less."""
    groups = {}
    for r in rows:
        groups.setdefault((r["scene"], r["mp"], r["fmt"]), {})[r["preset"]] = r
    for what, s_key, r_key in (("", "seconds", "ratio"), ("CPU ", "cpu", "cpu_ratio")):
        print()
        print(f"| scene | MP | format | floor {what}s | "
              + " | ".join(f"{p} {what}× floor" + ("" if what else " (target)") for p in presets) + " |")
        print("|---|---|---|---|" + "---|" * len(presets))
        for (scene, mp, fmt), g in groups.items():
            # the targets are for the wall clock: CPU ratios are printed bare
            cells = [(f"{g[p][r_key]:.2f}" + ("" if what else f" ({mark(p, g[p][r_key])})")).replace(" ()", "")
                     if p in g else "" for p in presets]
            print(f"| {scene} | {mp:g} | {fmt} | {g['floor'][s_key]:.2f} | " + " | ".join(cells) + " |")


def print_stages(rows):
    """The pipeline's stage seconds (JSON "seconds" of the fastest run); "rest" = the process minus the
    top-level stages (imports, metrics with bootstrap and d_H, JSON). "ridge" runs inside "cells"."""
    keys = [k for k in ("load", "pilot", "mask", "ridge", "cells", "graph", "network")
            if any(k in r.get("stages", {}) for r in rows)]
    for r in rows:
        for k in r.get("stages", {}):
            if k not in keys:
                keys.append(k)
    if not keys:
        return
    print()
    print("| scene | MP | format | preset | seconds | "
          + " | ".join("ridge (in cells)" if k == "ridge" else k for k in keys) + " | rest |")
    print("|---|---|---|---|---|" + "---|" * len(keys) + "---|")
    for r in rows:
        st = r.get("stages")
        if r["preset"] == "floor" or st is None:
            continue
        top = sum(v for k, v in st.items() if k != "ridge")   # ridge is timed inside cells
        print(f"| {r['scene']} | {r['mp']:g} | {r['fmt']} | {r['preset']} | {r['seconds']:.2f} | "
              + " | ".join(f"{st[k]:.2f}" if k in st else "" for k in keys)
              + f" | {r['seconds'] - top:.2f} |")


if __name__ == "__main__":
    sys.exit(main())
