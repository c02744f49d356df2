"""Figures for papers: a comparison's band over maturity time T and its (n, v, D, λ) map.

matplotlib with the Agg backend (no screen needed). Each function returns a
``matplotlib.figure.Figure``; :func:`save_figure` writes it atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figure_comparison", "save_figure"]


def _figure(width: float, height: float):
    from matplotlib.figure import Figure   # not pyplot: the caller's backend is left alone

    return Figure(figsize=(width, height), layout="constrained")


def save_figure(fig, path, *, dpi: int = 150) -> Path:
    """Write `fig` to `path` atomically (PNG, PDF or SVG by the extension)."""
    from .io import atomic_write

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format=fmt, dpi=dpi)
    return path


_LABEL = {"n": "n", "v": "v", "D": "D", "lambda": "λ"}


def _colors(k: int):
    from matplotlib import colormaps

    cmap = colormaps["tab10" if k <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(max(k, 1))]


def _label(name) -> str:
    """An observation's label: its file name in full (no directories), or the name it was given."""
    name = str(name)
    return Path(name).name or name


def _draw_band(axes, band) -> None:
    """The band over T on the four metric-against-T axes: members thin, the mean with ±1 sd shaded."""
    name = _label(band.name)
    for ax, k in zip(axes, PLACEMENT_KEYS):
        if band.ensemble:
            for j, m in enumerate(band.members):
                t = m.table.get("T") if band.time == "T" else None
                t = m.cycles if t is None else t
                y = np.asarray(m.table[k], float)
                ok = np.isfinite(y)
                ax.plot(np.asarray(t, float)[ok], y[ok], color="0.75", lw=0.5, zorder=1,
                        label=f"{name}: {len(band.members)} runs" if j == 0 else None)
            lo, hi = band.mean[k] - band.sd[k], band.mean[k] + band.sd[k]
            ax.fill_between(band.T, lo, hi, color="0.45", alpha=0.35, lw=0, zorder=2,
                            label=f"{name}: mean ± 1 sd between seeds")
        ax.plot(band.T, band.mean[k], color="k" if band.ensemble else "0.35", lw=1.2, zorder=3,
                ls="-" if band.ensemble else "--",
                label=f"{name}: mean" if band.ensemble else f"{name}: one run")
        ax.set_xlabel("maturity time T" if band.time == "T" else "cycle (the runs have no T)")
        ax.set_ylabel(_LABEL[k])


