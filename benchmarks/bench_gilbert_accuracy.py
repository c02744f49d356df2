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
pipeline's metrics are compared with the true mosaic's, as the tests do: the photo's
mosaic is measured at the resolution its pipeline states (``info["r_min"]``, the
junction merge width, about one crack width; two junctions closer than that are one
in a photo), and so is the true mosaic (``docs/metrics.md``, "Resolution"); that is
the verdict. The columns marked "(r=0)" compare the same photo measurement (still at
its r_min) with the true mosaic at r_min = 0, uncontracted. Cell size is the square
root of the mean interior cell area, in crack widths; r_min is given in pixels and
in measured crack widths (mean over the seeds).

A second table runs the Poisson–Voronoi scene of the tests (100 seeds in a
480 × 400 box, every rendering variant of tests/test_image_accuracy.py) for
many seeds of the pattern, not only the one the tests use, and counts the seeds
within the bounds: the tests pass on their scenes, this shows how far that
generalises. The scene is also scaled by 2 and 3 (960 × 800, 1440 × 1200 px, the
same 100 cells and crack widths), so that the cells are wider in crack widths. The
verdict is again against the truth at each photo's r_min (the interior count against
the true interior cells farther than w/2 from the frame, ± 1 px, as in the tests);
the "(r=0)" columns count the same against the uncontracted truth.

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
from test_image_accuracy import BOUNDS, VARIANTS, H, W, at_photo_resolution, metrics, visible_interior  # noqa: E402
from crackvision.image import extract_mosaic  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from crackvision.synth import poisson_voronoi  # noqa: E402
from sim import gilbert_tessellation  # noqa: E402

KEYS = tuple(BOUNDS)


def one(seed: int, side: float, width: float, blur: bool) -> tuple[dict, dict, float, dict, float]:
    """Errors (measured - true) of one rendering against the truth at the photo's r_min and at 0,
    its cell size in crack widths, the pipeline's report and seconds."""
    scene = gilbert_tessellation(150, size=1.0, rng=seed).transformed(np.eye(2) * side)
    extra = dict(blur=0.3 * width, noise=0.04) if blur else {}
    img, truth = render_mosaic(scene, crack_width=width, rng=0, **extra)
    t = time.perf_counter()
    m, info = extract_mosaic(img)
    dt = time.perf_counter() - t
    a, b = at_photo_resolution(truth, m, info)
    a0 = metrics(truth)
    err, err0 = ({k: b[k] - ref[k] for k in KEYS} for ref in (a, a0))
    err["cells"] = (b["cells"] - a["cells"]) / a["cells"]
    err0["cells"] = (b["cells"] - a0["cells"]) / a0["cells"]
    size = float(np.sqrt(truth.cell_areas[truth.interior].mean())) / width
    return err, err0, size, info, dt


