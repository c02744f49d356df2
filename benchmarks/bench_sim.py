"""Speed of the simulator; prints the tables quoted in docs/performance.md ("Simulator").

Run: ``python benchmarks/bench_sim.py`` (about a minute on two cores; ``--quick``
skips the 10^5-cell point).

Tables:

1. The paper's setup (a = 0.05, b = 1.2, N = 25, L = 100, M = 120, κ = 1) to
   convergence with the per-cycle metrics, over several seeds (target < 1 s).
2. 10^4 cells for 200 cycles (target < 10 s), per-cycle metrics off.
3. Gilbert growth with 10^4 seeds (target < 5 s).
4. Per-cycle cost against cell count, 10^2 … 10^5, with the fitted exponent.
5. The vectorised cycle against a straightforward per-node Python loop of the
   same cycle, measured in the same run on the same mosaic (target ≥ 50×).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _machine import machine_line  # noqa: E402  (beside this script)
from crackvision.synth import poisson_voronoi  # noqa: E402
from sim.gilbert import gilbert_tessellation  # noqa: E402
from sim.run import run_simulation  # noqa: E402
from sim.springs import SpringModel, SpringParameters  # noqa: E402


def machine() -> str:
    return machine_line(numpy=np.__version__)


def timed(fn, repeat: int = 1):
    """(median seconds, last result) of `repeat` calls."""
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def vector_cycles(mosaic, cycles: int, params=None):
    """`cycles` cycles as a run does them (step, new mosaic, inversion and simplicity check); seconds per cycle."""
    m = mosaic.with_interior(mosaic.interior)
    model = SpringModel(m, params)
    t = time.perf_counter()
    for _ in range(cycles):
        new = m.with_nodes(model.step(m.nodes, m.cell_centroids))
        model.check(m, new)
        m = new
    return (time.perf_counter() - t) / cycles, m


def cycle_only(mosaic) -> float:
    """Seconds for one cycle doing exactly the loop's work: a new Mosaic, its centroids, the two moves.

    As in a run after its first cycle, the mosaic's topology (rings, edges) is already
    known: `with_nodes` carries it over, and only the geometry is computed anew.
    """
    m = mosaic.with_interior(mosaic.interior)
    model = SpringModel(m)
    m.cell_centroids  # noqa: B018 - a run has done this in the previous cycle
    t = time.perf_counter()
    new = m.with_nodes(m.nodes)
    model.step(new.nodes, new.cell_centroids)
    return time.perf_counter() - t


def python_loop_cycle(nodes, rings, on_x, on_y, a, b, N, kappa):
    """One cycle written as plain Python loops over cells, nodes and springs (the baseline).

    Centroids by the shoelace formula cell by cell; for every node and every
    incident cell a spring with d0 and n̂, N drying steps, then natural lengths
    from the moved node and one wetting step; box sides by dropping components.
    """
    cent = []
    for ring in rings:
        x0, y0 = nodes[ring[0]]
        A = cx = cy = 0.0
        for i in range(len(ring)):
            px, py = nodes[ring[i]]
            qx, qy = nodes[ring[(i + 1) % len(ring)]]
            px, py, qx, qy = px - x0, py - y0, qx - x0, qy - y0
            cr = px * qy - qx * py
            A += cr
            cx += (px + qx) * cr
            cy += (py + qy) * cr
        cent.append((x0 + cx / (3 * A), y0 + cy / (3 * A)))
    cells_of = [[] for _ in nodes]
    for f, ring in enumerate(rings):
        for u in ring:
            cells_of[u].append(f)
    out = []
    for u, (x, y) in enumerate(nodes):
        for dry in (True, False):
            dx = dy = 0.0
            for f in cells_of[u]:
                ex, ey = cent[f][0] - x, cent[f][1] - y
                d0 = math.hypot(ex, ey)
                if d0 == 0.0:
                    continue
                if dry:
                    d = d0
                    for n in range(1, N + 1):
                        d *= 1.0 - a / b**n
                else:
                    d = d0 * (1.0 + a / b)
                dx += kappa * (d0 - d) * ex / d0
                dy += kappa * (d0 - d) * ey / d0
            if on_x[u]:
                dx = 0.0
            if on_y[u]:
                dy = 0.0
            x, y = x + dx, y + dy
        out.append((x, y))
    return out


def table(rows, header):
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    line = "| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |"
    print(line)
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |")
    print()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 10^5-cell point")
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    print(f"command: python benchmarks/bench_sim.py{' --quick' if args.quick else ''}\n")

    # 1. the paper's setup, with metrics
    rows = []
    variants = (("all metrics every cycle", {}),
                ("d_H and d_M every 5 cycles, the others every cycle", {"hausdorff_every": 5}),
                ("all but d_H and d_M every cycle", {"hausdorff": False}),
                ("no metrics (cycles only)", {"metrics": False}))
    for name, opts in variants:
        times, cycles = [], []
        for seed in range(5):
            t, r = timed(lambda: run_simulation(rng=seed, **opts))
            times.append(t)
            cycles.append(r.n_cycles)
        rows.append([
            name,
            f"{statistics.median(cycles):.0f} ({min(cycles)}–{max(cycles)})",
            f"{statistics.median(times):.3f}", f"{max(times):.3f}",
            f"{1e3 * statistics.median(t / (c + 1) for t, c in zip(times, cycles)):.1f}",
        ])
    print("1. Paper setup (M = 120, L = 100, a = 0.05, b = 1.2, N = 25, kappa = 1), Gilbert growth + cycles to "
          "convergence (residual rule, tol 1e-3), seeds 0-4 (target < 1 s)")
    table(rows, ["per-cycle record", "cycles (range)", "median s", "max s", "ms per cycle"])

    # 2. 10^4 cells for 200 cycles
    rows = []
    t_g, gil = timed(lambda: gilbert_tessellation(10_000, size=100.0, rng=1))
    t_c, r = timed(lambda: run_simulation(gil, tol=0.0, max_cycles=200, metrics=False))
    rows.append(["Gilbert, M = 10^4 (seed 1)", gil.n_cells, r.n_cycles, f"{t_c:.2f}", f"{t_g + t_c:.2f}"])
    vor = poisson_voronoi(10_000, size=100.0, rng=0)
    t_c, r = timed(lambda: run_simulation(vor, tol=0.0, max_cycles=200, metrics=False))
    rows.append(["Poisson-Voronoi (seed 0)", vor.n_cells, r.n_cycles, f"{t_c:.2f}", "–"])
    print("2. 10^4 cells, 200 cycles, metrics off (target < 10 s)")
    table(rows, ["mosaic", "cells", "cycles", "cycles s", "with Gilbert growth s"])

    # 3. Gilbert growth
    t_g, _ = timed(lambda: gilbert_tessellation(10_000, size=100.0, rng=2), repeat=3)
    from sim.gilbert import gilbert_cracks

    t_raw, _ = timed(lambda: gilbert_cracks(10_000, size=100.0, rng=2), repeat=3)
    print("3. Gilbert tessellation, M = 10^4 seeds (target < 5 s), median of 3")
    table([["event-driven growth (gilbert_cracks)", f"{t_raw:.2f}"],
           ["growth + Mosaic.from_segments (gilbert_tessellation)", f"{t_g:.2f}"]], ["step", "s"])

    # 4. per-cycle cost against cell count
    sizes = [100, 1_000, 10_000, 100_000] if not args.quick else [100, 1_000, 10_000]
    sizes = sorted(set(sizes + [300, 3_000, 30_000]) - ({30_000} if args.quick else set()))
    rows, xs, ys = [], [], []
    for n in sizes:
        m = poisson_voronoi(n, size=100.0, rng=1)
        cycles = max(3, min(200, int(2e5 / n)))
        per, _ = vector_cycles(m, cycles)
        rows.append([n, m.n_nodes, cycles, f"{1e3 * per:.3f}", f"{1e6 * per / n:.2f}"])
        xs.append(n)
        ys.append(per)
    slope = np.polyfit(np.log(xs), np.log(ys), 1)[0]
    big = [(x, y) for x, y in zip(xs, ys) if x >= 1000]
    slope_big = np.polyfit(np.log([x for x, _ in big]), np.log([y for _, y in big]), 1)[0]
    print("4. Per-cycle cost against cell count (Poisson-Voronoi mosaics; step + new Mosaic + centroids + "
          "inversion/simplicity check, no metrics)")
    table(rows, ["cells", "nodes", "cycles timed", "ms per cycle", "us per cell"])
    print(f"fitted exponent (cost ~ cells^k): k = {slope:.2f} over all sizes, k = {slope_big:.2f} for >= 10^3 cells\n")

    # 5. against a per-node Python loop
    rows = []
    p = SpringParameters()
    for n in (120, 1_000, 10_000):
        m = gilbert_tessellation(n, size=100.0, rng=1)
        nodes = [tuple(map(float, xy)) for xy in m.nodes]
        rings = [list(map(int, m.cell(f))) for f in range(m.n_cells)]
        on_x = [bool(np.isclose(x, 0) or np.isclose(x, 100)) for x, _ in nodes]
        on_y = [bool(np.isclose(y, 0) or np.isclose(y, 100)) for _, y in nodes]
        t_loop, loop_xy = timed(lambda: python_loop_cycle(nodes, rings, on_x, on_y, p.a, p.b, p.N, p.kappa),
                                repeat=3 if n < 5000 else 1)
        reps = max(5, int(2e4 / n))
        t_only = statistics.median(cycle_only(m) for _ in range(reps))
        t_full = statistics.median(vector_cycles(m, 5)[0] for _ in range(max(3, reps // 5)))
        after = vector_cycles(m, 1)[1]
        diff = float(np.abs(np.asarray(loop_xy) - after.nodes).max())
        rows.append([f"Gilbert M = {n}", m.n_cells, f"{1e3 * t_loop:.1f}", f"{1e3 * t_only:.3f}",
                     f"{t_loop / t_only:.0f}x", f"{1e3 * t_full:.3f}", f"{t_loop / t_full:.0f}x", f"{diff:.1e}"])
    print("5. One cycle: vectorised (sparse incidence) against a per-node Python loop, same mosaic, same run "
          "(target >= 50x). 'cycle' = the same work as the loop (centroids from a new Mosaic, drying and "
          "wetting moves); 'cycle + checks' is the cost per cycle in a run of 5 cycles, which also checks "
          "every cell for inversion and self-intersection.")
    table(rows, ["mosaic", "cells", "Python loop ms", "cycle ms", "speed-up", "cycle + checks ms", "speed-up",
                 "max |difference|"])


if __name__ == "__main__":
    main()
