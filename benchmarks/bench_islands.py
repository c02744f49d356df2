"""Ground the photo shows that becomes no cell: islands on real photos, lost cells on rendered ones.

The cell stage (crackvision/image/skeleton.py) makes no cell of ground that the gap
closing fills (strips narrower than ≈ 1.5 w) or that holds no disk 1.5 w across (2 w
for regions under 1 % of the median cell). This script shows what that removes. It
runs the balanced preset and keeps the crack mask the cell stage received (by
wrapping ``partition_cells``); every 4-connected component of ground in that mask
(after gap bridging, before the closing) that holds no cell's main part and does not
touch the frame is counted, by the diameter of the largest disk its ground holds, in
crack widths. On rendered scenes each is also looked up in the true mosaic: a
component inside a true interior cell of which no measured cell holds the main part
is a lost cell.

With ``--crops DIR`` it writes, for each photo, the components holding a disk at
least 1 w across, outlined in red on the photo (docs/img/islands_*.jpg; at most 12 per photo).

Usage::

    python benchmarks/bench_islands.py [--crops docs/img]

Prints a Markdown table (docs/image.md and docs/performance.md quote it).
"""

from __future__ import annotations

import argparse
import glob
import os
import sys

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, os.path.join(HERE, ".."))

import crackvision.image.pipeline as pipeline  # noqa: E402
from crackvision.image import extract_mosaic  # noqa: E402
from crackvision.image.load import load_image  # noqa: E402
from crackvision.image.skeleton import _bridged  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from test_image_accuracy import VARIANTS, gilbert_scene  # noqa: E402

BINS = ((0.0, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 2.0), (2.0, np.inf))
_seen: list = []
_partition = pipeline.partition_cells


def _keep_input(mask, *, crack_width, roi=None, bridge=True, **kwargs):
    part = _partition(mask, crack_width=crack_width, roi=roi, bridge=bridge, **kwargs)
    _seen.append((mask, float(crack_width), roi, bridge, kwargs, part))
    return part


pipeline.partition_cells = _keep_input


def islands(source):
    """Components of ground that hold no cell: (labels, their ids, ground diameters / w, info)."""
    _seen.clear()
    mosaic, info = extract_mosaic(source)
    mask, w, roi, bridge, kwargs, part = _seen[-1]
    if bridge:  # the gaps joined as the cell stage joined them (with the ridge's paths when it had them)
        mask = _bridged(mask, w, ridge=kwargs.get("ridge"), support=kwargs.get("support"),
                        cell_size=kwargs.get("cell_size"), roi=roi)[0]
    ground = ~mask if roi is None else ~mask & roi
    n, lab, stats, _ = cv2.connectedComponentsWithStats(ground.astype(np.uint8), connectivity=4)
    depth = cv2.distanceTransform(ground.astype(np.uint8), cv2.DIST_L2, 5)
    radius = np.zeros(n)
    np.maximum.at(radius, lab.ravel(), depth.ravel())
    # a component owns a cell when it holds more than half of that cell's pixels
    cells = part.labels
    sel = lab > 0
    key = lab[sel].astype(np.int64) * (part.n_cells + 1) + cells[sel]
    k, c = np.unique(key, return_counts=True)
    comp, cell = k // (part.n_cells + 1), k % (part.n_cells + 1)
    owns = np.zeros(n, bool)
    owns[comp[c > 0.5 * np.bincount(cell, c, minlength=part.n_cells + 1)[cell]]] = True
    H, W = mask.shape
    x, y, bw, bh = stats[:, 0], stats[:, 1], stats[:, 2], stats[:, 3]
    frame = (x == 0) | (y == 0) | (x + bw == W) | (y + bh == H)
    ids = np.flatnonzero(~owns & ~frame)
    ids = ids[ids > 0]
    # the distance transform counts to the nearest crack pixel's centre: a disk 2 d - 1 px
    # across fits (a 1 px speck holds a disk 1 px across, not 2)
    return lab, ids, (2 * radius[ids] - 1) / w, info, mosaic


