"""The Orkney joints' two rhombs marked by eye, on the full photo, six crops around them and at half size.

``sample_images/rock_joints_orkney.tiff`` shows two sets of straight dark joints
crossing in rhombs, broken where lichen covers them (the joint stage of
``crackvision.image.joints``). Two rhombs in the right half were marked by eye
(photo pixels, corners in order), the same as ``tests/test_joints.py``:

- upper: (318, 22), (425, 185), (390, 297), (276, 140);
- lower: (276, 140), (390, 297), (348, 422), (263, 305).

For the full photo, six crops 200–262 px wide around the rhombs (boxes x0, y0, x1,
y1) and the photo downsampled by 2 (``cv2.INTER_AREA``), each is measured with the
balanced preset, and each rhomb is reported as the interior cells whose centroid lies
inside it, by their area over the marked quadrilateral's (a rhomb is read when one of
them is within 20 % of it).

Usage::

    python benchmarks/bench_orkney.py

Prints a Markdown table (docs/image.md quotes it).
"""

from __future__ import annotations

import os
import platform
import sys
import tempfile

import cv2
import numpy as np
import shapely
import tifffile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

from crackvision.errors import CrackvisionError  # noqa: E402
from crackvision.image import extract_mosaic  # noqa: E402

PHOTO = os.path.join(HERE, "..", "sample_images", "rock_joints_orkney.tiff")
RHOMBS = {"upper": [(318, 22), (425, 185), (390, 297), (276, 140)],
          "lower": [(276, 140), (390, 297), (348, 422), (263, 305)]}
CROPS = {"full": None, "c1": (256, 0, 476, 440), "c2": (240, 0, 470, 460), "c3": (250, 5, 450, 445),
         "c4": (230, 0, 492, 512), "c5": (245, 10, 485, 470), "c6": (215, 0, 455, 460), "half": "half"}


def framing(rgb: np.ndarray, box):
    """(image, scale, offset) of one framing: the photo, a crop box, or ``"half"``."""
    if box is None:
        return rgb, 1.0, (0, 0)
    if box == "half":
        h, w = rgb.shape[:2]
        return cv2.resize(rgb, (w // 2, h // 2), interpolation=cv2.INTER_AREA), 0.5, (0, 0)
    x0, y0, x1, y1 = box
    return rgb[y0:y1, x0:x1], 1.0, (x0, y0)


def rhomb_cells(mosaic, corners, scale: float, offset) -> list[float]:
    """Area over the rhomb's of each interior cell whose centroid lies inside the rhomb (in that framing)."""
    poly = shapely.Polygon([((x - offset[0]) * scale, (y - offset[1]) * scale) for x, y in corners])
    c = mosaic.cell_centroids[mosaic.interior]
    inside = shapely.contains_xy(poly, c[:, 0], c[:, 1])
    return sorted((mosaic.cell_areas[mosaic.interior][inside] / poly.area).tolist(), reverse=True)


def main() -> int:
    print(f"machine: {os.cpu_count()} CPUs, Python {platform.python_version()}; balanced preset")
    print("command: python benchmarks/bench_orkney.py\n")
    rgb = tifffile.imread(PHOTO)[..., :3]
    print("| framing (x0, y0, x1, y1) | interior cells | upper rhomb | lower rhomb | both read | joints stage |")
    print("|---|---|---|---|---|---|")
    read = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name, box in CROPS.items():
            img, s, off = framing(rgb, box)
            path = os.path.join(tmp, f"{name}.png")
            cv2.imwrite(path, cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR))
            label = name if box is None or box == "half" else f"{name} {box}"
            try:
                m, info = extract_mosaic(path, preset="balanced")
            except CrackvisionError as exc:
                print(f"| {label} | – | – | – | no | {str(exc).split(': ', 1)[-1]} |")
                continue
            areas = {k: rhomb_cells(m, v, s, off) for k, v in RHOMBS.items()}
            ok = all(a and abs(a[0] - 1.0) <= 0.2 for a in areas.values())
            read += ok
            cells = {k: " + ".join(f"{x:.2f}" for x in a) or "–" for k, a in areas.items()}
            stage = info["stages"].get("joints", "–").split(" (")[0]
            print(f"| {label} | {int(m.interior.sum())} | {cells['upper']} | {cells['lower']} | "
                  f"{'yes' if ok else 'no'} | {stage} |")
    print(f"\nboth rhombs read in {read} of {len(CROPS)} framings")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
