"""The paper's findings at its parameters, averaged over seeds; the effect of a, b and N.

Run: ``python benchmarks/paper_reproduction.py`` (about ten minutes on two cores;
``--distances-only`` prints only the d_H / d_M table).
Prints the tables quoted in docs/simulation.md and writes the figures
``docs/img/sim_paper_trajectories.png``, ``docs/img/sim_angles.png`` and
``docs/img/sim_parameters.png``.

Setup (Haque et al., arXiv 2305.01991): a = 0.05, b = 1.2, N = 25, κ = 1,
a 100 × 100 box, M = 120 Gilbert seeds, the residual stopping rule (tol 1e-3),
T2 events on; seeds 0 … `--seeds` − 1 from both starts: Gilbert cracks of
uniform directions (the spec) and of two perpendicular families
(``directions="orthogonal"``, the paper's 90° start). Metrics as in
docs/metrics.md (τ = 10°); E = γ ΣA + η L with the defaults γ = 0, η = 1, so
E = L; E, ε and ε̂ are each fitted as α λ^(−β) over every cycle of each run.

Tables:

1. initial, final and fixed-point metrics (mean ± sd over the seeds), both starts;
2. the power-law fits of E = L, ε and ε̂, both starts;
3. per seed, d_H and d_M to the centroidal Voronoi at cycle 0 and at the end,
   in box units and relative to sqrt(mean interior-cell area), beside the
   paper's d_H ≈ 1.8 (box units, 100 × 100 box);
4. maturation speed against a, b and N;
5. the κ at which 200 cycles stop staying planar, per seed.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import machine_line  # noqa: E402  (beside this script)
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from crackvision.metrics import fit_energy_power_law  # noqa: E402
from sim.gilbert import gilbert_tessellation  # noqa: E402
from sim.run import run_simulation  # noqa: E402
from sim.springs import SpringModel, SpringParameters  # noqa: E402

PAPER_D_H = 1.8  # the paper's d_H, box units (100 x 100 box)
STRAIGHT = 170.0  # angles at or above this are the straight side of a T, left out of the peak


def angle_peak(counts: np.ndarray, edges: np.ndarray) -> float:
    """Mode of the corner-angle histogram (angles below STRAIGHT degrees), smoothed over three bins (15°)."""
    centres = 0.5 * (edges[:-1] + edges[1:])
    keep = edges[1:] <= STRAIGHT
    c = counts[keep].astype(float)
    smooth = np.convolve(c, np.ones(3), mode="same")
    return float(centres[keep][np.argmax(smooth)])


def corner_angle_mean(counts: np.ndarray, edges: np.ndarray) -> float:
    """Mean of the junction angles below STRAIGHT degrees (bin centres)."""
    centres = 0.5 * (edges[:-1] + edges[1:])
    keep = edges[1:] <= STRAIGHT
    return float((counts[keep] * centres[keep]).sum() / max(counts[keep].sum(), 1))


def straight_fraction(counts: np.ndarray, edges: np.ndarray) -> float:
    """Fraction of junction angles within 10° of 180° (the T's straight sides)."""
    near = (edges[:-1] >= 170.0) & (edges[1:] <= 190.0)
    return float(counts[near].sum() / max(counts.sum(), 1))


def padded(series: list[np.ndarray], length: int) -> np.ndarray:
    """Stack trajectories, each extended with its last value (a converged run stays at its fixed point)."""
    out = np.empty((len(series), length))
    for i, s in enumerate(series):
        out[i, : len(s)] = s
        out[i, len(s):] = s[-1]
    return out


def fmt(values, digits=3) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}"


