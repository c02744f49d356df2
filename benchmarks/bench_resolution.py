"""The sample photos at full and at half resolution, and through each preset: how much the metrics move.

The issue asks that the same scene at half resolution give the same n, v, D, λ
within the stated accuracy. The tests check it on rendered scenes (a CVT mosaic at
1x, 0.5x and rotated by 30°). This script runs every photo of sample_images/ (real
and synthetic) through the balanced preset as it is and downsampled by 2
(cv2.INTER_AREA), and prints the differences, the interior cell counts and the crack
widths measured (at half resolution, times 2), and whether each difference lies within
the two measurements' confidence intervals (|Δ| ≤ 2 √(se₁² + se₂²), the standard
errors from 300 bootstrap resamples), and whether they agree with D's and λ's node
localisation ranges (D to D_upper, the largest D the nodes' stated localisation error
allows; λ to lambda_upper, where the error-free λ is expected): one error-free value
can lie in both sizes' ranges, widened by the same 2 √(se₁² + se₂²). A photo that
cannot be measured at both sizes says why.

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
import tempfile

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, os.path.join(HERE, ".."))

from _machine import cpu_model  # noqa: E402  (beside this script)
from test_image_accuracy import BOUNDS, metrics  # noqa: E402
from crackvision.compare import LOCALISED, compare  # noqa: E402
from crackvision.errors import CrackvisionError  # noqa: E402
from crackvision.image import extract_mosaic  # noqa: E402
from crackvision.image.load import load_image  # noqa: E402
from crackvision.metrics import compute_metrics  # noqa: E402

KEYS = tuple(BOUNDS)


def measured(img_or_path, **kw):
    """(metrics at the photo's r_min, standard errors, info), or (None, None, message) when it cannot be measured."""
    try:
        m, info = extract_mosaic(img_or_path, **kw)
    except CrackvisionError as exc:
        return None, None, str(exc).split(": ", 1)[-1]
    r = compute_metrics(m, r_min=info["r_min"], n_boot=300, rng=0, node_sigma=info["node_sigma"])
    d = r.to_dict()
    se = {k: (None if k not in d.get("ci", {}) or d["ci"][k][0] is None
              else (d["ci"][k][1] - d["ci"][k][0]) / (2 * 1.96)) for k in KEYS}
    info = {**info, **{up: d[up] for up in LOCALISED.values()}}
    return metrics(m, info["r_min"]), se, info


def with_ranges(d, a, sa, ia, b, sb, ib) -> str:
    """Whether the two sizes agree with D's and λ's node localisation ranges: n and v within 2 √(se₁² + se₂²);
    D and λ where one error-free value can lie in both ranges (D to D_upper, λ to lambda_upper) so widened."""
    if any(x[k] is None for x in (sa, sb) for k in KEYS) or any(
            i[u] is None for i in (ia, ib) for u in LOCALISED.values()):
        return "– (a node error not told)"
    ok = True
    for k in KEYS:
        s = 2 * np.hypot(sa[k], sb[k])
        up = LOCALISED.get(k)
        lo, hi = (d[k] - s, d[k] + s) if up is None else (b[k] - ia[up] - s, ib[up] - a[k] + s)
        ok &= lo <= 0 <= hi
    return (f"{'yes' if ok else 'no'} (D {a['D']:.3f}–{ia['D_upper']:.3f} / {b['D']:.3f}–{ib['D_upper']:.3f}; "
            f"σ {ia['node_sigma_px']:.2f} / {2 * ib['node_sigma_px']:.2f} px)")


def compared(path: str, half: np.ndarray) -> dict | None:
    """``crackvision compare`` of the photo and its half-size copy: (n, v, D, λ) differences half − full, and
    whether each difference interval (95 %) holds 0; None when it cannot compare them."""
    with tempfile.TemporaryDirectory() as tmp:
        hp = os.path.join(tmp, "half.png")
        cv2.imwrite(hp, np.clip(np.rint(half * 65535.0), 0, 65535).astype(np.uint16))
        try:
            pair = compare(hp, path, measure_kwargs={"n_boot": 300}).to_dict()["comparisons"][0]
        except CrackvisionError:
            return None
    d = pair["differences"]
    if any(k not in d or "ci" not in d[k] for k in KEYS):
        return None
    return {"diff": {k: d[k]["difference"] for k in KEYS},
            "in_ci": all(d[k]["ci"][0] <= 0.0 <= d[k]["ci"][1] for k in KEYS),
            "r_min_rel": pair["resolution"]["r_min_rel"]}


def main() -> None:
    print(f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}. "
          "Balanced preset; half = cv2.resize(..., fx=0.5, fy=0.5, INTER_AREA).\n")
    print("| photo | pixels | Δn | Δv | ΔD | Δλ | interior cells 1x / 0.5x | crack width 1x / 0.5x (px of 1x) "
          "| within the issue's bounds | within the CIs (\\|Δ\\| ≤ 2 √(se₁² + se₂²)) "
          "| within the CIs and D's and λ's node localisation ranges (D to D_upper, node error σ per axis in px of 1x; "
          "1x / 0.5x) "
          "| at the common resolution: r_min / √(mean cell area) | Δn | Δv | ΔD | Δλ | within the CIs |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    files = sorted(sum((glob.glob(os.path.join(HERE, "..", "sample_images", f"*.{e}")) for e in ("jpg", "png", "tiff")),
                       []))
    for f in files:
        img = load_image(f)
        res = []
        for s in (1.0, 0.5):
            im = img.grey if s == 1.0 else cv2.resize(img.grey, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
            res.append(measured(im))
        (a, sa, ia), (b, sb, ib) = res
        name = os.path.basename(f)
        if a is None or b is None or any(v is None for v in (*a.values(), *b.values())):
            why = ia if a is None else ib if b is None else "too few cells for every metric"
            print(f"| {name} | {img.grey.shape[1]}×{img.grey.shape[0]} | not measured at both sizes: {why} "
                  "| | | | | | | | | | | | | | |", flush=True)
            continue
        d = {k: b[k] - a[k] for k in KEYS}
        ok = all(abs(d[k]) <= BOUNDS[k] for k in KEYS)
        in_ci = all(sa[k] is not None and sb[k] is not None and abs(d[k]) <= 2 * np.hypot(sa[k], sb[k]) for k in KEYS)
        half = cv2.resize(img.grey, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
        c = compared(f, half)
        common = ("| – | | | | | not compared |" if c is None else
                  f"| {c['r_min_rel']:.3f} | " + " | ".join(f"{c['diff'][k]:+.3f}" for k in KEYS)
                  + f" | {'yes' if c['in_ci'] else 'no'} |")
        print(f"| {name} | {img.grey.shape[1]}×{img.grey.shape[0]} | "
              + " | ".join(f"{d[k]:+.3f}" for k in KEYS)
              + f" | {a['cells']} / {b['cells']} | {ia['crack_width_px']:.1f} / {2 * ib['crack_width_px']:.1f} "
                f"| {'yes' if ok else 'no'} | {'yes' if in_ci else 'no'} | {with_ranges(d, a, sa, ia, b, sb, ib)} "
              + common, flush=True)
    print("\n| photo | preset | working scale | top-hat | n | v | D | λ | interior cells |")
    print("|---|---|---|---|---|---|---|---|---|")
    for f in files:
        for preset in ("fast", "balanced", "accurate"):
            a, _, info = measured(f, preset=preset)
            if a is None or any(v is None for v in a.values()):
                print(f"| {os.path.basename(f)} | {preset} | not measured: "
                      f"{info if a is None else 'too few cells'} | | | | | | |", flush=True)
                continue
            hat = info["stages"].get("tophat", "skipped: packing (no crack mask)")
            eta = hat.split("effectiveness ")[1][:5] if "effectiveness " in hat else "–"
            print(f"| {os.path.basename(f)} | {preset} | {info['working_scale']:.2f} | "
                  f"{'run' if hat.startswith('run') else 'skipped'} (η {eta}) | "
                  + " | ".join(f"{a[k]:.3f}" for k in KEYS) + f" | {a['cells']} |", flush=True)


if __name__ == "__main__":
    main()
