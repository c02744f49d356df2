"""Regenerate the synthetic sample photos, their true mosaics, the overlays and the metrics table.

Run from the repository root::

    python sample_images/make_samples.py

Writes ``sample_images/synthetic_*.jpg`` (+ ``*_truth.geojson``); an overlay of every
sample photo into ``docs/img/overlay_<stem>.png`` (the traced cracks coloured by crack
generation), and for the mud photos (``mud_*``) also the overlay of the primary network
alone, ``docs/img/overlay_<stem>_primary.png`` (measured with ``network="primary"``);
and the Markdown metrics table, which it prints and writes into ``sample_images/README.md``
between the ``<!-- metrics table -->`` markers.

Every photo is measured with the defaults (balanced preset, automatic polarity and scene,
``rng=0``); a photo on which they find no interior cell is measured with each crack
polarity given in turn, and its row says which.
"""

from __future__ import annotations

import dataclasses
import glob
import os
import sys

import cv2

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from crackvision.io import write_mosaic  # noqa: E402
from crackvision.measure import measure  # noqa: E402
from crackvision.metrics import compute_metrics  # noqa: E402
from crackvision.overlay import write_overlay  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from crackvision.synth import hexagon_lattice, poisson_voronoi  # noqa: E402

KEYS = ("n", "v", "D", "lambda", "p", "d_H", "d_M", "cells")
PRIMARY = ("n", "v", "lambda", "p", "cells")
PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp")
N_BOOT = 1000
RNG = 0
#: Overlays larger than this are drawn again at a lower dpi.
MAX_BYTES = 1_500_000
README = os.path.join(HERE, "README.md")
BEGIN, END = "<!-- metrics table: written by make_samples.py -->", "<!-- end of metrics table -->"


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


def save_overlay(result, path, dpi=None):
    """The overlay as a 256-colour PNG (keeps the docs small); drawn again at a lower dpi while over MAX_BYTES."""
    from PIL import Image

    while True:
        write_overlay(result, path, dpi=dpi)
        with Image.open(path) as im:
            small = im.convert("RGB").quantize(256)
            dpi_used = dpi or round(im.width / 9.0)
        small.save(path, optimize=True)
        if os.path.getsize(path) <= MAX_BYTES or dpi_used <= 80:
            return os.path.getsize(path)
        dpi = int(dpi_used * 0.8)


def measured(path):
    """The photo measured with the defaults; when they find no interior cell, with each crack polarity given.

    Returns the result, a note for the table's ``values`` column (empty for the defaults) and the options given.
    """
    from crackvision.errors import NoInteriorCellsError

    try:
        return measure(path, n_boot=N_BOOT, rng=RNG, keep_image=True), "", {}
    except NoInteriorCellsError:
        for cracks in ("dark", "light"):
            try:
                r = measure(path, n_boot=N_BOOT, rng=RNG, keep_image=True, cracks=cracks)
            except NoInteriorCellsError:
                continue
            return r, f" (cracks={cracks}: the defaults find no interior cell)", {"cracks": cracks}
        raise


def confidence_text(d):
    conf = d.get("confidence")
    if not conf:
        return "–"
    return f"{conf['confidence']:.2f}" + ("" if conf["reliable"] else " NOT RELIABLE")


def primary_cells(d):
    """The primary network's columns, for a photo with more than one crack generation, else blanks."""
    gen = d.get("generations") or {}
    prim = gen.get("primary") or {}
    if (gen.get("levels") or 1) <= 1 or not prim:
        return ["" for _ in PRIMARY]
    return [fmt(prim.get(k), k) for k in PRIMARY]


def table(rows):
    head = ("| image | values | n | v | D | λ | p | d_H (px) | d_M (px) | interior cells | polarity "
            "| crack width (px) | scene | confidence | primary n | primary v | primary λ | primary p "
            "| primary cells |")
    lines = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for name, kind, d in rows:
        if kind.startswith("measured"):
            extra = [d["polarity"], f"{d['crack_width']:.1f}", d["scene"], confidence_text(d)] + primary_cells(d)
        else:
            extra = [""] * (4 + len(PRIMARY))
        lines.append(f"| {name} | {kind} | " + " | ".join([fmt(d[k], k) for k in KEYS] + extra) + " |")
    return "\n".join(lines)


def write_table(text):
    """Replace the table between the markers of README.md (left alone when the markers are missing)."""
    with open(README, encoding="utf-8") as fh:
        doc = fh.read()
    if BEGIN not in doc or END not in doc:
        print("README.md has no metrics-table markers: table printed only", file=sys.stderr)
        return
    a = doc.index(BEGIN) + len(BEGIN)
    b = doc.index(END)
    with open(README, "w", encoding="utf-8") as fh:
        fh.write(doc[:a] + "\n" + text + "\n" + doc[b:])


def main():
    truths = {}
    for name, (img, truth, contract) in synthetic().items():
        cv2.imwrite(os.path.join(HERE, name), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
        write_mosaic(truth, os.path.join(HERE, name.replace(".jpg", "_truth.geojson")), frame="image")
        truths[name] = (truth, contract)
    rows, sizes = [], {}
    photos = sorted(p for p in glob.glob(os.path.join(HERE, "*")) if p.lower().endswith(PHOTO_SUFFIXES))
    for path in photos:
        name = os.path.basename(path)
        stem = os.path.splitext(name)[0]
        r, note, given = measured(path)
        d = r.to_dict()
        ov = os.path.join(ROOT, "docs", "img", f"overlay_{stem}.png")
        sizes[os.path.basename(ov)] = save_overlay(r, ov)
        if name.startswith("mud_"):
            rp = measure(path, n_boot=0, rng=RNG, keep_image=True, network="primary", **given)
            rp = dataclasses.replace(rp, source=f"{name} (primary network)")
            ov = os.path.join(ROOT, "docs", "img", f"overlay_{stem}_primary.png")
            sizes[os.path.basename(ov)] = save_overlay(rp, ov)
        rows.append((name, "measured" + note, d))
        if name in truths:
            truth, contract = truths[name]
            t = compute_metrics(truth, n_boot=0).to_dict()
            rows.append((name, "true", t))
            if contract:
                t2 = compute_metrics(truth, n_boot=0, r_min=d["resolution"]["r_min"]).to_dict()
                rows.append((name, "true, at the photo's r_min", t2))
        print(f"{name}: done", file=sys.stderr)
    text = table(rows)
    print(text)
    write_table(text)
    print("\nd_H_rel and d_M_rel of the photos:", ", ".join(
        f"{name} {fmt(d['d_H_rel'], '')} / {fmt(d['d_M_rel'], '')}" for name, kind, d in rows
        if kind.startswith("measured")))
    print("\noverlays:", ", ".join(f"{k} {v / 1e3:.0f} kB" for k, v in sizes.items()))


if __name__ == "__main__":
    main()
