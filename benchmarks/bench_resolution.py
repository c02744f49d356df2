"""The sample photos at full and at half resolution, and through each preset: how much the metrics move.

The issue asks that the same scene at half resolution give the same n, v, D, λ
within the stated accuracy. The tests check it on rendered scenes (a CVT mosaic at
1x, 0.5x and rotated by 30°). This script runs every photo of sample_images/ (real
and synthetic) through the balanced preset as it is and downsampled by 2
(cv2.INTER_AREA), and prints the differences, the interior cell counts and the crack
widths measured (at half resolution, times 2).

A second table runs every photo through each preset (fast, balanced, accurate) at
its own size, with the working scale and whether the crack mask ran the black
top-hat (decided by the Otsu effectiveness of the scene at that scale: below 0.80 it
runs), since on real photos the presets differ by more than on rendered ones.

Every mosaic is measured at the resolution its pipeline states (``info["r_min"]``,
about one crack width), as ``crackvision measure`` does.

Usage::

    python benchmarks/bench_resolution.py

Prints a Markdown table (docs/performance.md quotes it).
"""

from __future__ import annotations

import glob
import os
import platform
import sys

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from _machine import cpu_model  # noqa: E402  (beside this script)
from test_image_accuracy import BOUNDS, metrics  # noqa: E402
from crackvision.image import extract_mosaic  # noqa: E402

KEYS = tuple(BOUNDS)


def main() -> None:
    print(f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}. "
          "Balanced preset; half = cv2.resize(..., fx=0.5, fy=0.5, INTER_AREA).\n")
    print("| photo | pixels | Δn | Δv | ΔD | Δλ | interior cells 1x / 0.5x | crack width 1x / 0.5x (px of 1x) "
          "| within the issue's bounds |")
    print("|---|---|---|---|---|---|---|---|---|")
    files = sorted(glob.glob(os.path.join(HERE, "..", "sample_images", "*.jpg"))
                   + glob.glob(os.path.join(HERE, "..", "sample_images", "*.png")))
    for f in files:
        img = cv2.imread(f, cv2.IMREAD_COLOR)[:, :, ::-1].copy()
        res = []
        for s in (1.0, 0.5):
            im = img if s == 1.0 else cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
            m, info = extract_mosaic(im)
            res.append((metrics(m, info["r_min"]), info["crack_width_px"] / s))
        (a, wa), (b, wb) = res
        d = {k: b[k] - a[k] for k in KEYS}
        ok = all(abs(d[k]) <= BOUNDS[k] for k in KEYS)
        print(f"| {os.path.basename(f)} | {img.shape[1]}×{img.shape[0]} | "
              + " | ".join(f"{d[k]:+.3f}" for k in KEYS)
              + f" | {a['cells']} / {b['cells']} | {wa:.1f} / {wb:.1f} | {'yes' if ok else 'no'} |", flush=True)
    print("\n| photo | preset | working scale | top-hat | n | v | D | λ | interior cells |")
    print("|---|---|---|---|---|---|---|---|---|")
    for f in files:
        for preset in ("fast", "balanced", "accurate"):
            m, info = extract_mosaic(f, preset=preset)
            a = metrics(m, info["r_min"])
            hat = info["stages"]["tophat"]
            eta = hat.split("effectiveness ")[1][:5]
            print(f"| {os.path.basename(f)} | {preset} | {info['working_scale']:.2f} | "
                  f"{'run' if hat.startswith('run') else 'skipped'} (η {eta}) | "
                  + " | ".join(f"{a[k]:.3f}" for k in KEYS) + f" | {a['cells']} |", flush=True)


if __name__ == "__main__":
    main()
