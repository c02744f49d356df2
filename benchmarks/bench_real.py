"""The image pipeline's crack network on a real photo, scored against a published reference skeleton.

The photo is ``sample_images/craquelure_fl187.jpg`` and the reference is
``tests/data/craquelure_fl187_skeleton.png`` (a copy of the one in the shared real photos, MANIFEST.md there,
"Reference network": a semi-automatic 1-px skeleton, 1772 x 1181 px in the photo's frame
with its EXIF orientation applied; it keeps dead-end hair cracks and short spurs).

Pixel graph. The reference is thinned (``skimage.morphology.thin``). Its pixels are joined
to their 4-neighbours, and diagonally only when neither pixel the two share a side with
is on: so a staircase counts as a path, not a row of branch points. All lengths are pixel counts.

Reference, as scored:

- pruned: end branches (from a dead end to the first branch pixel, degree >= 3) and
  isolated pieces shorter than 2 w are removed, where w = the crack width measured by the
  balanced preset on the photo (``info["crack_width_px"]``; ``--crack-width`` overrides it);
- closed-loop part: the 2-core of the pruned pixel graph (pixels of degree <= 1 removed again
  and again until none are left): the cracks that bound cells, and paths between them;
- junctions: branch pixels (degree >= 3) of the closed-loop part; adjacent ones
  (8-connected) are one junction, placed at their mean pixel centre;
- closed cells: 4-connected components of the background that do not touch the image border.

Network: every mosaic edge is drawn (``cv2.polylines``, 1 px, LINE_8, sub-pixel points)
from x, y to pixel coordinates x - 0.5, y - 0.5 (pixel (r, c) covers [c, c+1] x [r, r+1]),
then skeletonised: its traced crack path (``info["crack_network"]``, column ``drawn`` =
paths), else its chord.
Edges along the domain boundary (image frame or ROI outline) are not cracks and are not drawn.

Scores (all "within 3 px" tests use the exact Euclidean distance transform, d <= 3):

- precision: share of the network's skeleton pixels within 3 px of the pruned reference;
- closed-loop recall: share of the closed-loop part's pixels within 3 px of the network;
- all recall: share of the pruned reference's pixels within 3 px of the network;
- junctions: share of the reference junctions within tol = max(3 px, w) of a network node
  of degree >= 3 (w as above, the same for every preset).

Second section: full against half resolution. Balanced on the photo, and on its grey
resized to half (``cv2.INTER_AREA``) with ``scale=2`` (coordinates in full-size pixels);
``compute_metrics`` at each run's own r_min, 1000 bootstrap resamples. The two agree
on a metric when |diff| <= 2 sqrt(se1^2 + se2^2) (bootstrap standard errors; p has none).

Usage::

    python benchmarks/bench_real.py [--presets fast balanced accurate] [--photo PATH --reference PATH]
                                    [--crack-width PX] [--diag PREFIX] [--chords]

``--diag PREFIX`` writes PREFIX_PRESET.png: the grey photo, the reference's closed-loop part
in green, the network in red, missed reference junctions as blue circles.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import cv2
import networkx as nx
import numpy as np
from scipy import ndimage as ndi
from skimage.morphology import skeletonize, thin

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT, HERE]

from _machine import machine_line  # beside this script

from crackvision.image.load import load_image
from crackvision.image.pipeline import extract_mosaic
from crackvision.metrics import compute_metrics

PHOTO = os.path.join(ROOT, "sample_images", "craquelure_fl187.jpg")
REFERENCE = os.path.join(ROOT, "tests", "data", "craquelure_fl187_skeleton.png")
TOL = 3.0
METRIC_KEYS = ("n", "v", "D", "lambda", "p")


# ---------------------------------------------------------------- reference skeleton
def pixel_graph(skel: np.ndarray) -> nx.Graph:
    """The skeleton's pixels (r, c) joined to 4-neighbours, and to diagonal ones with no shared 4-neighbour on."""
    s = np.pad(np.asarray(skel, bool), 1)
    g = nx.Graph()
    g.add_nodes_from(map(tuple, np.argwhere(s[1:-1, 1:-1])))
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        q = np.roll(s, (-dr, -dc), axis=(0, 1))        # q[r, c] = s[r + dr, c + dc]
        ok = s & q
        if dr and dc:                                  # diagonal: the two side-sharing pixels are off
            ok &= ~np.roll(s, -dr, axis=0) & ~np.roll(s, -dc, axis=1)
        rc = np.argwhere(ok[1:-1, 1:-1])
        g.add_edges_from(zip(map(tuple, rc), map(tuple, rc + (dr, dc))))
    return g


