"""Figures of a simulation run (matplotlib, no display needed).

Each function takes a :class:`~sim.run.SimulationResult` and returns a
``matplotlib.figure.Figure``; :mod:`sim.output` saves them into a run directory.
Figures are built with the object API on the Agg canvas, so nothing here
touches pyplot's global state or needs a display.

Time axis. The per-cycle figures are drawn against the dimensionless maturity
time ``T`` (the cumulative per-cycle gain, 0 at cycle 0: the trajectory column
``"T"``) with the cycles of the run on a second axis along the top; a trajectory
without ``"T"`` is drawn against the cycle. The axis is logarithmic when the
transient is short compared with the run: when λ (the mean of the runs for an
ensemble) has made half of its total change, and keeps it (stays within half
of its change of its last value), before 10 % of the time range
(:data:`LOG_TIME_CHANGE`, :data:`LOG_TIME_FRACTION`). The axis is then
``symlog``, linear from 0 up to the first cycle's time and logarithmic beyond,
so the start (T = 0) stays on the axis. λ approaches its fixed point with a long
tail: at the paper's setup (seeds 3 and 4) it makes 47–53 % of its change in
the first cycle, but 90 % only at cycle 10, which is 12–13 % of the run with
the paper's stopping rule and 3.6–3.8 % with the residual rule: a 90 % rule
would put the same transient on either side of the border.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from crackvision.mosaic import Mosaic

__all__ = [
    "REFERENCE_POINTS",
    "LOG_TIME_CHANGE",
    "LOG_TIME_FRACTION",
    "draw_mosaic",
    "figure_mosaics",
    "figure_angle_histograms",
    "figure_metrics",
    "figure_trajectory",
    "figure_energy",
    "figure_ensemble_bands",
]


#: Reference mosaics in the (n, v, D, λ) domain, quoted from the reference table of
#: crackvision's metrics specification ("Reference values": spec/metrics.md); the
#: "paper" rows are the real mosaics of Haque, Mitra, Tarafdar and Dutta (arXiv
#: 2305.01991). NaN where the table gives no value (D of Gilbert, Poisson–Voronoi
#: and CVT): those are drawn on the (D, λ) plane as a line at their λ.
REFERENCE_POINTS = {
    "paper: real mud crack I": {"n": 2.87, "v": 5.42, "D": 0.387, "lambda": 0.774},
    "paper: real mud crack II": {"n": 2.95, "v": 5.60, "D": 0.399, "lambda": 0.791},
    "paper: real honeycomb": {"n": 3.00, "v": 6.00, "D": 0.765, "lambda": 0.904},
    "Gilbert (interior cells)": {"n": 2.0, "v": 3.95, "D": np.nan, "lambda": 0.49},
    "Poisson–Voronoi (τ = 10°)": {"n": 2.94, "v": 5.8, "D": np.nan, "lambda": 0.725},
    "CVT (Lloyd-converged Voronoi)": {"n": 3.0, "v": 6.0, "D": np.nan, "lambda": 0.893},
    "regular hexagons": {"n": 3.0, "v": 6.0, "D": 1.0, "lambda": 0.9069},
}

#: Markers of the reference points (marker, colour, size), in the order of REFERENCE_POINTS.
#: Those at (3, 6) are nested (honeycomb hexagon, hollow CVT square around it, hexagon star on top).
_REFERENCE_STYLE = (("o", "#8c564b", 7, True), ("D", "#8c564b", 6, True), ("h", "#e17c05", 9, True),
                    ("v", "0.35", 7, True), ("^", "#2ca02c", 7, True), ("s", "#9467bd", 13, False),
                    ("*", "#d62728", 8, True))

#: The share of its total change λ must have made, and keep, for the transient to be over.
LOG_TIME_CHANGE = 0.5
#: The time axis is logarithmic when λ's transient is over before this share of the time range.
LOG_TIME_FRACTION = 0.1


def new_figure(w: float, h: float) -> Figure:
    """A figure with its own Agg canvas and constrained layout (never pyplot: the caller's backend is left alone)."""
    fig = Figure(figsize=(w, h), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _run_time(trajectory) -> tuple[np.ndarray, np.ndarray, bool]:
    """The time of every row, the cycles, and whether the time is T (else the cycle).

    The cycle when there is no finite ``"T"`` or it does not grow over the run (no gain).
    """
    cycle = np.asarray(trajectory["cycle"], dtype=float)
    T = trajectory.get("T") if hasattr(trajectory, "get") else None
    if T is not None:
        T = np.asarray(T, dtype=float)
        if len(T) == len(cycle) and len(T) and np.isfinite(T).all() and (len(T) == 1 or T[-1] > T[0]):
            return T, cycle, True
    return cycle, cycle, False


def _time_label(use_T: bool) -> str:
    return "T (maturity time: cumulative per-cycle gain)" if use_T else "cycle"


def _at(label_T: bool, T: float, cycle: float) -> str:
    """'T = 1.25, cycle 40' or 'cycle 40'."""
    return f"T = {T:.3g}, cycle {int(cycle)}" if label_T else f"cycle {int(cycle)}"


def _settling_time(x: np.ndarray, y: np.ndarray) -> float:
    """The first x after which y has made LOG_TIME_CHANGE of its total change and keeps it.

    That is, after which y stays within (1 - LOG_TIME_CHANGE) of its total change of its last value.

    NaN when y has fewer than three finite points or does not change.
    """
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = np.asarray(x, dtype=float)[ok], np.asarray(y, dtype=float)[ok]
    if len(x) < 3:
        return np.nan
    change = abs(y[-1] - y[0])
    if not change > 0:
        return np.nan
    away = np.flatnonzero(np.abs(y - y[-1]) > (1.0 - LOG_TIME_CHANGE) * change)
    return float(x[away[-1] + 1]) if len(away) else float(x[0])


def _time_scale(series) -> tuple[str, float]:
    """``("symlog", linthresh)`` when every (x, λ) of `series` settles early in their common x range.

    Else ``("linear", nan)``. linthresh is the smallest positive time (the first cycle's).
    """
    xs = [np.asarray(x, dtype=float)[np.isfinite(x)] for x, _ in series]
    if not xs or any(len(x) == 0 for x in xs):
        return "linear", np.nan
    lo = min(float(x.min()) for x in xs)
    hi = max(float(x.max()) for x in xs)
    positive = np.concatenate([x[x > 0] for x in xs])
    if not (hi > lo and lo >= 0 and len(positive)):
        return "linear", np.nan
    settled = [_settling_time(x, y) for x, y in series]
    if all(np.isfinite(t) and t - lo < LOG_TIME_FRACTION * (hi - lo) for t in settled):
        return "symlog", float(positive.min())
    return "linear", np.nan


def _apply_time_scale(ax, scale: tuple[str, float], lo: float, hi: float) -> None:
    """Set the x scale and limits [lo, hi] of a time axis."""
    kind, linthresh = scale
    if kind == "symlog":
        ax.set_xscale("symlog", linthresh=linthresh, linscale=0.5)
    if hi > lo:
        ax.set_xlim(lo, hi)


def _label_cycles(ax, cycle: np.ndarray) -> None:
    """Integer cycle labels (0, 1, 2, 5, 10, ...) on a symmetric-log cycle axis, instead of 10⁰, 10¹."""
    if ax.get_xscale() == "symlog" and len(cycle):
        ticks = _cycle_ticks(cycle, True)
        ax.set_xticks(ticks, labels=[f"{int(c)}" for c in ticks])


def _time_norm(time: np.ndarray, lam: np.ndarray):
    """The colour scale of a time: symmetric-log by the rule of the time axis, else linear."""
    from matplotlib.colors import Normalize, SymLogNorm

    kind, linthresh = _time_scale([(time, lam)])
    lo, hi = (float(np.min(time)), float(np.max(time))) if len(time) else (0.0, 1.0)
    if kind == "symlog":
        return SymLogNorm(linthresh=linthresh, linscale=0.5, vmin=lo, vmax=hi)
    return Normalize(vmin=lo, vmax=hi)


def _cycle_ticks(cycles: np.ndarray, log: bool) -> np.ndarray:
    """About six round cycle numbers within the range of `cycles` (1, 2, 5, 10, ... on a log axis)."""
    from matplotlib.ticker import MaxNLocator

    c0, c1 = float(cycles.min()), float(cycles.max())
    if log:
        decades = 10.0 ** np.arange(0, int(np.ceil(np.log10(max(c1, 1.0)))) + 1)
        ticks = np.concatenate([[0.0], (decades[:, None] * [1, 2, 5]).ravel()])
        if len(ticks[(ticks >= c0) & (ticks <= c1)]) > 8:
            ticks = np.concatenate([[0.0], decades])
    else:
        ticks = MaxNLocator(nbins=6, integer=True).tick_values(c0, c1)
    return ticks[(ticks >= c0) & (ticks <= c1)]


def _add_cycle_axis(ax, T: np.ndarray, cycle: np.ndarray) -> None:
    """Label the cycles of a run along the top of a T axis (only when T grows with every cycle)."""
    if len(T) < 2 or not (np.diff(T) > 0).all():
        return
    top = ax.twiny()
    if ax.get_xscale() == "symlog":
        top.set_xscale("symlog", linthresh=ax.xaxis.get_transform().linthresh, linscale=0.5)
    top.set_xlim(ax.get_xlim())
    ticks = _cycle_ticks(cycle, ax.get_xscale() == "symlog")
    top.set_xticks(np.interp(ticks, cycle, T), labels=[f"{int(c)}" for c in ticks])
    top.set_xticks([], minor=True)
    top.set_xlabel("cycle", fontsize=9)
    top.tick_params(labelsize=8)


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
    fig = new_figure(10, 5.6)   # room above the square panels for their titles
    axes = fig.subplots(1, 2)
    t = result.trajectory
    time, cycle, use_T = _run_time(t)
    for ax, m, row, name in ((axes[0], result.initial, 0, "initial"), (axes[1], result.final, -1, "final")):
        draw_mosaic(ax, m)
        lam = t["lambda"][row]
        label = f"{name} ({_at(use_T, time[row], cycle[row])})"
        if np.isfinite(lam):
            label += f": n = {t['n'][row]:.2f}, v = {t['v'][row]:.2f}, λ = {lam:.3f}"
        ax.set_title(label, fontsize=10)
    fig.supxlabel("shaded: interior cells (the cells the metrics average over); white: cells on the box",
                  fontsize=9)
    return fig


def figure_angle_histograms(result) -> Figure:
    """Junction-angle histograms of the initial and final mosaic (the 90° → 120° shift), labelled by T and cycle."""
    fig = new_figure(7, 4)
    ax = fig.subplots()
    time, cycle, use_T = _run_time(result.trajectory)
    edges = result.angle_bin_edges
    if len(edges) and len(result.angle_counts):
        width = np.diff(edges)
        for row, name, color in ((0, "initial", "#c44e52"), (-1, "final", "#4c72b0")):
            counts = result.angle_counts[row]
            total = counts.sum()
            if total:
                ax.bar(edges[:-1], counts / total / width, width=width, align="edge", alpha=0.55, color=color,
                       label=f"{name} ({_at(use_T, time[row], cycle[row])})")
        for ref in (90, 120, 180):
            ax.axvline(ref, color="0.5", lw=0.6, ls=":")
        ax.set_xlim(0, 200)
        ax.legend()
    ax.set_xlabel("junction angle (degrees)")
    ax.set_ylabel("density (1/degree)")
    ax.set_title("Angles of the cells at interior nodes")
    return fig


def figure_metrics(result) -> Figure:
    """λ, p, d_H_rel, d_M_rel, n and v against T (against the cycle without ``"T"``), the cycles along the top.

    The time axis is logarithmic when λ settles early (module notes).
    """
    fig = new_figure(7, 10.5)
    names = (("lambda", "λ"), ("p", "p"), ("d_H_rel", "d_H / √⟨A⟩"), ("d_M_rel", "d_M / √⟨A⟩"), ("n", "n"),
             ("v", "v"))
    axes = fig.subplots(len(names), 1, sharex=True)
    t = result.trajectory
    time, cycle, use_T = _run_time(t)
    for ax, (key, label) in zip(axes, names):
        ok = np.isfinite(t[key])
        ax.plot(time[ok], t[key][ok], "-", color="#4c72b0", lw=1.2)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if len(time):
        _apply_time_scale(axes[0], _time_scale([(time, t["lambda"])]), float(time.min()), float(time.max()))
    axes[-1].set_xlabel(_time_label(use_T))
    if use_T:
        _add_cycle_axis(axes[0], time, cycle)
    else:
        _label_cycles(axes[-1], cycle)
    return fig


def figure_trajectory(result) -> Figure:
    """The run in the (n, v, D, λ) domain: the (n, v) and (D, λ) planes, coloured by T (or cycle).

    The reference mosaics of :data:`REFERENCE_POINTS` are marked and named in the
    legend: the paper's real mud cracks I and II and real honeycomb, Gilbert,
    Poisson–Voronoi, CVT and regular hexagons. On the (D, λ) plane those without
    a tabulated D are a dotted vertical line at their λ.
    """
    fig = new_figure(11, 4.8)
    ax_nv, ax_dl = fig.subplots(1, 2)
    t = result.trajectory
    time, _cycle, use_T = _run_time(t)
    ok = np.isfinite(t["n"]) & np.isfinite(t["v"]) & np.isfinite(t["D"]) & np.isfinite(t["lambda"])
    c = time[ok]
    norm = _time_norm(time, t["lambda"])
    ax_nv.plot([1.9, 3.2], [3.8, 6.4], color="0.6", lw=0.8, ls="--", label="v = 2n")
    for (name, ref), (marker, color, size, filled) in zip(REFERENCE_POINTS.items(), _REFERENCE_STYLE):
        style = dict(marker=marker, color=color, ms=size, ls="none", mec="k" if filled else color,
                     mfc=color if filled else "none", mew=0.5 if filled else 1.5, zorder=4)
        ax_nv.plot([ref["n"]], [ref["v"]], label=name, **style)
        if np.isfinite(ref["D"]):
            ax_dl.plot([ref["lambda"]], [ref["D"]], label=name, **style)
        else:
            ax_dl.axvline(ref["lambda"], color=color, lw=1.0, ls=":", zorder=1, label=f"{name}: λ (no D tabulated)")
    sc = ax_nv.scatter(t["n"][ok], t["v"][ok], c=c, s=10, cmap="viridis", norm=norm, zorder=3)
    ax_nv.set_xlabel("n (mean node corner degree)")
    ax_nv.set_ylabel("v (mean cell corner degree)")
    ax_nv.legend(loc="upper left", fontsize=7)
    ax_dl.scatter(t["lambda"][ok], t["D"][ok], c=c, s=10, cmap="viridis", norm=norm, zorder=3)
    ax_dl.set_xlabel("λ (mean roundness)")
    ax_dl.set_ylabel("D (mean regularity)")
    ax_dl.legend(loc="upper left", fontsize=7)
    fig.colorbar(sc, ax=[ax_nv, ax_dl], label=_time_label(use_T))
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
    fig = new_figure(13, 4.4)
    axes = fig.subplots(1, len(_ENERGY_LABELS))
    t = result.trajectory
    time, _cycle, use_T = _run_time(t)
    norm = _time_norm(time, t["lambda"])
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
            sc = ax.scatter(lam[ok], q[ok], c=time[ok], s=12, cmap="viridis", norm=norm, zorder=2)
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
        fig.colorbar(sc, ax=list(axes), label=_time_label(use_T))
    fig.suptitle("Energies against roundness, fitted as Q = α λ^(−β) over the recorded cycles", fontsize=10)
    return fig


def _group_time(entry: dict) -> tuple[np.ndarray, np.ndarray, bool]:
    """An ensemble group's time per cycle (the mean of its runs' T, else the cycle), its cycles, and whether it is T."""
    cycle = np.asarray(entry["cycle"], dtype=float)
    T = entry.get("mean", {}).get("T")
    if T is not None:
        T = np.asarray(T, dtype=float)
        if len(T) == len(cycle) and len(T) and np.isfinite(T).all() and (len(T) == 1 or T[-1] > T[0]):
            return T, cycle, True
    return cycle, cycle, False


def figure_ensemble_bands(summary: dict, metrics=(("lambda", "λ"), ("n", "n"), ("v", "v"), ("D", "D"), ("p", "p"),
                                                   ("d_H_rel", "d_H / √⟨A⟩"))) -> Figure:
    """Metrics against T for every group of an ensemble: the mean, the 25–75 % and 5–95 % bands.

    `summary` is :func:`sim.ensemble.ensemble_summary` (or :func:`sim.ensemble.read_summary_csv`).
    A group's time is the mean of its runs' ``T`` at each cycle; without ``T`` it
    is the cycle. The axis is logarithmic when the mean λ of every group settles
    early (module notes). The cycles are labelled along the top when every group
    has the same T at each cycle.
    """
    fig = new_figure(7, 2.0 * len(metrics) + 0.8)
    axes = np.atleast_1d(fig.subplots(len(metrics), 1, sharex=True))
    colors = ("#4c72b0", "#c44e52", "#55a868", "#8172b2", "#ccb974", "#64b5cd", "#8c8c8c", "#e17c05")
    times = {group: _group_time(entry) for group, entry in summary.items()}
    for g, (group, entry) in enumerate(summary.items()):
        color = colors[g % len(colors)]
        c, _cycle, _ = times[group]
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
    use_T = bool(times) and all(u for _, _, u in times.values())
    series = [(x, entry["mean"]["lambda"]) for (x, _, _), entry in zip(times.values(), summary.values())
              if "lambda" in entry["mean"] and len(x)]
    if series:
        lo = min(float(np.nanmin(x)) for x, _ in series)
        hi = max(float(np.nanmax(x)) for x, _ in series)
        _apply_time_scale(axes[0], _time_scale(series), lo, hi)
    axes[0].legend(fontsize=7, loc="best", title="mean, 25-75 % and 5-95 % of the runs", title_fontsize=7)
    axes[-1].set_xlabel(_time_label(use_T))
    if use_T:
        (T0, c0, _), *rest = times.values()
        if all(len(T) == len(T0) and np.allclose(T, T0, rtol=1e-9, atol=0) for T, _, _ in rest):
            _add_cycle_axis(axes[0], T0, c0)
    elif times:
        _label_cycles(axes[-1], max((c for _, c, _ in times.values()), key=len))
    return fig
