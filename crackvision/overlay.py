"""Overlays: a photo (or a bare mosaic) with the measured network drawn on it.

:func:`draw_overlay` draws, with matplotlib, the paper's figures for any mosaic:
interior cells outlined in yellow and border cells shaded; the interior junctions
coloured by type (T blue, Y orange, X magenta); the cell centroids; the centroid
triangles with their circumcircles, green when empty and red when another
centroid lies inside; the centroidal Voronoi diagram (core edges) dashed; and an
arrow where the Hausdorff distance d_H is attained. :func:`write_overlay` saves it
as a PNG, atomically.
"""

from __future__ import annotations

import io as _io
import os

import numpy as np

__all__ = ["draw_overlay", "overlay_png", "write_overlay"]

TYPE_COLOURS = {"T": "#1f77ff", "Y": "#ff8c00", "X": "#ff00ff"}


GENERATION_COLOURS = {0: "deepskyblue", 1: "yellow", 2: "orange", 3: "magenta", 4: "white"}


def draw_overlay(mosaic, *, image=None, pixel_size: float = 1.0, tau: float = 10.0, ax=None,
                 circles: bool | None = None, title: str | None = None, network=None):
    """Draw a mosaic (optionally over its photo) on a matplotlib axes.

    Parameters
    ----------
    mosaic : Mosaic
        In the photo's coordinates (x = column, y = row) if `image` is given.
    image : (H, W) array, optional
        The photo, shown in grey under the network.
    pixel_size : float
        Mosaic units per photo pixel (the ``scale`` the photo was measured with).
    tau : float
        Corner tolerance for the junction types.
    ax : matplotlib Axes, optional
    circles : bool, optional
        Draw the circumcircles of the centroid triangles (default: when there are
        at most 300 triangles, so that dense scenes stay readable).
    title : str, optional
    network : crackvision.image.network.CrackNetwork, optional
        The mosaic's traced cracks: the edges are drawn along them, coloured by
        crack generation (yellow the first, then orange, magenta, ...).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from crackvision.synth import hexagon_lattice
    >>> fig = draw_overlay(hexagon_lattice(5, 5))
    >>> len(fig.axes)
    1
    """
    from matplotlib.figure import Figure
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle, Polygon as MplPolygon

    from .errors import MosaicError
    from .metrics import delaunay_emptiness, hausdorff_to_voronoi, junction_types

    x0, y0, x1, y1 = mosaic.domain.bounds
    if ax is None:
        width = 9.0
        height = max(2.0, min(14.0, width * (y1 - y0) / max(x1 - x0, 1e-9)))
        # a Figure of its own, not pyplot's: the caller's backend and figures are left alone
        fig = Figure(figsize=(width, height))
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    yflip = image is not None or mosaic.units == "px"
    if image is not None:
        h, w = np.asarray(image).shape[:2]
        k = float(pixel_size)  # mosaic units per photo pixel (--scale)
        ax.imshow(image, cmap="gray", extent=(0, w * k, h * k, 0), interpolation="antialiased")
        x0, y0, x1, y1 = 0.0, 0.0, w * k, h * k
    inner = mosaic.interior
    P = mosaic.nodes
    lw = max(0.4, 1.6 * 9.0 / max(9.0, np.sqrt(mosaic.n_cells)))
    polys = [MplPolygon(P[mosaic.cell(f)], closed=True) for f in np.flatnonzero(~inner)]
    if polys:
        ax.add_collection(PatchCollection(polys, facecolor=(0.2, 0.6, 1.0, 0.18), edgecolor=(0.3, 0.7, 1.0, 0.9),
                                          linewidths=0.6 * lw))
    ec = mosaic.edge_cells
    e = mosaic.edges
    touches_inner = ((ec >= 0) & inner[np.maximum(ec, 0)]).any(axis=1)
    if network is None:
        segs = np.stack([P[e[:, 0]], P[e[:, 1]]], axis=1)
        ax.add_collection(LineCollection(segs[touches_inner], colors="yellow", linewidths=lw, label="crack edges"))
    else:
        paths = network.paths
        gen = np.asarray(network.generation)
        for g in sorted(set(gen[touches_inner].tolist())):
            sel = np.flatnonzero(touches_inner & (gen == g))
            label = "frame" if g == 0 else ("traced cracks" if gen[touches_inner].max() <= 1 else f"generation {g}")
            ax.add_collection(LineCollection([paths[k] for k in sel], colors=GENERATION_COLOURS[min(g, 4)],
                                             linewidths=lw, label=label))
    cen = mosaic.cell_centroids
    if inner.any():
        try:
            emp = delaunay_emptiness(mosaic)
        except MosaicError:
            emp = None
        if emp is not None and emp.n_triangles:
            tri = cen[emp.triangles]
            colours = np.where(emp.nonempty, "red", "lime")
            closed = np.concatenate([tri, tri[:, :1]], axis=1)
            tri_segs = np.concatenate([closed[:, k:k + 2] for k in range(3)])
            ax.add_collection(LineCollection(tri_segs, colors=np.tile(colours, 3), linewidths=0.5 * lw, alpha=0.8))
            if circles or (circles is None and emp.n_triangles <= 300):
                finite = np.isfinite(emp.radii)
                cs = [Circle(c, r) for c, r in zip(emp.centers[finite], emp.radii[finite])]
                ax.add_collection(PatchCollection(cs, facecolor="none", edgecolor=colours[finite],
                                                  linewidths=0.4 * lw, alpha=0.6))
        try:
            h = hausdorff_to_voronoi(mosaic)
        except MosaicError:
            h = None
        if h is not None:
            ax.add_collection(LineCollection(h.voronoi_segments, colors="white", linewidths=0.7 * lw,
                                             linestyles=(0, (3, 3)), alpha=0.9))
            a, b = h.location
            ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="->", color="red", lw=1.5 * lw))
            ax.annotate(f"d_H = {h.d_H:.3g} {mosaic.units}", xy=a, xytext=(6, 6), textcoords="offset points",
                        color="red", fontsize=8, fontweight="bold")
        ax.plot(cen[inner, 0], cen[inner, 1], "o", color="cyan", ms=max(1.0, 1.8 * lw), mec="k", mew=0.3)
        types = junction_types(mosaic, tau=tau)
        nodes = mosaic.interior_nodes
        for t, c in TYPE_COLOURS.items():
            sel = nodes & (types == t)
            if sel.any():
                ax.plot(P[sel, 0], P[sel, 1], "o", color=c, ms=max(1.5, 2.6 * lw), mec="k", mew=0.3,
                        label=f"{t} ({int(sel.sum())})")
    ax.set_xlim(x0, x1)
    ax.set_ylim((y1, y0) if yflip else (y0, y1))
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.7)
    fig.tight_layout()
    return fig


