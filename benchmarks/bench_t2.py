"""Runs that never die: T2 events and the residual rule over many Gilbert seeds.

Run: ``python benchmarks/bench_t2.py`` (about a minute on two cores;
``--seeds K`` for the paper's setup, default 100; ``--large`` also runs the
first cycles of M = 10^4 seeds 0-2).

Prints, for the paper's setup (M = 120, L = 100, defaults), how many runs
converge under the residual rule, the T2 events in all and per seed, the cycles
to convergence (median and range), and that every final mosaic passes
``Mosaic.validate`` and tiles the box; with ``--large``, what M = 10^4 seeds do
in their first 30 cycles.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _machine import machine_line  # noqa: E402  (beside this script)
from sim.run import run_simulation  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--large", action="store_true")
    args = ap.parse_args()
    print(f"machine: {machine_line(numpy=np.__version__)}")
    print(f"command: python benchmarks/bench_t2.py --seeds {args.seeds}{' --large' if args.large else ''}\n")
    rows, t0 = [], time.perf_counter()
    for seed in range(args.seeds):
        r = run_simulation(rng=seed, metrics=False, raise_on_inversion=False)
        r.final.validate()
        assert abs(r.final.cell_areas.sum() - 1e4) < 1e-8
        rows.append((seed, r.stop_reason, r.n_cycles, len(r.events), sum(e.removed for e in r.events)))
    wall = time.perf_counter() - t0
    conv = [x for x in rows if x[1] == "converged"]
    cycles = np.array([x[2] for x in conv])
    events = np.array([x[3] for x in rows])
    print(f"| seeds | converged | T2 events (cells removed) | seeds with events | cycles: median (range) | "
          f"time per run |")
    print("|---|---|---|---|---|---|")
    print(f"| 0-{args.seeds - 1} | {len(conv)} | {events.sum()} ({sum(x[4] for x in rows)}) | "
          f"{int((events > 0).sum())} | {np.median(cycles):.0f} ({cycles.min()}-{cycles.max()}) | "
          f"{wall / args.seeds:.2f} s |")
    print("\nseeds with events: " + ", ".join(f"{s} ({e})" for s, _, _, e, _ in rows if e))
    others = [x for x in rows if x[1] != "converged"]
    if others:
        print("not converged: " + ", ".join(f"{s} ({why})" for s, why, *_ in others))
    if args.large:
        print("\n| M = 10^4 seed | stop | cycles | T2 events | error |")
        print("|---|---|---|---|---|")
        for seed in (0, 1, 2):
            r = run_simulation(n_seeds=10**4, size=100.0 * (10**4 / 120) ** 0.5, rng=seed, metrics=False,
                               raise_on_inversion=False, max_cycles=30)
            r.final.validate()
            print(f"| {seed} | {r.stop_reason} | {r.n_cycles} | {len(r.events)} | {(r.error or '')[:90]} |")


if __name__ == "__main__":
    main()
