"""Accuracy of the balanced preset on every synthetic family, on photos larger than the tests'.

The tests (tests/test_image_accuracy.py) check each family on 480 × 400 px scenes.
This script renders the same families on 1920 × 1600 px (3 MP, so the balanced
preset works at its reduced working scale, as on a real camera photo), with cells
three times as large as the tests' (honeycomb side 78 px, squares 120 px, bricks
192 × 96 px, 178 Poisson–Voronoi and CVT cells, 100 Gilbert seeds on 1920 × 1920 px),
in every rendering of the tests (cracks 3, 5 and 8 px; blur 1.2 px + noise 0.04;
lighting gradient + texture; spurs + gaps; light walls + JPEG 85), and compares the
metrics with the true mosaic's, as the tests do: the photo's mosaic is measured at the
resolution its pipeline states (``info["r_min"]``, the junction merge width, about one
crack width; two junctions closer than that are one in a photo), and so is the true
mosaic (``docs/metrics.md``, "Resolution"), for every family. The interior-cell count
is compared with the true interior cells farther than w/2 from the frame (as in the
tests; ± 1 px).

"Within the bounds" is the issue's: |Δn| ≤ 0.05, |Δv| ≤ 0.1, |ΔD| ≤ 0.05,
|Δλ| ≤ 0.01, the interior count within 2 %, and on the honeycomb, the squares and the
CVT p exact (Δp = 0), on the honeycomb d_H ≤ 1.5 px. That verdict is against the truth
at the photo's r_min. The columns marked "(r=0)" compare the same photo measurement
(still at its r_min) with the true mosaic at r_min = 0, uncontracted, with the same
bounds in their own verdict column: the difference between the two references is what
the resolution rule accounts for.

A second table checks invariance: each family's mosaic is made on a square of side
2600 px around the frame and clipped to the frame (1×), the 1× photo is downsampled
by 2 (``cv2.INTER_AREA``, 0.5×), and the mosaic rotated by 30° about the frame's
centre is clipped to the frame and rendered (30°); cracks 6 px wide with blur 0.8 px,
as in the tests' invariance check. Each photo is measured at its own r_min, as
``crackvision measure`` does. The table gives the spread (largest minus smallest of
the three) of n, v, D and λ, which the issue bounds like the errors.

Usage::

    python benchmarks/bench_accuracy.py [--families honeycomb squares bricks voronoi cvt gilbert]
        [--renderings w3 w5 ...] [--no-invariance]

Prints two Markdown tables (docs/performance.md quotes them).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import cv2
import numpy as np
from shapely.geometry import box as shapely_box

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, ".."), os.path.join(HERE, "..", "tests")]  # the repo and its tests

from _machine import cpu_model  # noqa: E402  (beside this script)
from test_image_accuracy import (BOUNDS, VARIANTS, at_photo_resolution, metrics, rotated_clipped,  # noqa: E402
                                 visible_interior)
from crackvision.image import extract_mosaic  # noqa: E402
from crackvision.mosaic import Mosaic  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from crackvision.synth import brick_wall, centroidal_voronoi, hexagon_lattice, poisson_voronoi, square_lattice  # noqa: E402
from sim import gilbert_tessellation  # noqa: E402

W, H = 1920, 1600
KEYS = tuple(BOUNDS)


def scenes() -> dict:
    """Family -> (true mosaic, p exact?, d_H bound in px or None)."""
    box = (0, 0, W, H)
    return {
        "honeycomb": (lambda: hexagon_lattice(domain=box, side=78.0, rotation=7, offset=(3, 5)), True, 1.5),
        "squares": (lambda: square_lattice(domain=box, side=120.0, rotation=12, offset=(3, 5)), True, None),
        "bricks": (lambda: brick_wall(domain=box, width=192, height=96, offset=(7, 9)), False, None),
        "voronoi": (lambda: poisson_voronoi(178, size=(W, H), rng=3), False, None),
        "cvt": (lambda: centroidal_voronoi(178, size=(W, H), rng=3, tol=1e-6), True, None),
        "gilbert": (lambda: gilbert_tessellation(100, size=1.0, rng=1).transformed(np.eye(2) * W), False, None),
    }


def big_scenes(side: float = 2600.0) -> dict:
    """Family -> a mosaic on a square of `side` px centred on the frame's centre."""
    x0, y0 = W / 2 - side / 2, H / 2 - side / 2
    sq = (x0, y0, x0 + side, y0 + side)
    k = (side / W) * (side / H)   # as many cells per area as in the accuracy table
    shift = np.array([x0, y0])
    return {
        "honeycomb": lambda: hexagon_lattice(domain=sq, side=78.0, rotation=7, offset=(3, 5)),
        "squares": lambda: square_lattice(domain=sq, side=120.0, rotation=12, offset=(3, 5)),
        "bricks": lambda: brick_wall(domain=sq, width=192, height=96, offset=(7, 9)),
        "voronoi": lambda: poisson_voronoi(int(178 * k), size=(side, side), rng=3).transformed(np.eye(2), shift),
        "cvt": lambda: centroidal_voronoi(int(178 * k), size=(side, side), rng=3, tol=1e-6).transformed(np.eye(2), shift),
        "gilbert": lambda: gilbert_tessellation(int(100 * side**2 / W**2), size=1.0, rng=1).transformed(np.eye(2) * side, shift),
    }