def _mask(shape, pixels) -> np.ndarray:
    out = np.zeros(shape, bool)
    if len(pixels):
        rc = np.array(list(pixels))
        out[rc[:, 0], rc[:, 1]] = True
    return out


def prune_spurs(skel: np.ndarray, min_length: float) -> np.ndarray:
    """`skel` (thinned) without its end branches and isolated pieces of fewer than `min_length` pixels."""
    skel = thin(np.asarray(skel, bool))
    g = pixel_graph(skel)
    drop = set()
    for end in [p for p, d in g.degree if d == 1]:
        path, prev, cur = [end], None, end
        while len(path) < min_length:
            nxt = [q for q in g[cur] if q != prev]
            if len(nxt) != 1:                          # a dead end: an isolated piece
                break
            prev, cur = cur, nxt[0]
            if g.degree[cur] >= 3:                     # the branch pixel: a short end branch
                break
            path.append(cur)
        if len(path) < min_length:
            drop.update(path)
    g.remove_nodes_from(drop)
    return _mask(skel.shape, g.nodes)


def closed_loop_part(skel: np.ndarray) -> np.ndarray:
    """The 2-core of the skeleton's pixel graph: dead-end pixels removed until none is left."""
    return _mask(np.shape(skel), nx.k_core(pixel_graph(skel), 2).nodes)


def junctions(skel: np.ndarray) -> np.ndarray:
    """(J, 2) x, y of the skeleton's branch points: 8-connected clusters of pixels of degree >= 3, mean centre."""
    g = pixel_graph(skel)
    branch = _mask(np.shape(skel), [p for p, d in g.degree if d >= 3])
    lab, n = ndi.label(branch, np.ones((3, 3)))
    if n == 0:
        return np.zeros((0, 2))
    rc = np.array(ndi.center_of_mass(branch, lab, range(1, n + 1)))
    return rc[:, ::-1] + 0.5


def closed_cells(skel: np.ndarray) -> int:
    """The number of 4-connected background components of `skel` that do not touch the image border."""
    lab, n = ndi.label(~np.asarray(skel, bool))
    border = np.unique(np.r_[lab[0], lab[-1], lab[:, 0], lab[:, -1]])
    return int(n - np.count_nonzero(border))


# ---------------------------------------------------------------- network
def network_paths(mosaic, info, chords: bool = False) -> tuple[list[np.ndarray], str]:
    """One x, y polyline per edge: the traced crack paths (``info["crack_network"]``), else (or asked) the chords."""
    net = None if chords else info.get("crack_network")
    paths = None if net is None else net.paths
    if paths is not None and len(paths) == mosaic.n_edges:
        return [np.asarray(p, float).reshape(-1, 2) for p in paths], "paths"
    return [mosaic.nodes[e] for e in mosaic.edges], "chords"


def frame_edges(mosaic) -> np.ndarray:
    """(E,) bool: the edges lying along the domain's boundary (both ends and the midpoint within 0.5 px)."""
    from shapely import distance, points

    edge = mosaic.nodes[mosaic.edges]
    b = mosaic.domain.boundary
    near = [distance(b, points(xy)) <= 0.5 for xy in (edge[:, 0], edge[:, 1], edge.mean(axis=1))]
    return near[0] & near[1] & near[2]