def voronoi_table(seeds, scales) -> None:
    """Poisson–Voronoi, every test rendering, many pattern seeds: how many within the bounds."""
    print("\n| scene (px) | rendering | cell size (w) | r_min px (w) | seeds within all bounds | max abs Δn "
          "| max abs Δv | max abs ΔD | max abs Δλ | interior cells outside visible ± 2 % | seeds failing "
          "| seeds within (r=0) | max abs Δn (r=0) | max abs Δv (r=0) | seeds failing (r=0) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for scale in scales:
        for name, render in VARIANTS.items():
            voronoi_row(seeds, scale, name, render)


def voronoi_row(seeds, scale: int, name: str, render: dict) -> None:
    size = (scale * W, scale * H)
    width = render.get("crack_width", 4.0)
    worst, worst0 = dict.fromkeys(KEYS, 0.0), dict.fromkeys(KEYS, 0.0)
    fails, fails0, count_fails = [], [], 0
    r_px, r_w = [], []
    for seed in seeds:
        img, truth = render_mosaic(poisson_voronoi(100, size=size, rng=seed), rng=0, **render)
        m, info = extract_mosaic(img)
        r_px.append(info["resolution_px"])
        r_w.append(info["resolution_crack_widths"])
        a, b = at_photo_resolution(truth, m, info)
        a0 = metrics(truth)
        lo, hi = visible_interior(truth, width)
        count_ok = 0.98 * lo <= b["cells"] <= 1.02 * hi
        count_fails += not count_ok
        for ref, worst_ref, fails_ref in ((a, worst, fails), (a0, worst0, fails0)):
            bad = not count_ok
            for k in KEYS:
                worst_ref[k] = max(worst_ref[k], abs(b[k] - ref[k]))
                bad |= abs(b[k] - ref[k]) > BOUNDS[k]
            if bad:
                fails_ref.append(seed)
    cell = np.sqrt(size[0] * size[1] / 100) / width
    print(f"| {size[0]} × {size[1]} | {name} | {cell:.0f} | {np.mean(r_px):.1f} ({np.mean(r_w):.2f}) "
          f"| {len(seeds) - len(fails)} / {len(seeds)} | "
          + " | ".join(f"{worst[k]:.3f}" for k in KEYS)
          + f" | {count_fails} | {', '.join(map(str, fails)) or '-'} | {len(seeds) - len(fails0)} / {len(seeds)} "
          f"| {worst0['n']:.3f} | {worst0['v']:.3f} | {', '.join(map(str, fails0)) or '-'} |", flush=True)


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
    print("| side (px) | w (px) | rendering | cell size (w) | r_min px (w) | Δn mean (max abs) | Δv mean (max abs) "
          "| ΔD mean (max abs) | Δλ mean (max abs) | interior cells, % (max abs) | within the issue's bounds "
          "| Δn (r=0) | Δv (r=0) | Δλ (r=0) | interior cells, % (r=0) | within (r=0) | s per photo |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    n_ok = n_ok0 = n_rows = 0
    for side in args.sides:
        for width in args.widths:
            for blur in (False, True):
                runs = [one(s, side, width, blur) for s in args.seeds]
                errs, errs0 = ({k: np.array([r[j][k] for r in runs]) for k in (*KEYS, "cells")} for j in (0, 1))
                size = np.mean([r[2] for r in runs])
                r_px = np.mean([r[3]["resolution_px"] for r in runs])
                r_w = np.mean([r[3]["resolution_crack_widths"] for r in runs])
                secs = np.mean([r[4] for r in runs])

                def within(e: dict) -> bool:
                    return bool(all(np.abs(e[k]).max() <= BOUNDS[k] for k in KEYS) and np.abs(e["cells"]).max() <= 0.02)

                def col(e: dict, k: str) -> str:
                    f = 100.0 if k == "cells" else 1.0
                    fmt = "{:+.1f} ({:.1f})" if k == "cells" else "{:+.3f} ({:.3f})"
                    return fmt.format(f * e[k].mean(), f * np.abs(e[k]).max())

                ok, ok0 = within(errs), within(errs0)
                n_ok += ok
                n_ok0 += ok0
                n_rows += 1
                name = "blur 0.3 w, noise 0.04" if blur else "clean"
                print(f"| {side} | {width:g} | {name} | {size:.0f} | {r_px:.1f} ({r_w:.2f}) | "
                      + " | ".join(col(errs, k) for k in (*KEYS, "cells"))
                      + f" | {'yes' if ok else 'no'} | "
                      + " | ".join(col(errs0, k) for k in ("n", "v", "lambda", "cells"))
                      + f" | {'yes' if ok0 else 'no'} | {secs:.1f} |", flush=True)
    print(f"\n{n_ok} of {n_rows} rows within the issue's bounds for every seed against the truth at the photo's r_min; "
          f"{n_ok0} of {n_rows} against the truth at r_min = 0.")
    voronoi_table(args.voronoi_seeds, args.voronoi_scales)


if __name__ == "__main__":
    main()