def lost_true_cells(lab, ids, info, truth, mosaic) -> int:
    """How many true interior cells hold one of the components and match no measured cell (IoU < 0.5)."""
    import shapely

    s = 1.0 / info["working_scale"]
    polys, measured = truth.to_polygons(), shapely.make_valid(mosaic.to_polygons())
    tree, mtree = shapely.STRtree(polys), shapely.STRtree(measured)
    hit = set()
    for j in ids:
        yy, xx = np.argwhere(lab == j).mean(axis=0)
        for t in tree.query(shapely.Point((xx + 0.5) * s, (yy + 0.5) * s), predicate="within"):
            if truth.interior[t]:
                hit.add(int(t))
    lost = 0
    for t in hit:
        near = mtree.query(polys[t], predicate="intersects")
        iou = [shapely.intersection(polys[t], measured[k]).area / shapely.union(polys[t], measured[k]).area
               for k in near]
        lost += max(iou, default=0.0) < 0.5
    return lost


def crops(source, lab, ids, diam, info, path, w):
    """The components holding a disk 1 w across or more, outlined on the photo, side by side."""
    g = load_image(source).grey
    if info["working_scale"] < 1.0:
        g = cv2.resize(g, (lab.shape[1], lab.shape[0]), interpolation=cv2.INTER_AREA)
    g = cv2.normalize(g, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    side = int(np.ceil(8 * w))
    tiles = []
    for j in ids[diam >= 1.0][:12]:
        yy, xx = np.argwhere(lab == j).mean(axis=0).astype(int)
        y0, x0 = max(0, yy - side), max(0, xx - side)
        tile = cv2.cvtColor(g[y0:yy + side, x0:xx + side], cv2.COLOR_GRAY2BGR)
        f = 160.0 / max(tile.shape[:2])
        big = cv2.resize(tile, None, fx=f, fy=f, interpolation=cv2.INTER_NEAREST)
        cs, _ = cv2.findContours((lab[y0:yy + side, x0:xx + side] == j).astype(np.uint8), cv2.RETR_EXTERNAL,
                                 cv2.CHAIN_APPROX_NONE)
        for cc in cs:
            cv2.polylines(big, [((cc + 0.5) * f).astype(np.int32)], True, (0, 0, 255), 1)
        pad = np.zeros((160, 160, 3), np.uint8)
        pad[:big.shape[0], :big.shape[1]] = big[:160, :160]
        tiles.append(pad)
    if not tiles:
        return False
    while len(tiles) % 6:
        tiles.append(np.zeros((160, 160, 3), np.uint8))
    cv2.imwrite(path, np.vstack([np.hstack(tiles[i:i + 6]) for i in range(0, len(tiles), 6)]),
                [cv2.IMWRITE_JPEG_QUALITY, 85])
    return True


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--crops", metavar="DIR", help="write the crops of the islands holding a disk >= 1 w here")
    args = ap.parse_args(argv)
    head = " | ".join(f"{lo:g}–{hi:g} w" if np.isfinite(hi) else f"≥ {lo:g} w" for lo, hi in BINS)
    print(f"| scene | w (px, working scale) | measured interior cells | ground that became no cell, by the "
          f"diameter of the largest disk it holds: {head} | true interior cells lost whose ground shows "
          f"| near_limit_fraction |")
    print("|---|---|---|" + "---|" * len(BINS) + "---|---|")
    sample = os.path.join(HERE, "..", "sample_images")
    photos = sorted(glob.glob(os.path.join(sample, "*.jpg")) + glob.glob(os.path.join(sample, "*.png")))
    scenes = [(os.path.basename(p), p, None) for p in photos]
    for variant in ("w3", "blur_noise"):
        for seed in (1, 2, 3):
            img, truth = render_mosaic(gilbert_scene(seed, 1200.0), rng=0, **VARIANTS[variant])
            scenes.append((f"Gilbert 1200 px, seed {seed}, {variant}", img, truth))
    for name, source, truth in scenes:
        lab, ids, diam, info, mosaic = islands(source)
        counts = [int(((diam >= lo) & (diam < hi)).sum()) for lo, hi in BINS]
        lost = lost_true_cells(lab, ids, info, truth, mosaic) if truth is not None else "-"
        cells = int(mosaic.interior.sum())
        w = info["crack_width_px"] * info["working_scale"]
        print(f"| {name} | {w:.1f} | {cells} | " + " | ".join(map(str, counts)) + f" | {lost} | {100 * info['near_limit_fraction']:.0f} % |", flush=True)
        if args.crops and truth is None:
            out = os.path.join(args.crops, "islands_" + os.path.splitext(name)[0] + ".jpg")
            if crops(source, lab, ids, diam, info, out, w):
                print(f"<!-- crops: {os.path.relpath(out)} -->")


if __name__ == "__main__":
    main()