def figure(w, h):
    fig = Figure(figsize=(w, h), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def paper_setup(n_seeds: int, directions: str = "uniform"):
    """Seeds 0 .. n_seeds - 1 at the paper's setup: (runs, failed, seconds per run by seed)."""
    runs, failed, seconds = [], [], {}
    for seed in range(n_seeds):
        t0 = time.perf_counter()
        r = run_simulation(rng=seed, directions=directions, raise_on_inversion=False)
        seconds[seed] = time.perf_counter() - t0
        if r.stop_reason == "inverted":
            failed.append((seed, r.n_cycles + 1, r.error.split(": ")[0] if r.error else ""))
            continue
        runs.append((seed, r))
    return runs, failed, seconds


def cell_scale(m) -> float:
    """sqrt(mean interior-cell area), mosaic (box) units: the length d_H_rel and d_M_rel are relative to."""
    return float(np.sqrt(m.cell_areas[m.interior].mean()))


def distance_tables(runs, seconds) -> None:
    """Per seed: d_H and d_M at cycle 0 and at the end, absolute and relative; their falls; the paper's d_H."""
    print("d_H and d_M between the cracks and the centroidal Voronoi diagram (window of core cells), cycle 0 -> "
          "the last cycle; box units (100 x 100 box) and relative to sqrt(mean interior-cell area)")
    print("| seed | cycles | run s | sqrt(mean interior-cell area) | d_H | d_H_rel | d_M | d_M_rel | "
          "d_H_rel, d_M_rel fall |")
    print("|---|---|---|---|---|---|---|---|---|")
    cols = {k: ([], []) for k in ("scale", "d_H", "d_H_rel", "d_M", "d_M_rel")}
    falls = {"d_H_rel": 0, "d_M_rel": 0, "both": 0}
    for seed, r in runs:
        t = r.trajectory
        vals = {"scale": (cell_scale(r.initial), cell_scale(r.final))}
        vals.update({k: (t[k][0], t[k][-1]) for k in ("d_H", "d_H_rel", "d_M", "d_M_rel")})
        for k, (a, b) in vals.items():
            cols[k][0].append(a)
            cols[k][1].append(b)
        fell = {k: vals[k][1] < vals[k][0] for k in ("d_H_rel", "d_M_rel")}
        falls["d_H_rel"] += fell["d_H_rel"]
        falls["d_M_rel"] += fell["d_M_rel"]
        falls["both"] += fell["d_H_rel"] and fell["d_M_rel"]
        cells = [f"{vals[k][0]:.3f} → {vals[k][1]:.3f}" if k != "scale" and k.endswith("rel")
                 else f"{vals[k][0]:.2f} → {vals[k][1]:.2f}" for k in ("scale", "d_H", "d_H_rel", "d_M", "d_M_rel")]
        verdict = ", ".join("yes" if fell[k] else "NO" for k in ("d_H_rel", "d_M_rel"))
        print(f"| {seed} | {r.n_cycles} | {seconds[seed]:.1f} | {' | '.join(cells)} | {verdict} |")
    cells = [f"{fmt(cols[k][0], 3 if k.endswith('rel') else 2)} → {fmt(cols[k][1], 3 if k.endswith('rel') else 2)}"
             for k in ("scale", "d_H", "d_H_rel", "d_M", "d_M_rel")]
    n = len(runs)
    print(f"| mean ± sd | {statistics.median(r.n_cycles for _, r in runs):.0f} (median) | "
          f"{statistics.median(seconds[s] for s, _ in runs):.1f} (median) | {' | '.join(cells)} | "
          f"{falls['both']} of {n} both |")
    print(f"\nd_H_rel falls in {falls['d_H_rel']} of {n} seeds, d_M_rel in {falls['d_M_rel']} of {n}, "
          f"both in {falls['both']} of {n}.")
    end_dH = np.asarray(cols["d_H"][1])
    end_scale = np.asarray(cols["scale"][1])
    print(f"paper: d_H ≈ {PAPER_D_H} box units; here d_H = {fmt(cols['d_H'][0], 2)} box units at cycle 0 and "
          f"{fmt(end_dH, 2)} at the end, with sqrt(mean interior-cell area) = {fmt(end_scale, 2)} box units "
          f"(the paper's value is {PAPER_D_H / end_scale.mean():.2f} of it, ours {(end_dH / end_scale).mean():.2f})\n")


def on_T(runs, key, grid):
    """(seeds, len(grid)) the metric `key` of every run against the maturity time (a converged run holds its end)."""
    out = []
    for _, r in runs:
        t = r.trajectory
        if key == "peak":
            y = np.array([angle_peak(c, r.angle_bin_edges) for c in r.angle_counts])
        else:
            y = t[key]
        ok = np.isfinite(y)
        out.append(np.interp(grid, t["T"][ok], y[ok]))
    return np.array(out)


def summary_table(starts: dict) -> None:
    """Table 1: initial, final (and fixed point for the uniform start) of both starts."""
    keys = ("lambda", "n", "v", "D", "p", "d_H_rel", "d_M_rel")
    paper = {"lambda": "≈ 0.45 → ≈ 0.83", "n": "2 → towards 3", "v": "4 → towards 6", "D": "–",
             "p": "falls", "d_H_rel": "falls", "d_M_rel": "–"}
    runs = starts["uniform"]
    seeds = [s for s, _ in runs]
    # the same seeds run on to the fixed point itself (metrics every 50 cycles only)
    tight = [run_simulation(rng=s, tol=1e-7, max_cycles=20000, metrics_every=50, hausdorff=False) for s in seeds]
    fixed = {k: [r.trajectory[k][-1] for r in tight] for k in ("lambda", "n", "v", "D", "p")}
    head = " | ".join(f"{d}: initial | {d}: final" for d in starts)
    print(f"| quantity | paper | {head} | uniform: fixed point (residual 1e-7) |")
    print("|---|---|" + "---|---|" * len(starts) + "---|")

    def cells(fn, digits=3):
        return " | ".join(f"{fmt([fn(r, 0) for _, r in rs], digits)} | {fmt([fn(r, -1) for _, r in rs], digits)}"
                          for rs in starts.values())

    for k in keys:
        fp = fmt(fixed[k]) if k in fixed else "–"
        print(f"| {k} | {paper[k]} | {cells(lambda r, i: r.trajectory[k][i])} | {fp} |")
    print(f"| junction-angle peak (deg; mode of the angles < 170°, 15° smoothing) | 90 → 120 | "
          f"{cells(lambda r, i: angle_peak(r.angle_counts[i], r.angle_bin_edges), 1)} | – |")
    print(f"| mean junction angle below 170° (deg) | – | "
          f"{cells(lambda r, i: corner_angle_mean(r.angle_counts[i], r.angle_bin_edges), 1)} | – |")
    print(f"| fraction of straight angles (170-190°) | – | "
          f"{cells(lambda r, i: straight_fraction(r.angle_counts[i], r.angle_bin_edges))} | – |")
    print(f"| v / n | 2 | {cells(lambda r, i: r.trajectory['v'][i] / r.trajectory['n'][i])} | "
          f"{fmt(np.divide(fixed['v'], fixed['n']))} |")
    cyc = " | ".join(f"– | {statistics.median(r.n_cycles for _, r in rs):.0f} "
                     f"({min(r.n_cycles for _, r in rs)}–{max(r.n_cycles for _, r in rs)})" for rs in starts.values())
    fixed_cycles = [r.n_cycles for r in tight]
    print(f"| cycles (median, range) | – | {cyc} | {statistics.median(fixed_cycles):.0f} "
          f"({min(fixed_cycles)}–{max(fixed_cycles)}) |")
    ev = " | ".join(f"– | {sum(len(r.events) for _, r in rs)} in {sum(1 for _, r in rs if r.events)} seeds"
                    for rs in starts.values())
    print(f"| T2 events | – | {ev} | – |")
    print()


def fits_table(starts: dict) -> None:
    """Table 2: the power-law fits of E = L, ε, ε̂ (and E = ΣA + L refitted), both starts."""
    print("Fits Q = α λ^(−β) over each trajectory (every cycle), and over all runs' cycles pooled")
    print("| start | quantity | paper β | β (mean ± sd) | R² (mean, min) | pooled β (R²) |")
    print("|---|---|---|---|---|---|")
    labels = {"E": "E = L (γ = 0, η = 1)", "epsilon": "ε (interior cells)", "epsilon_hat": "ε̂"}
    for start, runs in starts.items():
        lam_all = np.concatenate([r.trajectory["lambda"] for _, r in runs])
        for k, label in labels.items():
            fits = [r.fits[k] for _, r in runs if k in r.fits]
            pooled = fit_energy_power_law(lam_all, np.concatenate([r.trajectory[k] for _, r in runs]))
            r2 = [f.r2 for f in fits]
            print(f"| {start} | {label} | {'1.13 (E)' if k == 'E' else '–'} | {fmt([f.beta for f in fits])} | "
                  f"{np.mean(r2):.3f}, {min(r2):.3f} | {pooled.beta:.3f} ({pooled.r2:.3f}) |")
        box = [float(r.initial.cell_areas.sum()) for _, r in runs]
        fits = [fit_energy_power_law(r.trajectory["lambda"], a + r.trajectory["crack_length"],
                                     cycles=r.trajectory["cycle"]) for a, (_, r) in zip(box, runs)]
        pooled = fit_energy_power_law(lam_all, np.concatenate([a + r.trajectory["crack_length"]
                                                               for a, (_, r) in zip(box, runs)]))
        r2 = [f.r2 for f in fits]
        print(f"| {start} | E = ΣA + L (γ = η = 1, refitted) | 1.13 (E) | {fmt([f.beta for f in fits])} | "
              f"{np.mean(r2):.3f}, {min(r2):.3f} | {pooled.beta:.3f} ({pooled.r2:.3f}) |")
    print()


def bands_figure(starts: dict, img: Path) -> None:
    """Mean, ±1 sd and 5–95 % bands over seeds against T, both starts, with the paper's final λ."""
    T_end = max(r.trajectory["T"][-1] for rs in starts.values() for _, r in rs)
    grid = np.r_[0.0, np.geomspace(0.02, T_end, 200)]
    fig = figure(13, 7)
    axes = fig.subplots(2, 4).ravel()
    colors = {"uniform": "#4c72b0", "orthogonal": "#dd8452"}
    for ax, k, label in zip(axes, ("lambda", "n", "v", "D", "p", "d_H_rel", "d_M_rel", "peak"),
                            ("λ", "n", "v", "D", "p", "d_H / √⟨A⟩", "d_M / √⟨A⟩",
                             "junction-angle peak (deg)")):
        for start, runs in starts.items():
            data = on_T(runs, k, grid)
            mean, sd = data.mean(axis=0), data.std(axis=0, ddof=1)
            lo, hi = np.quantile(data, [0.05, 0.95], axis=0)
            c = colors.get(start, "0.3")
            ax.fill_between(grid, lo, hi, color=c, alpha=0.12, lw=0)
            ax.fill_between(grid, mean - sd, mean + sd, color=c, alpha=0.3, lw=0)
            ax.plot(grid, mean, color=c, lw=1.5, label=f"{start} start")
        ax.set_xscale("symlog", linthresh=0.1)
        ax.set_xlabel("maturity time T")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].axhline(0.83, color="#c44e52", ls=":", lw=1, label="paper, final ≈ 0.83")
    axes[0].legend(fontsize=7)
    n = len(next(iter(starts.values())))
    fig.suptitle(f"Paper setup, {n} seeds per start: mean, ±1 sd and 5–95 % over seeds against T "
                 "(a converged run holds its fixed point)")
    fig.savefig(img / "sim_paper_trajectories.png")