def figure_comparison(comparison):
    """The ensemble's (or run's) band over maturity time T with every photo placed on it, the (n, v, D, λ) map,
    and the first placed photo's histograms against the run's at the same T.

    Top row: n, v, D, λ against T (linear up to the first step of T and
    logarithmic beyond when the transient is short), the members as thin lines, their mean and ±1
    standard deviation between seeds shaded; every photo is a horizontal line at
    its value over its T range with a star at its nearest T and the placement's
    σ as error bar, or, when no maturity is placed (before, beyond, off), a
    dashed line across the whole band; a photo's D and λ also show, as a wide pale
    bar (shaded band), their range up to D_upper and lambda_upper, which the
    placement matches. Middle row: the band's mean in the
    paper's 3-D view (n, v, λ), coloured by T, and its projections (n, v) with
    v = 2n, (n, λ), (λ, D), with every photo, its 95 % intervals and (pale) the
    reach of its D and λ ranges. Bottom
    row: the junction angles and λ_N of the first placed photo (the first photo
    when none is placed) against the saved mosaic of a member nearest to its T
    (which member, cycle and T are in the titles), and every photo's placement
    with its file name in full.
    """
    from .compare import LOCALISED, Observation

    obs = [s for s in comparison.sources if isinstance(s, Observation)]
    bands = list({b.name: b for b in comparison.bands}.values())
    fig = _figure(18, 12.5)
    grid = fig.add_gridspec(3, 4)
    t_axes = [fig.add_subplot(grid[0, i]) for i in range(4)]
    ax3 = fig.add_subplot(grid[1, 0], projection="3d")
    axes = [fig.add_subplot(grid[1, i]) for i in (1, 2, 3)]
    ax_ang, ax_lam = fig.add_subplot(grid[2, 0]), fig.add_subplot(grid[2, 1])
    ax_txt = fig.add_subplot(grid[2, 2:])
    ax_txt.axis("off")
    for i, band in enumerate(bands):
        _draw_band(t_axes, band)
        m = band.mean
        ax3.plot(m["n"], m["v"], m["lambda"], color="0.6", lw=0.8)
        sc = ax3.scatter(m["n"], m["v"], m["lambda"], c=band.T, cmap="viridis", s=6)
        for ax, (x, y) in zip(axes, _PAIRS):
            ax.plot(m[x], m[y], color="0.6", lw=0.8, zorder=1)
            ax.scatter(m[x], m[y], c=band.T, cmap="viridis", s=8, zorder=2)
            ax.annotate(f"start ({band.time} {band.T[0]:.3g})", (m[x][0], m[y][0]), fontsize=7, color="0.3")
            ax.annotate(f"end ({band.time} {band.T[-1]:.3g})", (m[x][-1], m[y][-1]), fontsize=7, color="0.3")
        if i == 0:
            fig.colorbar(sc, ax=ax3, shrink=0.6, label=band.time, pad=0.1)
    positive = np.concatenate([b.T[b.T > 0] for b in bands]) if bands else np.zeros(0)
    if len(positive) and positive.max() > 30 * positive.min():  # a short transient: T on a log axis beyond one step
        for ax in t_axes:
            ax.set_xscale("symlog", linthresh=float(positive.min()), linscale=0.5)
    colors = dict(zip([o.name for o in obs], _colors(len(obs))))
    for p in comparison.placements:
        col = colors.get(p["observation"], "tab:red")
        for ax, k in zip(t_axes, PLACEMENT_KEYS):
            d = p["differences"].get(k)
            if d is None:
                continue
            width = p["uncertainty"]["per_metric"][k].get("localisation", 0.0)
            if p["position"] == "within":
                lo, hi = p["T_range"]
                ax.hlines(d["observation"], lo, hi, color=col, lw=2.0, zorder=4)
                ax.errorbar([p["nearest_T"]], [d["observation"]], yerr=[d["sigma"]], color=col, marker="*", ms=10,
                            capsize=3, zorder=5)
                if width > 0:   # the range of D or λ that the nodes' localisation error allows (docs/compare.md)
                    ax.vlines(p["nearest_T"], d["observation"], d["observation"] + width, color=col, lw=6,
                              alpha=0.3, zorder=4)
            else:
                ax.axhline(d["observation"], color=col, ls="--", lw=1.0, zorder=4)
                if width > 0:
                    ax.axhspan(d["observation"], d["observation"] + width, color=col, alpha=0.12, lw=0, zorder=1)
    for o in obs:
        col = colors[o.name]
        v = o.values
        ax3.scatter([v["n"]], [v["v"]], [v["lambda"]], color=col, s=40, marker="*", depthshade=False)
        for ax, (x, y) in zip(axes, _PAIRS):
            if not (np.isfinite(v.get(x, np.nan)) and np.isfinite(v.get(y, np.nan))):
                continue
            ax.errorbar([v[x]], [v[y]], xerr=_err(o, x), yerr=_err(o, y), color=col, marker="*", ms=10, capsize=3,
                        zorder=3, label=_label(o.name))
            ends = [v.get(LOCALISED[k], v[k]) if k in LOCALISED else v[k] for k in (x, y)]
            if all(np.isfinite(e) for e in ends) and ends != [v[x], v[y]]:   # to the error-free ends of D and λ
                ax.plot([v[x], ends[0]], [v[y], ends[1]], color=col, lw=6, alpha=0.3, solid_capstyle="butt", zorder=2)
    ax3.set_xlabel("n")
    ax3.set_ylabel("v")
    ax3.set_zlabel("λ")
    ax3.set_title("(n, v, λ)", fontsize=10)
    for ax, (x, y) in zip(axes, _PAIRS):
        ax.set_xlabel(_LABEL[x])
        ax.set_ylabel(_LABEL[y])
    nn = np.linspace(1.8, 3.2, 2)
    axes[0].plot(nn, 2 * nn, ls=":", color="k", lw=0.8, label="v = 2n")
    axes[0].legend(fontsize=7, loc="best")
    if bands:
        t_axes[0].legend(fontsize=7, loc="best")
    _histograms(comparison, obs, colors, ax_ang, ax_lam)
    _placement_text(comparison, colors, ax_txt)
    return fig