def draw_network(shape, paths, skip=None) -> np.ndarray:
    """The polylines drawn 1 px wide (LINE_8, 1/16 px end points) and skeletonised: (H, W) bool."""
    h, w = shape
    img = np.zeros((h, w), np.uint8)
    for i, xy in enumerate(paths):
        if skip is not None and skip[i]:
            continue
        px = np.clip(np.asarray(xy, float) - 0.5, 0, [w - 1, h - 1])
        cv2.polylines(img, [np.round(px * 16).astype(np.int32)], False, 255, 1, cv2.LINE_8, shift=4)
    return skeletonize(img > 0)


def network_junctions(mosaic) -> np.ndarray:
    """(K, 2) x, y of the mosaic's nodes with three or more edges."""
    return mosaic.nodes[np.bincount(mosaic.edges.ravel(), minlength=mosaic.n_nodes) >= 3]


# ---------------------------------------------------------------- scores
def within(a: np.ndarray, b: np.ndarray, tol: float = TOL) -> float:
    """Share of `a`'s on pixels that lie within `tol` pixels (Euclidean) of an on pixel of `b`."""
    if not a.any():
        return float("nan")
    return float(np.mean(ndi.distance_transform_edt(~b)[a] <= tol))


def junction_hits(ref_xy: np.ndarray, net_xy: np.ndarray, tol: float) -> np.ndarray:
    """(J,) bool: whether each reference junction has a network node within `tol`."""
    from scipy.spatial import cKDTree

    if len(net_xy) == 0:
        return np.zeros(len(ref_xy), bool)
    return cKDTree(net_xy).query(ref_xy)[0] <= tol


def score(net: np.ndarray, pruned: np.ndarray, core: np.ndarray, ref_junctions: np.ndarray,
          net_junctions: np.ndarray, tol_junction: float) -> dict:
    """precision, closed-loop recall, all recall, junction recall (definitions at the top of this file)."""
    return {"precision": within(net, pruned), "closed_recall": within(core, net), "all_recall": within(pruned, net),
            "junctions": float(np.mean(junction_hits(ref_junctions, net_junctions, tol_junction)))}


