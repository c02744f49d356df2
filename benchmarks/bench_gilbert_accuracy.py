"""Accuracy of the image pipeline across scenes: Gilbert mosaics by cell size, Poisson–Voronoi by seed.

Gilbert tessellations (T-junctions, wedges of every angle, slivers of every width)
are the hardest synthetic scenes: a wedge whose two cracks meet at a few degrees,
or two cracks closer than the crack width w, encloses ground a photo at that
width does not show. This script measures how the errors of the balanced preset
shrink as the cells grow relative to w, so a user can tell which photos of young
mud cracks the issue's accuracy (|Δn| ≤ 0.05, |Δv| ≤ 0.1, |ΔD| ≤ 0.05,
|Δλ| ≤ 0.01) holds for.

For each image side (the same 150-seed Gilbert tessellations, seeds 1, 2, 3, scaled
to the side), crack width and rendering (clean; blur 0.3 w and noise 0.04), the
pipeline's metrics are compared with the true mosaic's, with edges shorter than the
measured crack width contracted (two junctions closer than a crack width are one
in a photo, the pipeline's rule). Cell size is the square root of the mean
interior cell area, in crack widths.

A second table runs the Poisson–Voronoi scene of the tests (100 seeds in a
480 × 400 box, every rendering variant of tests/test_image_accuracy.py) for
many seeds of the pattern, not only the one the tests use, and counts the seeds
within the bounds: the tests pass on their scenes, this shows how far that
generalises. The scene is also scaled by 2 and 3 (960 × 800, 1440 × 1200 px, the
same 100 cells and crack widths), so that the cells are wider in crack widths.

Usage::

    python benchmarks/bench_gilbert_accuracy.py [--sides 1200 2400 3600 5400 7200] [--widths 3 5 8] [--seeds 1 2 3]
        [--voronoi-seeds 1 ... 10] [--voronoi-scales 1 2 3]

Prints two Markdown tables (docs/performance.md quotes them).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from _machine import cpu_model  # noqa: E402  (beside this script)
from test_image_accuracy import BOUNDS, VARIANTS, H, W, contract_short_edges, metrics, visible_interior  # noqa: E402
from crackvision.image import extract_mosaic  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from crackvision.synth import poisson_voronoi  # noqa: E402
from sim import gilbert_tessellation  # noqa: E402

KEYS = tuple(BOUNDS)


def one(seed: int, side: float, width: float, blur: bool) -> tuple[dict, float, float]:
    """Errors (measured - true) of one rendering, its cell size in crack widths, and seconds."""
    scene = gilbert_tessellation(150, size=1.0, rng=seed).transformed(np.eye(2) * side)
    extra = dict(blur=0.3 * width, noise=0.04) if blur else {}
    img, truth = render_mosaic(scene, crack_width=width, rng=0, **extra)
    t = time.perf_counter()
    m, info = extract_mosaic(img)
    dt = time.perf_counter() - t
    a, b = metrics(contract_short_edges(truth, info["crack_width_px"])), metrics(m)
    err = {k: b[k] - a[k] for k in KEYS}
    err["cells"] = (b["cells"] - a["cells"]) / a["cells"]
    size = float(np.sqrt(truth.cell_areas[truth.interior].mean())) / width
    return err, size, dt


def voronoi_table(seeds, scales) -> None:
    """Poisson–Voronoi, every test rendering, many pattern seeds: how many within the bounds."""
    print("\n| scene (px) | rendering | cell size (w) | seeds within all bounds | max abs Δn | max abs Δv "
          "| max abs ΔD | max abs Δλ | interior cells outside visible ± 2 % | seeds failing |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for scale in scales:
        for name, render in VARIANTS.items():
            voronoi_row(seeds, scale, name, render)


def voronoi_row(seeds, scale: int, name: str, render: dict) -> None:
    size = (scale * W, scale * H)
    width = render.get("crack_width", 4.0)
    worst = dict.fromkeys(KEYS, 0.0)
    fails, count_fails = [], 0
    for seed in seeds:
        img, truth = render_mosaic(poisson_voronoi(100, size=size, rng=seed), rng=0, **render)
        m, info = extract_mosaic(img)
        a, b = metrics(contract_short_edges(truth, info["crack_width_px"])), metrics(m)
        bad = False
        for k in KEYS:
            worst[k] = max(worst[k], abs(b[k] - a[k]))
            bad |= abs(b[k] - a[k]) > BOUNDS[k]
        lo, hi = visible_interior(truth, width)
        if not 0.98 * lo <= b["cells"] <= 1.02 * hi:
            bad = True
            count_fails += 1
        if bad:
            fails.append(seed)
    cell = np.sqrt(size[0] * size[1] / 100) / width
    print(f"| {size[0]} × {size[1]} | {name} | {cell:.0f} | {len(seeds) - len(fails)} / {len(seeds)} | "
          + " | ".join(f"{worst[k]:.3f}" for k in KEYS)
          + f" | {count_fails} | {', '.join(map(str, fails)) or '-'} |", flush=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sides", type=int, nargs="+", default=[1200, 2400, 3600, 5400, 7200])
    ap.add_argument("--widths", type=float, nargs="+", default=[3.0, 5.0, 8.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--voronoi-seeds", type=int, nargs="+", default=list(range(1, 11)))
    ap.add_argument("--voronoi-scales", type=int, nargs="+", default=[1, 2, 3])
    args = ap.parse_args(argv)
    print(f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}. Balanced preset; seeds {args.seeds}.\n")
    print("| side (px) | w (px) | rendering | cell size (w) | Δn mean (max abs) | Δv mean (max abs) "
          "| ΔD mean (max abs) | Δλ mean (max abs) | interior cells, % (max abs) | within the issue's bounds | s per photo |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for side in args.sides:
        for width in args.widths:
            for blur in (False, True):
                runs = [one(s, side, width, blur) for s in args.seeds]
                errs = {k: np.array([r[0][k] for r in runs]) for k in (*KEYS, "cells")}
                size = np.mean([r[1] for r in runs])
                secs = np.mean([r[2] for r in runs])
                ok = all(np.abs(errs[k]).max() <= BOUNDS[k] for k in KEYS) and np.abs(errs["cells"]).max() <= 0.02
                cols = [f"{errs[k].mean():+.3f} ({np.abs(errs[k]).max():.3f})" for k in KEYS]
                cols.append(f"{100 * errs['cells'].mean():+.1f} ({100 * np.abs(errs['cells']).max():.1f})")
                name = "blur 0.3 w, noise 0.04" if blur else "clean"
                print(f"| {side} | {width:g} | {name} | {size:.0f} | " + " | ".join(cols)
                      + f" | {'yes' if ok else 'no'} | {secs:.1f} |", flush=True)
    voronoi_table(args.voronoi_seeds, args.voronoi_scales)


if __name__ == "__main__":
    main()
