"""Figures of a simulation run (matplotlib, no display needed).

Each function takes a :class:`~sim.run.SimulationResult` and returns a
``matplotlib.figure.Figure``; :mod:`sim.output` saves them into a run directory.
Figures are built with the object API on the Agg canvas, so nothing here
touches pyplot's global state or needs a display.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from crackvision.mosaic import Mosaic

__all__ = [
    "draw_mosaic",
    "figure_mosaics",
    "figure_angle_histograms",
    "figure_metrics",
    "figure_trajectory",
    "figure_energy",
    "figure_ensemble_bands",
]


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def draw_mosaic(ax, mosaic: Mosaic, *, color: str = "k", linewidth: float = 0.8, interior_fill: bool = True):
    """Draw a mosaic's edges on `ax` (interior cells lightly filled when `interior_fill`)."""
    if interior_fill:
        from matplotlib.collections import PolyCollection

        polys = [mosaic.nodes[mosaic.cell(f)] for f in np.flatnonzero(mosaic.interior)]
        ax.add_collection(PolyCollection(polys, facecolors="#dde8f3", edgecolors="none"))
    segs = mosaic.nodes[mosaic.edges]
    ax.add_collection(LineCollection(segs, colors=color, linewidths=linewidth))
    x0, y0, x1, y1 = mosaic.domain.bounds
    pad = 0.01 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def figure_mosaics(result) -> Figure:
    """The initial and the final mosaic side by side."""
    fig = _figure(10, 5.2)
    axes = fig.subplots(1, 2)
    t = result.trajectory
    for ax, m, row, name in ((axes[0], result.initial, 0, "initial"), (axes[1], result.final, -1, "final")):
        draw_mosaic(ax, m)
        lam = t["lambda"][row]
        label = f"{name} (cycle {int(t['cycle'][row])})"
        if np.isfinite(lam):
            label += f": n = {t['n'][row]:.2f}, v = {t['v'][row]:.2f}, λ = {lam:.3f}"
        ax.set_title(label, fontsize=10)
    return fig


def figure_angle_histograms(result) -> Figure:
    """Junction-angle histograms of the initial and the final mosaic (the 90° → 120° shift)."""
    fig = _figure(7, 4)
    ax = fig.subplots()
    edges = result.angle_bin_edges
    if len(edges) and len(result.angle_counts):
        width = np.diff(edges)
        for row, name, color in ((0, "initial", "#c44e52"), (-1, "final", "#4c72b0")):
            counts = result.angle_counts[row]
            total = counts.sum()
            if total:
                ax.bar(edges[:-1], counts / total / width, width=width, align="edge", alpha=0.55, color=color,
                       label=f"{name} (cycle {int(result.trajectory['cycle'][row])})")
        for ref in (90, 120, 180):
            ax.axvline(ref, color="0.5", lw=0.6, ls=":")
        ax.set_xlim(0, 200)
        ax.legend()
    ax.set_xlabel("junction angle (degrees)")
    ax.set_ylabel("density (1/degree)")
    ax.set_title("Angles of the cells at interior nodes")
    return fig


def figure_metrics(result) -> Figure:
    """λ, p, d_H_rel, d_M_rel, n and v against cycle."""
    fig = _figure(7, 10.5)
    names = (("lambda", "λ"), ("p", "p"), ("d_H_rel", "d_H / √⟨A⟩"), ("d_M_rel", "d_M / √⟨A⟩"), ("n", "n"),
             ("v", "v"))
    axes = fig.subplots(len(names), 1, sharex=True)
    t = result.trajectory
    for ax, (key, label) in zip(axes, names):
        ok = np.isfinite(t[key])
        ax.plot(t["cycle"][ok], t[key][ok], "-", color="#4c72b0", lw=1.2)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("cycle")
    return fig


def figure_trajectory(result) -> Figure:
    """The run in the (n, v, D, λ) domain: the (n, v) plane and the (D, λ) plane, coloured by cycle."""
    fig = _figure(10, 4.6)
    ax_nv, ax_dl = fig.subplots(1, 2)
    t = result.trajectory
    ok = np.isfinite(t["n"]) & np.isfinite(t["v"]) & np.isfinite(t["D"]) & np.isfinite(t["lambda"])
    c = t["cycle"][ok]
    ax_nv.plot([2, 3.2], [4, 6.4], color="0.6", lw=0.8, ls="--", label="v = 2n")
    for (n, v), name in (((2, 4), "Gilbert"), ((3, 6), "Voronoi / honeycomb"), ((4, 4), "squares")):
        ax_nv.plot(n, v, "s", color="0.3", ms=5)
        ax_nv.annotate(name, (n, v), textcoords="offset points", xytext=(4, -10), fontsize=8)
    sc = ax_nv.scatter(t["n"][ok], t["v"][ok], c=c, s=10, cmap="viridis")
    ax_nv.set_xlabel("n (mean node corner degree)")
    ax_nv.set_ylabel("v (mean cell corner degree)")
    ax_nv.legend(loc="upper left", fontsize=8)
    ax_dl.scatter(t["lambda"][ok], t["D"][ok], c=c, s=10, cmap="viridis")
    ax_dl.set_xlabel("λ (mean roundness)")
    ax_dl.set_ylabel("D (mean regularity)")
    fig.colorbar(sc, ax=[ax_nv, ax_dl], label="cycle")
    return fig


