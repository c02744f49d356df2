"""Figures for papers: the (n, v, D, λ) map of a comparison.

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


_PAIRS = (("n", "v"), ("n", "lambda"), ("v", "lambda"), ("lambda", "D"))
_LABEL = {"n": "n", "v": "v", "D": "D", "lambda": "λ"}


def figure_comparison(comparison):
    """The runs' trajectories in (n, v, D, λ) with each observation on them, and its distributions.

    Top left: the trajectory in 3-D (n, v, λ), coloured by cycle; then its 2-D
    projections (n, v) with the line v = 2n, (n, λ), (v, λ), (λ, D). Each
    observation is a point with its 95 % confidence intervals as error bars.
    Bottom right: the first observation's junction-angle and λ_N distributions
    against the run's at the nearest cycle (the angles from the trajectory, λ_N
    from the saved mosaic nearest to that cycle).
    """
    from .compare import Observation, Trajectory
    from . import metrics as M

    runs = [s for s in comparison.sources if isinstance(s, Trajectory)]
    obs = [s for s in comparison.sources if isinstance(s, Observation)]
    fig = _figure(16, 7.5)
    grid = fig.add_gridspec(2, 4)
    ax3 = fig.add_subplot(grid[0, 0], projection="3d")
    axes = [fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[0, 2]), fig.add_subplot(grid[0, 3]),
            fig.add_subplot(grid[1, 0])]
    ax_ang, ax_lam = fig.add_subplot(grid[1, 1]), fig.add_subplot(grid[1, 2])
    ax_txt = fig.add_subplot(grid[1, 3])
    ax_txt.axis("off")
    cmap = "viridis"
    for r in runs:
        t = r.table
        ok = np.isfinite(t["n"]) & np.isfinite(t["v"]) & np.isfinite(t["lambda"])
        ax3.plot(t["n"][ok], t["v"][ok], t["lambda"][ok], color="0.6", lw=0.8)
        sc = ax3.scatter(t["n"][ok], t["v"][ok], t["lambda"][ok], c=r.cycles[ok], cmap=cmap, s=6)
        for ax, (x, y) in zip(axes, _PAIRS):
            good = np.isfinite(t[x]) & np.isfinite(t[y])
            ax.plot(t[x][good], t[y][good], color="0.6", lw=0.8, zorder=1)
            ax.scatter(t[x][good], t[y][good], c=r.cycles[good], cmap=cmap, s=8, zorder=2)
            ax.annotate("start", (t[x][good][0], t[y][good][0]), fontsize=7, color="0.3")
            ax.annotate("end", (t[x][good][-1], t[y][good][-1]), fontsize=7, color="0.3")
    if runs:
        fig.colorbar(sc, ax=ax3, shrink=0.6, label="cycle", pad=0.1)
    colors = ["tab:red", "tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown"]
    for k, o in enumerate(obs):
        col = colors[k % len(colors)]
        v = o.values
        ax3.scatter([v["n"]], [v["v"]], [v["lambda"]], color=col, s=40, marker="*", depthshade=False)
        for ax, (x, y) in zip(axes, _PAIRS):
            if not (np.isfinite(v.get(x, np.nan)) and np.isfinite(v.get(y, np.nan))):
                continue
            xe = _err(o, x)
            ye = _err(o, y)
            ax.errorbar([v[x]], [v[y]], xerr=xe, yerr=ye, color=col, marker="*", ms=10, capsize=3, zorder=3,
                        label=_short(o.name))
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
    placement = comparison.placements[0] if comparison.placements else None
    if placement is not None:
        run = next(r for r in runs if r.name == placement["run"])
        o = next(s for s in obs if s.name == placement["observation"])
        cyc = placement["nearest_cycle"]
        row = int(np.flatnonzero(run.cycles == cyc)[0])
        edges = run.angle_bin_edges
        if len(edges) > 1 and run.angle_counts.shape[1]:
            counts = run.angle_counts[row].astype(float)
            width = np.diff(edges)
            dens = counts / max(counts.sum(), 1) / width
            ax_ang.stairs(dens, edges, color="0.3", label=f"run, cycle {cyc}")
            ax_ang.hist(o.samples["junction_angles"], bins=edges, density=True, alpha=0.5, color="tab:red",
                        label=_short(o.name))
            ax_ang.set_xlim(0, 200)
        ax_ang.set_xlabel("junction angle (°)")
        ax_ang.set_ylabel("density")
        ax_ang.legend(fontsize=7)
        snap_cycle, snap_path = run.nearest_snapshot(cyc)
        from .io import read_mosaic

        snap = read_mosaic(snap_path)
        lam_run = M.cell_roundness(snap)[snap.interior]
        bins = np.linspace(0.2, 1.0, 33)
        ax_lam.hist(lam_run, bins=bins, density=True, histtype="step", color="0.3", label=f"run, cycle {snap_cycle}")
        ax_lam.hist(o.samples["lambda_N"], bins=bins, density=True, alpha=0.5, color="tab:red", label=_short(o.name))
        ax_lam.set_xlabel("λ_N")
        ax_lam.legend(fontsize=7)
        text = (f"{_short(o.name)}\nnearest cycle {cyc}\nconsistent range {placement['cycle_range'][0]}–"
                f"{placement['cycle_range'][1]} of {placement['run_cycles'][1]}\n{placement['position']}\n"
                f"χ² = {placement['chi2']:.1f} ({placement['dof']} dof), p = {placement['p_value']:.2g}")
        ax_txt.text(0.0, 1.0, text, va="top", fontsize=9, family="monospace", transform=ax_txt.transAxes)
    else:
        for ax in (ax_ang, ax_lam):
            ax.axis("off")
    return fig


def _err(o, key):
    ci = o.ci.get(key)
    v = o.values.get(key)
    if not ci or ci[0] is None or v is None:
        return None
    return np.array([[max(v - ci[0], 0.0)], [max(ci[1] - v, 0.0)]])


def _short(name: str, width: int = 28) -> str:
    name = str(name)
    return name if len(name) <= width else "…" + name[-(width - 1):]
