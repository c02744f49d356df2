"""The brood frame's cells on and off the packing's lattice, in windows judged by eye.

``sample_images/honeycomb_brood_frame.jpg`` (balanced preset) is read as a packing;
interior cells off the packing's lattice are set aside (not measured). Windows of the
photo (pixels, x = column, y = row), each judged by eye:

- capped honey (x 560–1400, y 20–100): flat caps, no cell walls seen but for three
  open cells near x 1130–1200;
- comb (x 200–1500, y 200–700): every cell's walls visible;
- wooden frame (x > 1870, y 500–720): no cells;
- bee (x 100–180, y 290–380): no cells.

For each window, the cells whose centroid lies in it that the mosaic's geometry makes
interior (away from the frame), and how many of those are measured and set aside.

Usage::

    python benchmarks/bench_brood.py

Prints a Markdown table (docs/image.md quotes it).
"""

from __future__ import annotations

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

from crackvision.measure import measure  # noqa: E402

PHOTO = os.path.join(HERE, "..", "sample_images", "honeycomb_brood_frame.jpg")
WINDOWS = {"capped honey": (560, 1400, 20, 100), "comb": (200, 1500, 200, 700),
           "wooden frame": (1870, np.inf, 500, 720), "bee": (100, 180, 290, 380)}


def main() -> int:
    r = measure(PHOTO, n_boot=0)
    m = r.mosaic
    aside = np.asarray(r.info["off_lattice"], bool)
    x, y = m.cell_centroids.T
    print("command: python benchmarks/bench_brood.py (balanced preset)\n")
    print("| window (x, y) | interior cells away from the frame | measured | set aside (off the lattice) |")
    print("|---|---|---|---|")
    for name, (x0, x1, y0, y1) in WINDOWS.items():
        inside = (x > x0) & (x < x1) & (y > y0) & (y < y1) & (m.interior | aside)
        print(f"| {name} ({x0:g}–{x1:g}, {y0:g}–{y1:g}) | {int(inside.sum())} | {int((inside & m.interior).sum())} | "
              f"{int((inside & aside).sum())} |".replace("–inf", "–"))
    print(f"\nwhole photo: {int(m.interior.sum())} measured, {int(aside.sum())} set aside; "
          f"stage: {r.info['stages']['lattice']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
