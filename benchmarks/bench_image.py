"""Speed, memory and accuracy of the image pipeline, per preset, on 1, 4 and 12 megapixel photos.

For each scene (a honeycomb and a Poisson–Voronoi mud-crack pattern, the same cells
rendered at each resolution with cracks 0.35 % of the width wide, light blur,
noise, a lighting gradient and JPEG compression; and the Poisson–Voronoi pattern
with cracks 3 px wide at every resolution, which keeps the working scale of the
fast and balanced presets high) and each preset, the whole
``crackvision measure PHOTO --json`` process (defaults: 1000 bootstrap resamples, d_H) is timed (wall clock, imports
included) and its peak memory read; the metrics it prints are compared with the
true mosaic's. The floor, measured in the same run on the same files, is a minimal
Python process that reads the photo with cv2.imread, thresholds it (Otsu) and runs
skimage.morphology.skeletonize.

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

Prints a Markdown table (docs/performance.md quotes it).
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import platform
import subprocess
import sys
import tempfile

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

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
        "sys.stderr.write(f'{dt} {resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss} {r.returncode}\\n')\n"
        "sys.stdout.buffer.write(r.stdout)\n")


def timed(cmd: list[str]) -> tuple[float, float, str]:
    """Wall seconds, peak RSS (MB) and stdout of one child process."""
    p = subprocess.run([sys.executable, "-c", WRAP, *cmd], capture_output=True)
    dt, rss, code = p.stderr.decode().strip().splitlines()[-1].split()
    if int(code) != 0:
        raise RuntimeError(f"{cmd} failed")
    return float(dt), float(rss) / 1024.0, p.stdout.decode()


def scenes():
    # the same cells at every resolution: a 4 x 3 box
    hexes = hexagon_lattice(domain=(0, 0, 4.0, 3.0), side=0.085, rotation=9.0, offset=(0.013, 0.021))
    pv = poisson_voronoi(500, size=(4.0, 3.0), rng=11)
    return {"honeycomb": hexes, "voronoi": pv, "voronoi_thin": pv}


def reference(truth, r_min: float, cache: dict) -> dict:
    """The true mosaic's metrics at resolution `r_min` (px), computed once per r_min."""
    if r_min not in cache:
        cache[r_min] = compute_metrics(truth, n_boot=0, r_min=r_min).to_dict()
    return cache[r_min]


def delta(d: dict, ref: dict, keys) -> dict:
    """measured - true for each of `keys` (NaN where either is undefined)."""
    return {k: (d[k] - ref[k]) if d[k] is not None and ref[k] is not None else float("nan") for k in keys}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[1, 4, 12], help="megapixels")
    ap.add_argument("--presets", nargs="+", default=["fast", "balanced", "accurate"])
    ap.add_argument("--repeat", type=int, default=2, help="timings per run (the minimum is kept)")
    ap.add_argument("--out", default=None, help="folder for the rendered photos (default: a temporary one)")
    args = ap.parse_args(argv)
    # timed as installed: pip compiles the package's bytecode at install time
    compileall.compile_dir(os.path.join(HERE, "..", "crackvision"), quiet=1)
    out = args.out or tempfile.mkdtemp(prefix="bench_image_")
    os.makedirs(out, exist_ok=True)
    cpu = cpu_model()
    print(f"machine: {os.cpu_count()} CPUs, {cpu}, Python {platform.python_version()}, "
          f"OpenCV {cv2.__version__}, numpy {np.__version__}")
    print(f"command: python benchmarks/bench_image.py --sizes {' '.join(f'{s:g}' for s in args.sizes)} "
          f"--repeat {args.repeat}")
    print()
    rows = []
    for name, mos in scenes().items():
        for mp in args.sizes:
            k = float(np.sqrt(mp * 1e6 / 12.0))  # px per unit: the box is 4 x 3
            crack = 3.0 if name == "voronoi_thin" else 0.0035 * 4.0 * k   # thin: 3 px at every size
            img, truth = render_mosaic(mos, px_per_unit=k, crack_width=crack, blur=0.25 * crack, noise=0.02,
                                       gradient=0.2, jpeg=90, supersample=1, rng=1)
            path = os.path.join(out, f"{name}_{mp:g}mp.jpg")
            cv2.imwrite(path, img, [cv2.IMWRITE_JPEG_QUALITY, 95])
            refs = {}
            ref0 = reference(truth, 0.0, refs)
            floor = min(timed([sys.executable, "-c", FLOOR, path])[0] for _ in range(args.repeat))
            floor_rss = timed([sys.executable, "-c", FLOOR, path])[1]
            rows.append(dict(scene=name, mp=mp, preset="floor", seconds=floor, ratio=1.0, rss=floor_rss, err={},
                             cells=None, true_cells=ref0["cells"]))
            for preset in args.presets:
                best = None
                for _ in range(args.repeat):
                    dt, rss, text = timed([sys.executable, "-m", "crackvision.cli", "measure", path, "--json",
                                           "--preset", preset])
                    if best is None or dt < best[0]:
                        best = (dt, rss, text)
                dt, rss, text = best
                d = json.loads(text)
                res = d["resolution"]
                ref = reference(truth, res["r_min"], refs)
                rows.append(dict(scene=name, mp=mp, preset=preset, seconds=dt, ratio=dt / floor, rss=rss,
                                 err=delta(d, ref, KEYS), err0=delta(d, ref0, KEYS0), cells=d["cells"],
                                 true_cells=ref["cells"], true_cells0=ref0["cells"], crack=crack,
                                 scale=d["working_scale"], r_px=res["px"], r_w=res["crack_widths"]))
                print(f"  {name} {mp:g} MP {preset}: {dt:.2f} s ({dt / floor:.2f}x floor)", file=sys.stderr)
    print("| scene | MP | preset | seconds | × floor | peak MB | working scale | r_min px (w) | Δn | Δv | ΔD | Δλ | Δp "
          "| Δd_H_rel | interior cells (true) | Δn (r=0) | Δv (r=0) | Δp (r=0) | true cells (r=0) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["preset"] == "floor":
            print(f"| {r['scene']} | {r['mp']:g} | floor | {r['seconds']:.2f} | 1.00 | {r['rss']:.0f} | | | | | | | | "
                  f"| | | | | ({r['true_cells']}) |")
            continue
        e, e0 = r["err"], r["err0"]
        print(f"| {r['scene']} | {r['mp']:g} | {r['preset']} | {r['seconds']:.2f} | {r['ratio']:.2f} | "
              f"{r['rss']:.0f} | {r['scale']:.2f} | {r['r_px']:.1f} ({r['r_w']:.2f}) | "
              + " | ".join(f"{e[k]:+.3f}" for k in KEYS)
              + f" | {r['cells']} ({r['true_cells']}) | " + " | ".join(f"{e0[k]:+.3f}" for k in KEYS0)
              + f" | ({r['true_cells0']}) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
