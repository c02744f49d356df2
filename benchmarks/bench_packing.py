"""How well the packing reading places its nodes: rendered combs of regular hexagons, and the brood frame.

Combs of pointy-top regular hexagons (``comb()`` of ``tests/test_packing.py``: random dark,
mid and light fills, light walls, blur 0.7 px, Gaussian noise), 400 px across, read
with ``extract_mosaic(img, scene="packing")`` and measured at the mosaic's r_min. The
truth: n = 3, v = 6, D = 1, λ = 4πA/P² = π√3/6 = 0.9069 (a regular hexagon). The
table gives measured − true, and the seconds per comb (extract_mosaic). Then the
brood frame (``sample_images/honeycomb_brood_frame.jpg``, balanced preset): n, v, D,
λ and the interior cells measured (its truth is not known).

Usage::

    python benchmarks/bench_packing.py

Prints Markdown tables.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from _machine import machine_line  # noqa: E402
from test_packing import comb  # noqa: E402

from crackvision.image import extract_mosaic  # noqa: E402
from crackvision.measure import measure  # noqa: E402
from crackvision.metrics import compute_metrics  # noqa: E402

PHOTO = os.path.join(HERE, "..", "sample_images", "honeycomb_brood_frame.jpg")
HEX_LAMBDA = np.pi * np.sqrt(3.0) / 6.0
# (spacing px, wall px, noise, seed)
COMBS = [(13.0, 1.65, 0.04, 1), (13.0, 1.65, 0.08, 2), (18.0, 2.2, 0.04, 1), (18.0, 2.2, 0.08, 2),
         (22.0, 2.0, 0.04, 1), (26.0, 3.3, 0.04, 1), (26.0, 3.3, 0.08, 2)]


def main() -> int:
    print("command: python benchmarks/bench_packing.py")
    print(f"machine: {machine_line()}\n")
    print("| spacing (px) | wall (px) | noise | seed | interior cells / whole | n − 3 | v − 6 | D − 1 | λ − 0.9069 "
          "| s per comb |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spacing, wall, noise, seed in COMBS:
        nx = int(400 / spacing)
        img, whole = comb(nx, nx, spacing=spacing, wall=wall, noise=noise, seed=seed)
        t = time.perf_counter()
        m, info = extract_mosaic(img, scene="packing")
        dt = time.perf_counter() - t
        d = compute_metrics(m, r_min=info["r_min"], n_boot=0).to_dict()
        print(f"| {spacing:g} | {wall:g} | {noise:g} | {seed} | {int(m.interior.sum())} / {whole} | "
              f"{d['n'] - 3:+.3f} | {d['v'] - 6:+.3f} | {d['D'] - 1:+.3f} | {d['lambda'] - HEX_LAMBDA:+.4f} | "
              f"{dt:.2f} |")
    r = measure(PHOTO, n_boot=0)
    d = r.to_dict()
    print("\n| brood frame (balanced) | n | v | D | λ | interior cells measured | set aside (off the lattice) |")
    print("|---|---|---|---|---|---|---|")
    print(f"| honeycomb_brood_frame.jpg | {d['n']:.3f} | {d['v']:.3f} | {d['D']:.3f} | {d['lambda']:.3f} | "
          f"{d['cells']} | {d['off_lattice_cells']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