def overlay_png(result, *, dpi: int | None = None, tau: float | None = None) -> bytes:
    """The overlay of a :class:`~crackvision.measure.MeasureResult` (or a Mosaic) as PNG bytes."""
    from .mosaic import Mosaic

    pixel_size = 1.0
    if isinstance(result, Mosaic):
        mosaic, image, title, tau_ = result, None, None, 10.0 if tau is None else tau
    else:
        mosaic, image = result.mosaic, result.image
        pixel_size = float(result.info.get("scale", 1.0)) if result.info else 1.0
        d = result.metrics.to_dict()
        tau_ = result.params.get("tau_deg", 10.0) if tau is None else tau
        name = os.path.basename(str(result.source))
        title = (f"{name}: n={d['n']:.3f} v={d['v']:.3f} D={d['D']:.3f} λ={d['lambda']:.3f} "
                 f"p={d['p']:.3f} cells={d['cells']}") if d["n"] is not None and d["p"] is not None else name
    network = None if isinstance(result, Mosaic) else getattr(result, "network", None)
    fig = draw_overlay(mosaic, image=image, pixel_size=pixel_size, tau=tau_, title=title, network=network)
    if dpi is None:
        w = image.shape[1] if image is not None else 900
        dpi = int(np.clip(w / 9.0, 100, 200))
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def write_overlay(result, path, *, dpi: int | None = None, tau: float | None = None):
    """Save the overlay of a :class:`~crackvision.measure.MeasureResult` (or a Mosaic) as a PNG, atomically.

    Examples
    --------
    >>> import os, tempfile
    >>> from crackvision.synth import square_lattice
    >>> p = write_overlay(square_lattice(4, 4), os.path.join(tempfile.mkdtemp(), "o.png"))
    >>> os.path.getsize(p) > 0
    True
    """
    from .io import atomic_write

    data = overlay_png(result, dpi=dpi, tau=tau)
    with atomic_write(path, "wb") as fh:
        fh.write(data)
    return path