def kappa_thresholds() -> None:
    """Table 5: per seed, the largest κ for which 200 cycles from the Gilbert start stay planar (fixed topology)."""
    # where does kappa break in practice? bisection per seed on "the first 200 cycles stay planar"
    p0 = SpringParameters()
    print(f"\nStability in kappa at the paper's a, b, N (fixed-centroid bound {p0.kappa_bound(3):.3f}, "
          f"no-overshoot bound {p0.kappa_bound_monotone(3):.3f}): the largest kappa for which 200 cycles from the "
          "Gilbert "
          "tessellation stay planar with fixed topology (up to the enforced stable bound)")
    print("| seed | kappa threshold | cycle of the first failure just above it |")
    print("|---|---|---|")
    thresholds = []
    for seed in range(10):
        lo, hi, fail_cycle = 0.25, p0.kappa_bound(3) * 0.999, None
        start = gilbert_tessellation(120, size=100.0, rng=seed)
        hi = 0.999 * SpringModel(start, p0).kappa_bound
        ok_hi = run_simulation(start, kappa=hi, stop="paper", tol=0.0, max_cycles=200, metrics=False,
                               raise_on_inversion=False, fixed_topology=True)
        if ok_hi.stop_reason != "inverted":
            thresholds.append(hi)
            print(f"| {seed} | ≥ {hi:.3f} (no failure below the stable bound) | – |")
            continue
        fail_cycle = ok_hi.n_cycles + 1
        for _ in range(9):
            mid = 0.5 * (lo + hi)
            r = run_simulation(start, kappa=mid, stop="paper", tol=0.0, max_cycles=200, metrics=False,
                               raise_on_inversion=False, fixed_topology=True)
            if r.stop_reason == "inverted":
                hi, fail_cycle = mid, r.n_cycles + 1
            else:
                lo = mid
        thresholds.append(lo)
        print(f"| {seed} | {lo:.3f} | {fail_cycle} |")
    print(f"median threshold {statistics.median(thresholds):.3f}, min {min(thresholds):.3f}, "
          f"max {max(thresholds):.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30, help="seeds per start (default 30)")
    ap.add_argument("--img", default=str(ROOT / "docs" / "img"), help="where to write the figures")
    ap.add_argument("--distances-only", action="store_true", help="print only the d_H / d_M table")
    ap.add_argument("--thresholds-only", action="store_true", help="print only the kappa thresholds (table 5)")
    args = ap.parse_args(argv)
    img = Path(args.img)
    img.mkdir(parents=True, exist_ok=True)

    print(f"machine: {machine_line(numpy=np.__version__)}")
    print(f"command: python benchmarks/paper_reproduction.py --seeds {args.seeds}"
          f"{' --distances-only' if args.distances_only else ''}")
    if args.thresholds_only:
        kappa_thresholds()
        return
    starts, seconds = {}, {}
    for directions in ("uniform", "orthogonal"):
        runs, failed, sec = paper_setup(args.seeds, directions)
        starts[directions], seconds[directions] = runs, sec
        print(f"{directions} start: seeds 0-{args.seeds - 1}, {len(runs)} runs completed; stopped: "
              f"{[(s, c) for s, c, _ in failed]} (seed, cycle)")
        if args.distances_only:
            break
    print()
    distance_tables(starts["uniform"], seconds["uniform"])
    if args.distances_only:
        return
    summary_table(starts)
    fits_table(starts)
    bands_figure(starts, img)
    runs = starts["uniform"]

    # figure: angle histograms pooled over seeds
    fig = figure(7, 4)
    ax = fig.subplots()
    edges = runs[0][1].angle_bin_edges
    width = np.diff(edges)
    for row, name, color in ((0, "initial (Gilbert)", "#c44e52"), (-1, "final", "#4c72b0")):
        counts = np.sum([r.angle_counts[row] for _, r in runs], axis=0)
        ax.bar(edges[:-1], counts / counts.sum() / width, width=width, align="edge", alpha=0.55, color=color,
               label=name)
    for ref in (90, 120, 180):
        ax.axvline(ref, color="0.5", lw=0.6, ls=":")
    ax.set_xlim(0, 200)
    ax.set_xlabel("junction angle (degrees)")
    ax.set_ylabel("density (1/degree)")
    ax.legend()
    ax.set_title(f"Angles at interior nodes, uniform start, {len(runs)} seeds pooled")
    fig.savefig(img / "sim_angles.png")

    # figure 5 analogue: a, b, N against maturation speed
    variants = {
        "a": [0.01, 0.025, 0.05, 0.07],
        "b": [1.15, 1.2, 1.3, 1.5],
        "N": [1, 3, 10, 25],
    }
    n_seeds = 5
    fig = figure(12, 6.5)
    axes = fig.subplots(2, 3)
    print(f"Maturation speed (λ, mean over seeds 0-{n_seeds - 1}; others at the paper's values; kappa = 1)")
    print("| varied | value | ΔT per cycle | cycles to λ ≥ 0.75 (mean) | T at λ ≥ 0.75 | final λ | "
          "κ bound (fixed centroids) |")
    print("|---|---|---|---|---|---|")
    for col, (name, values) in enumerate(variants.items()):
        ax, ax_rescaled = axes[0, col], axes[1, col]
        for value in values:
            p = {"a": 0.05, "b": 1.2, "N": 25, name: value}
            params = SpringParameters(**p)
            gain = params.maturity_step
            lams, reach = [], []
            # a fixed number of cycles (the same T for every value), not a stopping rule
            max_cycles = min(2500, int(30 / gain) + 1)
            for seed in range(n_seeds):
                r = run_simulation(rng=seed, hausdorff=False, stop="paper", tol=0.0, max_cycles=max_cycles,
                                   raise_on_inversion=False, **p)
                lams.append(r.trajectory["lambda"])
                hit = np.flatnonzero(r.trajectory["lambda"] >= 0.75)
                reach.append(hit[0] if len(hit) else np.nan)
            T = max(len(s) for s in lams)
            mean = padded(lams, T).mean(axis=0)
            x = np.arange(T)
            ax.plot(x, mean, label=f"{name} = {value:g}")
            ax_rescaled.plot(x * gain, mean, label=f"{name} = {value:g}")
            print(f"| {name} | {value:g} | {gain:.4f} | {np.nanmean(reach):.1f} | {np.nanmean(reach) * gain:.2f} | "
                  f"{mean[-1]:.3f} | {params.kappa_bound(3):.3f} |")
        ax.set_xscale("symlog", linthresh=1)
        ax.set_xlabel("cycle")
        ax.set_ylabel("λ")
        ax.set_title(f"varying {name}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        ax_rescaled.set_xscale("symlog", linthresh=0.1)
        ax_rescaled.set_xlabel("maturity time T (cycle × ΔT)")
        ax_rescaled.set_ylabel("λ")
        ax_rescaled.grid(alpha=0.3)
    fig.suptitle("Effect of a, b and N on how fast the mosaic matures (top); against the maturity time T, "
                 "the curves collapse (bottom)")
    fig.savefig(img / "sim_parameters.png")

    kappa_thresholds()
    print(f"\nfigures written to {img}")


if __name__ == "__main__":
    main()
