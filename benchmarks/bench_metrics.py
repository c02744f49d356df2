"""Cost of the metrics on Poisson–Voronoi mosaics of 10³ to 10⁵ cells, and the accuracy options of d_H and d_M.

Prints markdown tables (quoted in docs/performance.md):

1. all metrics (``compute_metrics`` with its defaults) per mosaic size, the time
   per cell, and the ratio to a baseline measured in the same run: qhull's
   Delaunay triangulation of the same number of points (``scipy.spatial.Delaunay``);
2. the cost of each part at 10⁵ cells, d_H and d_M split into their stages;
3. d_H at several δ;
4. d_M's quadrature: several ``mean_spacing`` against a fine one, on a
   Poisson–Voronoi mosaic, a brick wall and a Gilbert mosaic;
5. d_M's sampling: several ``mean_segments`` at 10⁵ cells, against every segment;
6. the confidence intervals by bootstrap and by the normal limit.

Run: ``python benchmarks/bench_metrics.py`` (about three minutes on two cores).
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from contextlib import contextmanager

import numpy as np
from scipy.spatial import Delaunay

from _machine import machine_line  # beside this script
from crackvision import hausdorff as H
from crackvision import metrics as M
from crackvision.synth import brick_wall, poisson_voronoi
from sim.gilbert import gilbert_tessellation

# the stages of hausdorff_to_voronoi, timed by wrapping the functions it calls: (label, function, thread)
STAGES = [
    ("second thread: Voronoi diagram B (qhull's Delaunay triangulation, edges, clipped to the domain)",
     "_voronoi_segments", "second"),
    ("meanwhile: window, crack edges A, the cells as regions", "_cracks", "main"),
    ("second thread: from A ∩ W to B, all of it", "_cracks_to_voronoi", "second"),
    ("· the Voronoi regions' sides", "_voronoi_table", "second"),
    ("· the distances at the segments' ends", "_at_ends", "second"),
    ("· d_H: the adaptive sup", "_directed_sup", "second"),
    ("· d_M: Simpson's rule", "_set_integral", "second"),
    ("meanwhile: B ∩ W (the cell of each Voronoi vertex, B cut along the window's boundary)",
     "_voronoi_in_window", "main"),
    ("then from B ∩ W to A: the distances at the segments' ends", "_at_ends", "main"),
    ("· d_H: the adaptive sup", "_directed_sup", "main"),
    ("· d_M: Simpson's rule", "_set_integral", "main"),
]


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


def cell_size(m) -> float:
    return float(np.sqrt(m.cell_areas[m.interior].mean()))


@contextmanager
def stage_times():
    """Times of the calls to the functions of STAGES while in the block: {(name, thread): [seconds per call]}."""
    times = defaultdict(list)
    saved = {name: getattr(H, name) for _, name, _ in STAGES}

    def timed(name, f):
        def call(*args, **kwargs):
            thread = "main" if threading.current_thread() is threading.main_thread() else "second"
            t = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                times[name, thread].append(time.perf_counter() - t)
        return call

    for name, f in saved.items():
        setattr(H, name, timed(name, f))
    try:
        yield times
    finally:
        for name, f in saved.items():
            setattr(H, name, f)


def d_m_time(stages) -> str:
    """Time of d_M's quadrature of each set, A's + B's (they run side by side, on two threads)."""
    return " + ".join(f"{stages[('_set_integral', thread)][0]:.3f}" for thread in ("second", "main"))


def timed_hausdorff(m, repeat, **kwargs):
    """hausdorff_to_voronoi on the mosaic with no cached values but the cell geometry: (seconds, result, stage
    times, CPU seconds of all threads) of the fastest run."""
    best = None
    for _ in range(repeat):
        mm = _uncached(m)
        mm.cell_centroids, mm.corner_angles, mm.edge_cells, mm.interior_nodes, mm.node_corner_order  # noqa: B018
        with stage_times() as stages:
            cpu, t = time.process_time(), time.perf_counter()
            h = M.hausdorff_to_voronoi(mm, **kwargs)
            t, cpu = time.perf_counter() - t, time.process_time() - cpu
        if best is None or t < best[0]:
            best = (t, h, dict(stages), cpu)
    return best


def main():
    print(f"machine: {machine()}\n")
    all_metrics()
    parts()
    delta_option()
    quadrature_option()
    sampling_option()
    ci_option()


def all_metrics():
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


