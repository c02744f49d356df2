"""D on honeycombs whose sides are only a few crack widths long (the refinement's short-edge limit).

The refinement fits each edge end between 0.75 w + 1 and half the edge from the node, so
edges shorter than about 2.5 w have no points of their own and their nodes keep their
pixel positions; D (regularity) then drops. For hexagon sides of 15-30 px and cracks of
4, 5 and 8 px (rotations 0, 10 and 30 degrees, 600 x 500 px, balanced preset), this
prints ΔD = measured - true and the largest errors of n, v and λ (docs/image.md, "Short edges", quotes it).
The photo's mosaic and the true one are both measured at the resolution the pipeline
states (``info["r_min"]``, about one crack width; printed in px and crack widths, the
range over the three rotations), as the tests do; every true side is longer than it,
so the truth is the same at r_min = 0.

Usage::

    python benchmarks/bench_short_edges.py
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from test_image_accuracy import at_photo_resolution  # noqa: E402
from crackvision.image import extract_mosaic  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from crackvision.synth import hexagon_lattice  # noqa: E402

ROTATIONS = (0, 10, 30)


def span(values, digits: int) -> str:
    """'lo-hi' of `values` rounded to `digits`, or one number when they agree."""
    lo, hi = f"{min(values):.{digits}f}", f"{max(values):.{digits}f}"
    return lo if lo == hi else f"{lo}-{hi}"


def main() -> None:
    print("command: python benchmarks/bench_short_edges.py\n")
    print("| side (px) | w (px) | side / w | r_min px (w) | " + " | ".join(f"ΔD at {r}°" for r in ROTATIONS)
          + " | max abs Δn, Δv, Δλ |")
    print("|---|---|---|---|" + "---|" * len(ROTATIONS) + "---|")
    for side in (15, 20, 25, 30):
        for w in (4, 5, 8):
            row, other, r_px, r_w = [], [0.0, 0.0, 0.0], [], []
            for rot in ROTATIONS:
                mos = hexagon_lattice(domain=(0, 0, 600, 500), side=float(side), rotation=rot, offset=(3, 5))
                img, truth = render_mosaic(mos, crack_width=w, rng=0)
                m, info = extract_mosaic(img)
                a, b = at_photo_resolution(truth, m, info)
                r_px.append(info["resolution_px"])
                r_w.append(info["resolution_crack_widths"])
                row.append(b["D"] - a["D"])
                other = [max(o, abs(b[k] - a[k])) for o, k in zip(other, ("n", "v", "lambda"))]
            print(f"| {side} | {w} | {side / w:.1f} | {span(r_px, 1)} ({span(r_w, 2)}) | "
                  + " | ".join(f"{x:+.3f}" for x in row)
                  + " | " + ", ".join(f"{x:.3f}" for x in other) + " |", flush=True)


if __name__ == "__main__":
    main()