PLACEMENT_KEYS = ("n", "v", "D", "lambda")
_PAIRS = (("n", "v"), ("n", "lambda"), ("lambda", "D"))


def _histograms(comparison, obs, colors, ax_ang, ax_lam) -> None:
    """The junction angles and λ_N of the first placed photo against the run's saved mosaic nearest its T."""
    placements = comparison.placements
    if not placements:
        for ax in (ax_ang, ax_lam):
            ax.axis("off")
        return
    i = next((k for k, p in enumerate(placements) if p["position"] == "within"), 0)
    p = placements[i]
    o = next(s for s in obs if s.name == p["observation"])
    snap = comparison.snapshot_observation(i)
    col = colors[o.name]
    at = "at its placed T" if p["position"] == "within" else f"at the closest T (no maturity placed: {p['position']})"
    for ax, key, bins, xlabel in ((ax_ang, "junction_angles", np.linspace(0, 200, 41), "junction angle (°)"),
                                  (ax_lam, "lambda_N", np.linspace(0.2, 1.0, 33), "λ_N")):
        ax.hist(o.samples[key], bins=bins, density=True, alpha=0.5, color=col, label=_label(o.name))
        if snap is not None:
            ax.hist(snap.samples[key], bins=bins, density=True, histtype="step", color="0.2", lw=1.2,
                    label=_label(snap.name))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("density")
        ax.legend(fontsize=6, loc="upper left")
    title = (f"{_label(o.name)} {at};\nrun: " + (_label(snap.name) if snap is not None else "no saved mosaic")
             + f" (photo placed at {p['time']} {p['closest_T']:.4g})")
    ax_ang.set_title(title, fontsize=7)
    ax_lam.set_title(title, fontsize=7)


def _placement_text(comparison, colors, ax) -> None:
    """Every placement, one line each, with the photo's file name in full, in its colour."""
    lines = []
    for p in comparison.placements:
        t = p["time"]
        if p["position"] == "within":
            what = f"within: {t} {p['nearest_T']:.3g} [{p['T_range'][0]:.3g}, {p['T_range'][1]:.3g}]"
        else:
            what = f"{p['position']}: no maturity placed (closest {t} {p['closest_T']:.3g})"
        lines.append((f"{_label(p['observation'])}  vs  {_label(p['run'])}: {what}, χ² = {p['chi2']:.1f}"
                      + (" (with systematics)" if p["systematics"] else ""), colors.get(p["observation"], "k")))
    size = 8 if len(lines) <= 14 else max(4, int(8 * 14 / len(lines)))
    step = 1.0 / max(len(lines) + 1, 15)
    for k, (text, col) in enumerate(lines):
        ax.text(0.0, 1.0 - k * step, text, va="top", fontsize=size, family="monospace", color=col,
                transform=ax.transAxes)


def _err(o, key):
    ci = o.ci.get(key)
    v = o.values.get(key)
    if not ci or ci[0] is None or v is None:
        return None
    return np.array([[max(v - ci[0], 0.0)], [max(ci[1] - v, 0.0)]])