def parts():
    n = 100_000
    m = fresh(n)
    print(f"\n### Parts at {n:,} cells (each on a mosaic with no cached values but the cell geometry)\n")
    print("| part | s |")
    print("|---|---:|")
    rows = [
        ("cell geometry (areas, centroids, angles, adjacency, interior nodes)", lambda mm: (
            mm.cell_centroids, mm.corner_angles, mm.edge_cells, mm.interior_nodes, mm.node_corner_order)),
        ("n, v, D, λ and T/Y/X", lambda mm: (M.node_corner_degree(mm), M.cell_regularity(mm), M.junction_types(mm))),
        ("p (centroid triangles)", M.delaunay_emptiness),
    ]
    for name, f in rows:
        mm = _uncached(m)
        if not name.startswith("cell geometry"):
            mm.cell_centroids, mm.corner_angles, mm.edge_cells, mm.interior_nodes, mm.node_corner_order  # noqa: B018
        t, _ = best_of(lambda: f(mm), 1)
        print(f"| {name} | {t:.3f} |")
    t, h, stages, cpu = timed_hausdorff(m, 3)
    print(f"| d_H and d_M (`hausdorff_to_voronoi`, best of 3; CPU time of all threads {cpu:.3f} s) | {t:.3f} |")
    for label, name, thread in STAGES:
        print(f"| &nbsp;&nbsp;{label} | {sum(stages.get((name, thread), [])):.3f} |")
    mm = _uncached(m)
    mm.cell_centroids, mm.corner_angles, mm.edge_cells, mm.interior_nodes, mm.node_corner_order  # noqa: B018
    t, _ = best_of(lambda: M.geometric_energy(mm), 1)
    print(f"| ε (constant ρ) | {t:.3f} |")
    inner = m.interior
    vals = np.column_stack([M.cell_regularity(m)[inner], M.cell_roundness(m)[inner]])
    t_b, _ = best_of(lambda: M.bootstrap_ci(vals, method="bootstrap", rng=0), 1)
    print(f"| bootstrap of D and λ, 1000 resamples of {int(inner.sum()):,} cells | {t_b:.3f} |")
    print(f"\nd_H and d_M over a window of {h.window_cells:,} cells: {len(h.crack_segments):,} crack edges, "
          f"{len(h.voronoi_segments):,} Voronoi edges; d_M from 20,000 of each.")


def delta_option():
    print("\n### Options: d_H accuracy δ (10,000 cells)\n")
    print("| δ / sqrt(mean area) | d_H_rel | error bound / sqrt(mean area) | s |")
    print("|---:|---:|---:|---:|")
    m = fresh(10_000)
    s = cell_size(m)
    for rel in (0.05, 0.005, 0.0005, 0.00005):
        t, h = best_of(lambda: M.hausdorff_to_voronoi(_uncached(m), delta=rel * s), 3)
        print(f"| {rel:g} | {h.d_H_rel:.6f} | {h.error_bound / s:.2g} | {t:.3f} |")


def quadrature_option():
    fine = 0.005
    print(f"\n### Options: d_M quadrature spacing (against mean_spacing = {fine} sqrt(mean area))\n")
    print("| mosaic | mean_spacing / sqrt(mean area) | d_M_rel | error / sqrt(mean area) | relative error | "
          "d_M quadrature, A + B (s) | d_H and d_M (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    mosaics = [
        ("Poisson–Voronoi, 2,000 cells", fresh(2_000)),
        ("brick wall 3 × 1, 10 × 10", brick_wall(10, 10, width=3, height=1)),
        ("Gilbert, 2,000 seeds", gilbert_tessellation(2_000, size=100.0, rng=1)),
    ]
    for name, m in mosaics:
        s = cell_size(m)
        t, ref, stages, _ = timed_hausdorff(m, 1, mean_spacing=fine * s)
        print(f"| {name} | {fine:g} (reference) | {ref.d_M_rel:.6f} | | | {d_m_time(stages)} | {t:.3f} |")
        for rel in (1, 0.5, 0.25, 0.1, 0.05):
            t, h, stages, _ = timed_hausdorff(m, 3, mean_spacing=rel * s)
            err = abs(h.d_M - ref.d_M)
            print(f"| | {rel:g} | {h.d_M_rel:.6f} | {err / s:.1e} | {100 * err / ref.d_M:.2f} % | "
                  f"{d_m_time(stages)} | {t:.3f} |")


def sampling_option():
    n = 100_000
    m = fresh(n)
    s = cell_size(m)
    print(f"\n### Options: d_M sampling, segments integrated per set ({n:,} cells)\n")
    print("| mean_segments | d_M_rel | reported standard error / sqrt(mean area) | d_M − d_M(all) / sqrt(mean area) | "
          "difference / standard error | d_M quadrature, A + B (s) | d_H and d_M (s) |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    every = timed_hausdorff(m, 1, mean_segments=10**9)
    for k in (2_000, 5_000, 20_000, None):
        t, h, stages, _ = every if k is None else timed_hausdorff(m, 2, mean_segments=k)
        diff, se = (h.d_M - every[1].d_M) / s, h.d_M_se / s
        ratio = f"{abs(diff) / se:.1f}" if se > 0 else ""
        columns = ("0", "(reference)", "") if k is None else (f"{se:.1e}", f"{diff:+.1e}", ratio)
        print(f"| {'all' if k is None else f'{k:,}'} | {h.d_M_rel:.6f} | {' | '.join(columns)} | "
              f"{d_m_time(stages)} | {t:.3f} |")
    print(f"\n('all': every segment, {len(every[1].crack_segments):,} crack edges and "
          f"{len(every[1].voronoi_segments):,} Voronoi edges.)")


def ci_option():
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