def clipped(m: Mosaic, deg: float) -> Mosaic:
    """`m` (centred on the frame) rotated by `deg` about the frame's centre, clipped to the frame."""
    return rotated_clipped(m, deg, shapely_box(0, 0, W, H))


def invariance_table(families) -> int:
    print("\n| family | n 1× / 0.5× / 30° | v | D | λ | interior cells | spread within the issue's bounds |")
    print("|---|---|---|---|---|---|---|")
    ok_all = 0
    table = big_scenes()
    for family in families:
        big = table[family]()
        img, _ = render_mosaic(clipped(big, 0.0), crack_width=6, blur=0.8, rng=1)
        half = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
        rot, _ = render_mosaic(clipped(big, 30.0), crack_width=6, blur=0.8, rng=1)
        res = [metrics(m, info["r_min"]) for m, info in (extract_mosaic(x) for x in (img, half, rot))]
        ok = all(max(r[k] for r in res) - min(r[k] for r in res) <= BOUNDS[k] for k in KEYS)
        ok_all += ok
        cols = [" / ".join(f"{r[k]:.3f}" for r in res) for k in KEYS]
        print(f"| {family} | " + " | ".join(cols) + f" | {' / '.join(str(r['cells']) for r in res)} "
              f"| {'yes' if ok else 'no'} |", flush=True)
    print(f"\n{ok_all} of {len(families)} families within the bounds at 1×, 0.5× and 30°.")
    return ok_all


def within(b: dict, ref: dict, visible: tuple[int, int], p_exact: bool, d_H_max: float | None) -> bool:
    """The issue's bounds on the measured metrics `b` against the reference `ref`."""
    ok = all(abs(b[k] - ref[k]) <= BOUNDS[k] for k in KEYS) and 0.98 * visible[0] <= b["cells"] <= 1.02 * visible[1]
    if p_exact:
        ok &= b["p"] == ref["p"]
    if d_H_max is not None:
        ok &= b["d_H"] <= d_H_max
    return bool(ok)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="+", default=list(scenes()))
    ap.add_argument("--renderings", nargs="+", default=list(VARIANTS))
    ap.add_argument("--no-invariance", action="store_true", help="skip the invariance table")
    args = ap.parse_args(argv)
    print(f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}. Balanced preset.\n")
    print("| family | rendering | cell size (w) | working scale | r_min px (w) | Δn | Δv | ΔD | Δλ | Δp | d_H (px) "
          "| interior cells (visible) | within the issue's bounds | Δn (r=0) | Δv (r=0) | ΔD (r=0) | Δλ (r=0) "
          "| Δp (r=0) | within (r=0) | s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    table = scenes()
    n_ok = n_ok0 = n_all = 0
    for family in args.families:
        make, p_exact, d_H_max = table[family]
        mosaic = make()
        for name in args.renderings:
            render = VARIANTS[name]
            w = render.get("crack_width", 4.0)
            img, truth = render_mosaic(mosaic, rng=0, **render)
            t = time.perf_counter()
            m, info = extract_mosaic(img)
            dt = time.perf_counter() - t
            a, b = at_photo_resolution(truth, m, info)   # both at the photo's r_min: the verdict
            a0 = metrics(truth)                          # the truth uncontracted (r_min = 0)
            lo, hi = visible_interior(truth, w)
            ok, ok0 = (within(b, ref, (lo, hi), p_exact, d_H_max) for ref in (a, a0))
            n_ok += ok
            n_ok0 += ok0
            n_all += 1
            size = float(np.sqrt(truth.cell_areas[truth.interior].mean())) / w
            vis = f"{lo}" if lo == hi else f"{lo}-{hi}"
            print(f"| {family} | {name} | {size:.0f} | {info['working_scale']:.2f} | "
                  f"{info['resolution_px']:.1f} ({info['resolution_crack_widths']:.2f}) | "
                  + " | ".join(f"{b[k] - a[k]:+.3f}" for k in (*KEYS, "p"))
                  + f" | {b['d_H']:.2f} | {b['cells']} ({vis}) | {'yes' if ok else 'no'} | "
                  + " | ".join(f"{b[k] - a0[k]:+.3f}" for k in (*KEYS, "p"))
                  + f" | {'yes' if ok0 else 'no'} | {dt:.1f} |", flush=True)
    print(f"\n{n_ok} of {n_all} renderings within the issue's bounds against the truth at the photo's r_min; "
          f"{n_ok0} of {n_all} against the truth at r_min = 0.")
    if not args.no_invariance:
        invariance_table(args.families)


if __name__ == "__main__":
    main()