def diagnostic(path, grey, core, net, missed_xy, radius):
    """The grey photo with the closed-loop reference in green, the network in red, missed junctions in blue."""
    img = cv2.cvtColor((np.clip(grey, 0, 1) * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    img = (0.6 * img + 0.4 * 255).astype(np.uint8)
    img[core] = (0, 170, 0)
    img[net] = (0, 0, 255)
    for x, y in missed_xy:
        cv2.circle(img, (round(x - 0.5), round(y - 0.5)), round(radius) + 4, (255, 0, 0), 2)
    cv2.imwrite(path, img)


# ---------------------------------------------------------------- main
def metrics_row(mosaic, info) -> dict:
    d = compute_metrics(mosaic, r_min=info["r_min"], n_boot=1000, rng=0).to_dict()
    return {k: (d.get(k), d.get("se", {}).get(k)) for k in METRIC_KEYS} | {"cells": d["cells"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--presets", nargs="+", default=["fast", "balanced", "accurate"])
    ap.add_argument("--photo", default=PHOTO)
    ap.add_argument("--reference", default=REFERENCE)
    ap.add_argument("--crack-width", type=float, default=None, help="w in px (default: balanced's measurement)")
    ap.add_argument("--diag", default=None, help="write PREFIX_PRESET.png diagnostic images")
    ap.add_argument("--chords", action="store_true", help="draw the chords, not the traced cracks")
    args = ap.parse_args(argv)
    print(f"machine: {machine_line(numpy=np.__version__, opencv=cv2.__version__)}")
    print(f"command: python benchmarks/bench_real.py {' '.join(sys.argv[1:] if argv is None else argv)}".rstrip())
    print()

    loaded = load_image(args.photo)
    grey = loaded.grey
    ref_raw = cv2.imread(args.reference, cv2.IMREAD_GRAYSCALE)
    if ref_raw is None or ref_raw.shape != grey.shape:
        sys.exit(f"reference {args.reference}: {None if ref_raw is None else ref_raw.shape[::-1]} px, "
                 f"photo {grey.shape[::-1]} px (W x H): not the same frame")
    h, w = grey.shape
    half = cv2.resize(grey, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    t = time.perf_counter()
    half_run = extract_mosaic(half, preset="balanced", scale=2.0)     # also warms up the imports
    half_s = time.perf_counter() - t

    runs = {}
    for p in dict.fromkeys(["balanced"] + list(args.presets)):
        t = time.perf_counter()
        mosaic, info = extract_mosaic(loaded, preset=p)
        runs[p] = (mosaic, info, time.perf_counter() - t)
    width = args.crack_width or runs["balanced"][1]["crack_width_px"]
    tol_j = max(TOL, width)

    pruned = prune_spurs(ref_raw > 0, 2 * width)
    core = closed_loop_part(pruned)
    ref_j = junctions(core)
    print(f"reference: {args.reference}")
    print(f"  {int((ref_raw > 0).sum())} px raw, {int(pruned.sum())} px after pruning spurs < 2 w = "
          f"{2 * width:.1f} px (w = {width:.2f} px: {'--crack-width' if args.crack_width else 'balanced preset'}), "
          f"{int(core.sum())} px closed-loop part")
    print(f"  {closed_cells(pruned)} closed cells, {len(ref_j)} junctions of the closed-loop part")
    print()
    print(f"| preset | drawn | precision | closed-loop recall | all recall | junctions (tol = max(3 px, w) "
          f"= {tol_j:.1f} px) | interior cells | seconds |")
    print("|---|---|---|---|---|---|---|---|")
    for p in args.presets:
        mosaic, info, secs = runs[p]
        paths, drawn = network_paths(mosaic, info, chords=args.chords)
        net = draw_network(grey.shape, paths, frame_edges(mosaic))
        s = score(net, pruned, core, ref_j, network_junctions(mosaic), tol_j)
        print(f"| {p} | {drawn} | {s['precision']:.3f} | {s['closed_recall']:.3f} | {s['all_recall']:.3f} | "
              f"{s['junctions']:.3f} | {int(mosaic.interior.sum())} | {secs:.2f} |")
        if args.diag:
            missed = ref_j[~junction_hits(ref_j, network_junctions(mosaic), tol_j)]
            diagnostic(f"{args.diag}_{p}.png", grey, core, net, missed, tol_j)

    print()
    print("## full vs half resolution (balanced; half: grey resized with INTER_AREA, scale=2)")
    print()
    full, halfm = metrics_row(*runs["balanced"][:2]), metrics_row(*half_run)
    print("| image | px (W x H) | seconds | cells | " + " | ".join(f"{k} (± se)" for k in METRIC_KEYS) + " |")
    print("|---|---|---|---|" + "---|" * len(METRIC_KEYS))
    rows = (("full", (w, h), runs["balanced"][2], full), ("half", half.shape[::-1], half_s, halfm))
    for name, size, secs, row in rows:
        cols = [f"{v:.4f}" + ("" if se is None else f" ± {se:.4f}") for v, se in (row[k] for k in METRIC_KEYS)]
        print(f"| {name} | {size[0]} x {size[1]} | {secs:.2f} | {row['cells']} | " + " | ".join(cols) + " |")
    agree = []
    for k in METRIC_KEYS:
        (a, sa), (b, sb) = full[k], halfm[k]
        if sa is None or sb is None:
            agree.append(f"Δ {abs(a - b):.4f}, no se")
        else:
            bound = 2 * np.hypot(sa, sb)
            agree.append(f"Δ {abs(a - b):.4f} {'<=' if abs(a - b) <= bound else '>'} {bound:.4f} "
                         f"{'yes' if abs(a - b) <= bound else 'NO'}")
    print("| agree: Δ ≤ 2 √(se1² + se2²) | | | | " + " | ".join(agree) + " |")


if __name__ == "__main__":
    main()
