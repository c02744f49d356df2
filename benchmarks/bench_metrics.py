"""Cost of the metrics on Poisson–Voronoi mosaics of 10³ to 10⁵ cells.

Prints markdown tables (quoted in docs/performance.md):

1. all metrics (``compute_metrics`` with its defaults) per mosaic size, the time
   per cell, and the ratio to a baseline measured in the same run: qhull's
   Delaunay triangulation of the same number of points (``scipy.spatial.Delaunay``);
2. the cost of each part at 10⁵ cells;
3. the speed/accuracy options: d_H at several δ, and the confidence intervals
   by bootstrap and by the normal limit.

Run: ``python benchmarks/bench_metrics.py`` (about two minutes on two cores).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import Delaunay

from _machine import machine_line  # beside this script
from crackvision import metrics as M
from crackvision.synth import poisson_voronoi


def best_of(f, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


def fresh(n, seed=1):
    return poisson_voronoi(n, size=float(np.sqrt(n)), rng=seed)


def machine() -> str:
    return machine_line(numpy=np.__version__)


def main():
    print(f"machine: {machine()}\n")
    print("### All metrics (defaults: tau = 10°, delta = 0.005 sqrt(mean area), n_boot = 1000)\n")
    print("| cells | interior | all metrics (s) | µs per cell | Delaunay baseline (s) | ratio |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n in (1_000, 3_000, 10_000, 30_000, 100_000):
        repeat = 5 if n <= 10_000 else 2
        m = fresh(n)
        pts = np.array(m.cell_centroids)
        # each timing starts from a mosaic with no cached values, as a user's first call does
        t_all, _ = best_of(lambda: M.compute_metrics(_uncached(m)), repeat)
        t_base, _ = best_of(lambda: Delaunay(pts), repeat)
        print(f"| {n:,} | {int(m.interior.sum()):,} | {t_all:.3f} | {1e6 * t_all / n:.1f} | {t_base:.3f} | "
              f"{t_all / t_base:.1f} |")

    n = 100_000
    m = fresh(n)
    print(f"\n### Parts at {n:,} cells (each on a mosaic with no cached values)\n")
    print("| part | s |")
    print("|---|---:|")
    parts = [
        ("cell geometry (areas, centroids, angles, adjacency, interior nodes)", lambda mm: (
            mm.cell_centroids, mm.corner_angles, mm.edge_cells, mm.interior_nodes, mm.node_corner_order)),
        ("n, v, D, λ and T/Y/X", lambda mm: (M.node_corner_degree(mm), M.cell_regularity(mm), M.junction_types(mm))),
        ("p (centroid triangles)", M.delaunay_emptiness),
        ("d_H (core Voronoi + adaptive Hausdorff)", M.hausdorff_to_voronoi),
        ("ε (constant ρ)", M.geometric_energy),
    ]
    for name, f in parts:
        mm = _uncached(m)
        mm.cell_centroids, mm.corner_angles, mm.edge_cells, mm.interior_nodes, mm.node_corner_order  # noqa: B018
        if name.startswith("cell geometry"):
            mm = _uncached(m)
        t, _ = best_of(lambda: f(mm), 1)
        print(f"| {name} | {t:.3f} |")
    inner = m.interior
    vals = np.column_stack([M.cell_regularity(m)[inner], M.cell_roundness(m)[inner]])
    t_b, (lo_b, hi_b, se_b, _) = best_of(lambda: M.bootstrap_ci(vals, method="bootstrap", rng=0), 1)
    print(f"| bootstrap of D and λ, 1000 resamples of {int(inner.sum()):,} cells | {t_b:.3f} |")

    print("\n### Options: d_H accuracy δ (10,000 cells)\n")
    print("| δ / sqrt(mean area) | d_H_rel | error bound / sqrt(mean area) | s |")
    print("|---:|---:|---:|---:|")
    m = fresh(10_000)
    for rel in (0.05, 0.005, 0.0005, 0.00005):
        s = float(np.sqrt(m.cell_areas[m.interior].mean()))
        t, h = best_of(lambda: M.hausdorff_to_voronoi(_uncached(m), delta=rel * s), 3)
        print(f"| {rel:g} | {h.d_H_rel:.6f} | {h.error_bound / s:.2g} | {t:.3f} |")

    print("\n### Options: confidence intervals of λ, bootstrap (1000 resamples) vs normal limit\n")
    print("| interior cells | bootstrap (s) | interval | normal (s) | interval | width difference |")
    print("|---:|---:|---|---:|---|---:|")
    for n in (1_000, 10_000, 100_000):
        m = fresh(n, seed=3)
        lam = M.cell_roundness(m)[m.interior]
        tb, rb = best_of(lambda: M.bootstrap_ci(lam, method="bootstrap", rng=0), 1)
        tn, rn = best_of(lambda: M.bootstrap_ci(lam, method="normal"), 3)
        wb, wn = rb[1][0] - rb[0][0], rn[1][0] - rn[0][0]
        print(f"| {len(lam):,} | {tb:.3f} | [{rb[0][0]:.5f}, {rb[1][0]:.5f}] | {tn:.4f} | "
              f"[{rn[0][0]:.5f}, {rn[1][0]:.5f}] | {100 * (wn - wb) / wb:+.1f} % |")


def _uncached(m):
    """The same mosaic with no cached derived values."""
    from crackvision import Mosaic

    return Mosaic(m.nodes, m.cell_nodes, m.cell_offsets, domain=m.domain, units=m.units)


if __name__ == "__main__":
    main()
