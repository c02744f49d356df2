"""Regenerate the synthetic sample photos, their true mosaics, the overlays and the metrics table.

Run from the repository root::

    python sample_images/make_samples.py

Writes ``sample_images/synthetic_*.jpg`` (+ ``*_truth.geojson``), overlays of every
sample photo into ``docs/img/overlay_*.png``, and prints the Markdown table of
``sample_images/README.md``.
"""

from __future__ import annotations

import glob
import os
import sys

import cv2

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

from crackvision.io import write_mosaic  # noqa: E402
from crackvision.measure import measure  # noqa: E402
from crackvision.metrics import compute_metrics  # noqa: E402
from crackvision.overlay import write_overlay  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from crackvision.synth import hexagon_lattice, poisson_voronoi  # noqa: E402

KEYS = ("n", "v", "D", "lambda", "p", "d_H", "d_M", "cells")


def synthetic():
    """The two rendered samples and their true metrics."""
    out = {}
    hexes = hexagon_lattice(domain=(0, 0, 900, 700), side=30.0, rotation=8.0, offset=(5, 7))
    img, truth = render_mosaic(hexes, crack_width=5, blur=1.0, noise=0.02, texture=0.05, polarity="light",
                               jpeg=92, rng=2)
    out["synthetic_honeycomb.jpg"] = (img, truth, False)
    mud = poisson_voronoi(300, size=(900, 700), rng=5)
    img, truth = render_mosaic(mud, crack_width=4, blur=0.8, noise=0.02, gradient=0.3, texture=0.06, spurs=0.2,
                               gaps=0.1, jpeg=90, rng=3)
    out["synthetic_mudcrack.jpg"] = (img, truth, True)
    return out


def fmt(x, k):
    if x is None:
        return "–"
    return str(x) if k == "cells" else f"{x:.3f}"


def main():
    truths = {}
    for name, (img, truth, contract) in synthetic().items():
        cv2.imwrite(os.path.join(HERE, name), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
        write_mosaic(truth, os.path.join(HERE, name.replace(".jpg", "_truth.geojson")))
        truths[name] = (truth, contract)
    rows = []
    photos = sorted(p for p in glob.glob(os.path.join(HERE, "*")) if p.lower().endswith((".jpg", ".png", ".tif",
                                                                                         ".tiff", ".bmp")))
    for path in photos:
        name = os.path.basename(path)
        r = measure(path, n_boot=1000, keep_image=True)
        d = r.to_dict()
        stem = os.path.splitext(name)[0]
        ov = os.path.join(ROOT, "docs", "img", f"overlay_{stem}.png")
        write_overlay(r, ov, dpi=90)
        from PIL import Image

        with Image.open(ov) as im:  # a 256-colour palette keeps the docs small
            small = im.convert("RGB").quantize(256)
        small.save(ov, optimize=True)
        rows.append((name, "measured", d))
        if name in truths:
            truth, contract = truths[name]
            t = compute_metrics(truth, n_boot=0).to_dict()
            rows.append((name, "true", t))
            if contract:
                t2 = compute_metrics(truth, n_boot=0, r_min=d["resolution"]["r_min"]).to_dict()
                rows.append((name, "true, at the photo's r_min", t2))
        print(f"{name}: done", file=sys.stderr)
    print("| image | values | n | v | D | λ | p | d_H (px) | d_M (px) | interior cells | polarity | crack width (px) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, kind, d in rows:
        extra = (f"{d['polarity']} | {d['crack_width']:.1f}" if kind == "measured" else " | ")
        print(f"| {name} | {kind} | " + " | ".join(fmt(d[k], k) for k in KEYS) + f" | {extra} |")
    print("\nd_H_rel and d_M_rel of the photos:", ", ".join(
        f"{name} {d['d_H_rel']:.2f} / {d['d_M_rel']:.3f}" for name, kind, d in rows if kind == "measured"))


if __name__ == "__main__":
    main()
