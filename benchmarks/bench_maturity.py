"""The maturity time T: runs with different a, b, N and κ on one curve (the paper's Fig. 5 redone).

Run: ``python benchmarks/bench_maturity.py`` (a few minutes on two cores;
``--seeds K`` sets the ensemble that gives the band, default 8).

For one Gilbert start (M = 120, L = 100) the script runs the paper's setup and
runs with one of a, b, N, κ changed, each for T ≤ 6, and prints for each the
gain per cycle, the cycles it needs, and the largest difference of λ and n from
the paper's setup on a common T grid, against cycles taken as the clock (the
"per cycle" column, on the cycle grid of the paper's setup) and against the
band: the seed-to-seed sd of the paper's setup over ``--seeds`` starts at the
same T. It also prints the same differences for the definitions of T with
μ = 1, 1.5 (the one used), 2 and for the first-order gain κ (s − r) — the
choice of μ in :data:`sim.springs.MATURITY_MODE`. Writes
``docs/img/maturity_collapse.png`` (λ against cycle and against T).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _machine import machine_line  # noqa: E402  (beside this script)
from sim.gilbert import gilbert_tessellation  # noqa: E402
from sim.run import run_simulation  # noqa: E402
from sim.springs import SpringParameters  # noqa: E402

T_MAX = 6.0
CASES = [
    ("paper setup", {}),
    ("kappa 0.1", {"kappa": 0.1}),
    ("kappa 0.3", {"kappa": 0.3}),
    ("kappa 1.4", {"kappa": 1.4}),
    ("a 0.02", {"a": 0.02}),
    ("a 0.07", {"a": 0.07}),
    ("b 1.5", {"b": 1.5}),
    ("N 3", {"N": 3}),
    ("N 1", {"N": 1}),
]


def step_for(p: SpringParameters, mu: float | None) -> float:
    """ΔT per cycle for the decay of the mode mu (None: the first-order gain κ (s − r))."""
    if mu is None:
        return p.kappa * (p.shrink - p.swell)
    return -(math.log1p(-mu * p.kappa * p.shrink) + math.log1p(mu * p.kappa * p.swell)) / mu


def equal_gain_kappa(**changed) -> float:
    """The κ at which the parameters `changed` have the paper setup's ΔT (bisection)."""
    target = SpringParameters().maturity_step
    lo, hi = 1e-3, 0.6 / SpringParameters(**changed).shrink
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if SpringParameters(**changed, kappa=mid).maturity_step < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def trajectory(start, **params):
    p = SpringParameters(**params)
    cycles = int(math.ceil(T_MAX / p.maturity_step)) + 1
    r = run_simulation(start, **params, stop="paper", tol=0.0, max_cycles=cycles, hausdorff=False)
    return p, r.trajectory


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1, help="The Gilbert start of the compared runs.")
    args = ap.parse_args()
    print(f"machine: {machine_line(numpy=np.__version__)}")
    print(f"command: python benchmarks/bench_maturity.py --seeds {args.seeds} --seed {args.seed}\n")
    start = gilbert_tessellation(120, size=100.0, rng=args.seed)
    grid = np.linspace(0.25, T_MAX * 0.95, 80)
    runs = [(name, params, *trajectory(start, **params)) for name, params in CASES]
    for a in (0.02, 0.07):
        k = equal_gain_kappa(a=a)
        runs.append((f"a {a:g}, kappa {k:.3f} (equal gain)", {"a": a, "kappa": k}, *trajectory(start, a=a, kappa=k)))
    # the band: the paper's setup over other starts, at the same T
    band = []
    for s in range(args.seed + 1, args.seed + 1 + args.seeds):
        p, t = trajectory(gilbert_tessellation(120, size=100.0, rng=s))
        band.append([np.interp(grid, t["T"], t[k]) for k in ("lambda", "n")])
    sd = np.std(np.array(band), axis=0, ddof=1)  # (2, grid)
    ref_p, ref = runs[0][2], runs[0][3]
    print(f"band: sd over {args.seeds} other Gilbert starts at equal T, median over T <= {T_MAX:g}: "
          f"lambda {np.median(sd[0]):.4f}, n {np.median(sd[1]):.4f}\n")
    print("| run | gain per cycle (ΔT) | cycles to T = 6 | max Δλ per cycle | max Δλ in T | max Δn in T | "
          "max Δλ / band sd |")
    print("|---|---|---|---|---|---|---|")
    cycle_grid = np.arange(1, int(T_MAX / ref_p.maturity_step))
    for name, params, p, t in runs:
        d_cycle = np.abs(np.interp(cycle_grid, t["cycle"], t["lambda"]) - ref["lambda"][cycle_grid]).max()
        dl = np.abs(np.interp(grid, t["T"], t["lambda"]) - np.interp(grid, ref["T"], ref["lambda"]))
        dn = np.abs(np.interp(grid, t["T"], t["n"]) - np.interp(grid, ref["T"], ref["n"]))
        print(f"| {name} | {p.maturity_step:.4f} | {len(t['cycle']) - 1} | {d_cycle:.3f} | {dl.max():.4f} | "
              f"{dn.max():.3f} | {(dl / sd[0]).max():.2f} |")
    print("\nThe choice of mu (largest |Δλ| from the paper's setup over the runs above, T <= 6):\n")
    print("| definition of ΔT | " + " | ".join(name for name, *_ in runs[1:]) + " |")
    print("|---|" + "---|" * (len(runs) - 1))
    for label, mu in (("κ (s − r), first order", None), ("μ = 1", 1.0), ("μ = 1.5 (used)", 1.5), ("μ = 2", 2.0)):
        cells = []
        ref_T = ref["cycle"] * step_for(ref_p, mu)
        for name, params, p, t in runs[1:]:
            st = step_for(p, mu)
            if not st > 0:
                cells.append("—")
                continue
            dl = np.abs(np.interp(grid, t["cycle"] * st, t["lambda"]) - np.interp(grid, ref_T, ref["lambda"]))
            cells.append(f"{dl.max():.4f}")
        print(f"| {label} | " + " | ".join(cells) + " |")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.6), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for name, params, p, t in runs:
        ax1.plot(t["cycle"], t["lambda"], lw=1, label=name)
        ax2.plot(t["T"], t["lambda"], lw=1, label=name)
    m = np.mean(np.array(band), axis=0)
    ax2.fill_between(grid, m[0] - sd[0], m[0] + sd[0], color="0.8", label=f"±1 sd over {args.seeds} starts")
    ax1.set_xscale("log")
    ax1.set_xlabel("cycle")
    ax2.set_xlabel("maturity time T")
    for ax in (ax1, ax2):
        ax.set_ylabel("λ")
    ax2.legend(fontsize=6, loc="lower right")
    out = Path(__file__).resolve().parents[1] / "docs" / "img" / "maturity_collapse.png"
    fig.savefig(out, dpi=110)
    print(f"\nwrote {out.relative_to(out.parents[2])}")


if __name__ == "__main__":
    main()