def _tick_label(v: float) -> str:
    """A round tick value as '0.65', '1800' or '2.5×10⁵' (mathtext), never '2.5e+05'."""
    if v == 0 or 1e-3 <= abs(v) < 1e5:
        return np.format_float_positional(float(f"{v:.6g}"), trim="-")
    exponent = int(np.floor(np.log10(abs(v))))
    mantissa = f"{v / 10**exponent:.3g}"
    return rf"${mantissa}\times10^{{{exponent}}}$" if mantissa != "1" else rf"$10^{{{exponent}}}$"


def _log_ticks(axis, lo: float, hi: float) -> None:
    """Label a log axis that spans less than a decade with about five round values.

    Matplotlib labels only powers of ten on a log axis (and crowds its minor
    labels on a short one), so a range such as λ ∈ [0.45, 0.83] would be hard
    to read. Wider ranges keep matplotlib's decade labels.
    """
    from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator, NullFormatter

    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi) or hi / lo > 10:
        return
    ticks = MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
    ticks = ticks[(ticks >= lo * 0.97) & (ticks <= hi * 1.03) & (ticks > 0)]
    if len(ticks) < 2:
        ticks = np.array([lo, hi])
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: _tick_label(v)))
    axis.set_minor_formatter(NullFormatter())


#: The fitted quantities of a run, as labelled on the energy figure.
_ENERGY_LABELS = {"E": "E", "epsilon": "ε (interior cells)", "epsilon_hat": "ε̂ = ε / Σ G_hex A²"}


def figure_energy(result) -> Figure:
    """E, ε and ε̂ against λ on log–log axes, each with its fit Q = α λ^(−β).

    Each panel shows the recorded cycles, the fitted line, and β, R² and the
    cycles fitted; E is the run's E = γ ΣA + η L (E = L at the defaults γ = 0, η = 1).
    """
    fig = _figure(13, 4.4)
    axes = fig.subplots(1, len(_ENERGY_LABELS))
    t = result.trajectory
    gamma = result.parameters.get("gamma", 0.0)
    eta = result.parameters.get("eta", 1.0)
    sc = None
    for ax, (key, label) in zip(axes, _ENERGY_LABELS.items()):
        if key == "E":
            crack = "L" if eta == 1 else f"{eta:g} L"
            area = "ΣA" if gamma == 1 else f"{gamma:g} ΣA"
            label = (f"E = {crack}  (γ = 0, η = {eta:g})" if gamma == 0 else
                     f"E = {area} + {crack}  (γ = {gamma:g}, η = {eta:g})")
        lam, q = t["lambda"], t[key]
        ok = np.isfinite(lam) & np.isfinite(q) & (lam > 0) & (q > 0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        if ok.any():
            sc = ax.scatter(lam[ok], q[ok], c=t["cycle"][ok], s=12, cmap="viridis", zorder=2)
            fit = result.fits.get(key)
            if fit is not None:
                x = np.geomspace(lam[ok].min(), lam[ok].max(), 50)
                ax.plot(x, fit.alpha * x ** -fit.beta, "-", color="#c44e52", lw=1.3, zorder=3,
                        label=f"α λ^(−β): β = {fit.beta:.3f}, R² = {fit.r2:.3f}\n"
                              f"cycles {fit.first_cycle}–{fit.last_cycle} ({fit.n_points} points)")
                ax.legend(fontsize=8, loc="best")
            pad = 1.03
            ax.set_xlim(lam[ok].min() / pad, lam[ok].max() * pad)
            ax.set_ylim(q[ok].min() / pad, q[ok].max() * pad)
            _log_ticks(ax.xaxis, lam[ok].min(), lam[ok].max())
            _log_ticks(ax.yaxis, q[ok].min(), q[ok].max())
        ax.set_xlabel("λ (mean roundness, log scale)")
        ax.set_ylabel(f"{label}, log scale")
        ax.grid(alpha=0.3, which="major")
    if sc is not None:
        fig.colorbar(sc, ax=list(axes), label="cycle")
    fig.suptitle("Energies against roundness, fitted as Q = α λ^(−β) over the recorded cycles", fontsize=10)
    return fig


def figure_ensemble_bands(summary: dict, metrics=(("lambda", "λ"), ("n", "n"), ("v", "v"), ("D", "D"), ("p", "p"),
                                                   ("d_H_rel", "d_H / √⟨A⟩"))) -> Figure:
    """Metrics against cycle for every group of an ensemble: the mean, the 25–75 % and 5–95 % bands.

    `summary` is :func:`sim.ensemble.ensemble_summary` (or :func:`sim.ensemble.read_summary_csv`).
    """
    fig = _figure(7, 2.0 * len(metrics) + 0.8)
    axes = fig.subplots(len(metrics), 1, sharex=True)
    colors = ("#4c72b0", "#c44e52", "#55a868", "#8172b2", "#ccb974", "#64b5cd", "#8c8c8c", "#e17c05")
    for g, (group, entry) in enumerate(summary.items()):
        color = colors[g % len(colors)]
        c = entry["cycle"]
        n = int(entry["count"]["lambda"].max()) if len(c) else 0
        for ax, (key, label) in zip(axes, metrics):
            mean = entry["mean"][key]
            ok = np.isfinite(mean)
            if not ok.any():
                continue
            ax.fill_between(c[ok], entry["q05"][key][ok], entry["q95"][key][ok], color=color, alpha=0.15, lw=0)
            ax.fill_between(c[ok], entry["q25"][key][ok], entry["q75"][key][ok], color=color, alpha=0.3, lw=0)
            ax.plot(c[ok], mean[ok], "-", color=color, lw=1.2, label=f"{group} ({n} runs)" if key == metrics[0][0]
                    else None)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best", title="mean, 25-75 % and 5-95 % of the runs", title_fontsize=7)
    axes[-1].set_xlabel("cycle")
    return fig
