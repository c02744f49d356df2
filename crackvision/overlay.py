"""Overlays: a photo (or a bare mosaic) with the measured network drawn on it.

:func:`draw_overlay` draws, with matplotlib, the paper's figures for any mosaic:
interior cells outlined in yellow and border cells shaded; the interior junctions
coloured by type (T blue, Y orange, X magenta); the cell centroids; the centroid
triangles with their circumcircles, green when empty and red when another
centroid lies inside; the Voronoi diagram of the centroids (core edges) in white
dashes outlined in black; and an arrow where the Hausdorff distance d_H is
attained. A legend under the axes names each kind of mark drawn, with its count
(cells of each class, empty and non-empty triangles as p = k/n, junctions of each
type); marks not drawn are not listed. :func:`write_overlay` saves it as a PNG,
atomically.
"""

from __future__ import annotations

import io as _io
import os

import numpy as np

__all__ = ["draw_overlay", "overlay_png", "write_overlay"]

TYPE_COLOURS = {"T": "#1f77ff", "Y": "#ff8c00", "X": "#ff00ff"}


GENERATION_COLOURS = {0: "deepskyblue", 1: "yellow", 2: "orange", 3: "magenta", 4: "white"}


def draw_overlay(mosaic, *, image=None, pixel_size: float = 1.0, tau: float = 10.0, ax=None,
                 circles: bool | None = None, title: str | None = None, network=None, set_aside=None,
                 untraced=None):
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
    set_aside : (F,) bool, optional
        Cells not measured although away from the frame (a packing's cells off its
        lattice): shaded apart from the border cells, with their own legend entry.
    untraced : (K, 2) array, optional
        Line evidence the network does not trace (``info["untraced_evidence"]`` of
        :func:`~crackvision.image.extract_mosaic`, in the mosaic's units): drawn as
        red dots, where cracks a person would see are not on the cells' boundaries.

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
    from matplotlib.legend_handler import HandlerTuple

    from .errors import MosaicError
    from .metrics import delaunay_emptiness, hausdorff_to_voronoi

    x0, y0, x1, y1 = mosaic.domain.bounds
    if ax is None:
        width = 9.0
        height = max(2.0, min(14.0, width * (y1 - y0) / max(x1 - x0, 1e-9)))
        # a Figure of its own, not pyplot's: the caller's backend and figures are left alone
        fig = Figure(figsize=(width, height + (0.3 if title else 0.0)))
        ax = fig.add_subplot()
        own = True
    else:
        fig, own = ax.figure, False
    yflip = image is not None or mosaic.units == "px"
    if image is not None:
        h, w = np.asarray(image).shape[:2]
        k = float(pixel_size)  # mosaic units per photo pixel (--scale)
        ax.imshow(image, cmap="gray", extent=(0, w * k, h * k, 0), interpolation="antialiased")
        x0, y0, x1, y1 = 0.0, 0.0, w * k, h * k
    inner = mosaic.interior
    lw = max(0.4, 1.6 * 9.0 / max(9.0, np.sqrt(mosaic.n_cells)))
    legend = _cells(ax, mosaic, lw, set_aside) + _cracks(ax, mosaic, network, lw) + _untraced(ax, untraced, lw)
    if inner.any():
        try:
            emp = delaunay_emptiness(mosaic)
        except MosaicError:
            emp = None
        if emp is not None and emp.n_triangles:
            legend += _triangles(ax, mosaic.cell_centroids, emp, lw, circles)
        try:
            hd = hausdorff_to_voronoi(mosaic)
        except MosaicError:
            hd = None
        if hd is not None:
            legend += _hausdorff(ax, hd, mosaic.units, lw)
        legend += _nodes(ax, mosaic, tau, lw)
    ax.set_xlim(x0, x1)
    ax.set_ylim((y1, y0) if yflip else (y0, y1))
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9, wrap=True)
    if legend:
        handles, labels = zip(*legend)
        if own:   # taller by the legend's rows under the axes
            rows = -(-len(legend) // LEGEND_COLUMNS)
            fig.set_size_inches(fig.get_figwidth(), fig.get_figheight() + LEGEND_ROW * rows + 0.3)
        # under the axes, so no mark is hidden; dark, so white, yellow and lime marks show
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.01), ncol=LEGEND_COLUMNS, fontsize=7,
                  facecolor="0.3", edgecolor="0.3", framealpha=1.0, labelcolor="white",
                  handler_map={tuple: HandlerTuple(ndivide=None)})
    fig.tight_layout()
    return fig


LEGEND_COLUMNS = 2
LEGEND_ROW = 0.2   # inches per legend row (fontsize 7)


def _cells(ax, mosaic, lw, set_aside=None) -> list:
    """Shade the cells not measured (border cells, and cells set aside away from the frame); their legend entries."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Patch, Polygon as MplPolygon

    inner = mosaic.interior
    aside = np.zeros_like(inner) if set_aside is None else np.asarray(set_aside, bool) & ~inner
    out = []
    if inner.any():
        out.append((Patch(facecolor="0.85", edgecolor="yellow"), f"interior cell, measured ({int(inner.sum())})"))
    for which, fill, opaque, label in ((~inner & ~aside, BORDER_FILL, BORDER_FILL_OPAQUE,
                                        "border cell (touches the frame), not measured"),
                                       (aside, ASIDE_FILL, ASIDE_FILL_OPAQUE, "cell set aside (off the packing's "
                                                                              "lattice), not measured")):
        polys = [MplPolygon(mosaic.nodes[mosaic.cell(f)], closed=True) for f in np.flatnonzero(which)]
        if polys:
            ax.add_collection(PatchCollection(polys, facecolor=fill, edgecolor=BORDER_EDGE, linewidths=0.6 * lw))
            out.append((Patch(facecolor=opaque, edgecolor=BORDER_EDGE), f"{label} ({len(polys)})"))
    return out


BORDER_FILL = (0.2, 0.6, 1.0, 0.18)
BORDER_FILL_OPAQUE = (0.856, 0.928, 1.0)   # BORDER_FILL over white, for the legend's dark frame
ASIDE_FILL = (1.0, 0.45, 0.1, 0.22)
ASIDE_FILL_OPAQUE = (1.0, 0.879, 0.802)    # ASIDE_FILL over white
BORDER_EDGE = (0.3, 0.7, 1.0, 0.9)


def _cracks(ax, mosaic, network, lw) -> list:
    """The crack edges of the interior cells (along the traced cracks, by generation, if `network`)."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    inner = mosaic.interior
    P = mosaic.nodes
    ec = mosaic.edge_cells
    e = mosaic.edges
    touches_inner = ((ec >= 0) & inner[np.maximum(ec, 0)]).any(axis=1)
    if network is None:
        if not touches_inner.any():
            return []
        segs = np.stack([P[e[:, 0]], P[e[:, 1]]], axis=1)
        ax.add_collection(LineCollection(segs[touches_inner], colors="yellow", linewidths=lw))
        return [(Line2D([], [], color="yellow", lw=1.5), "crack edge of an interior cell")]
    out = []
    paths = network.paths
    gen = np.asarray(network.generation)
    for g in sorted(set(gen[touches_inner].tolist())):
        sel = np.flatnonzero(touches_inner & (gen == g))
        label = ("frame of the photo" if g == 0 else
                 ("traced crack" if gen[touches_inner].max() <= 1 else f"traced crack, generation {g}"))
        ax.add_collection(LineCollection([paths[k] for k in sel], colors=GENERATION_COLOURS[min(g, 4)],
                                         linewidths=lw))
        out.append((Line2D([], [], color=GENERATION_COLOURS[min(g, 4)], lw=1.5), label))
    return out


def _untraced(ax, points, lw) -> list:
    """The line evidence the network leaves untraced, as dots; its legend entry."""
    from matplotlib.lines import Line2D

    if points is None or len(points) == 0:
        return []
    p = np.asarray(points)
    ax.scatter(p[:, 0], p[:, 1], s=max(1.0, (2.0 * lw) ** 2), color=UNTRACED_COLOUR, marker="s", linewidths=0)
    return [(Line2D([], [], color=UNTRACED_COLOUR, marker="s", ls="", ms=4),
             f"line evidence not traced, not on a cell boundary ({len(p)} px)")]


UNTRACED_COLOUR = (1.0, 0.1, 0.1)


def _triangles(ax, cen, emp, lw, circles) -> list:
    """The Delaunay triangles of the centroids and (if `circles`) their circumcircles, by emptiness."""
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    tri = cen[emp.triangles]
    colours = np.where(emp.nonempty, "red", "lime")
    closed = np.concatenate([tri, tri[:, :1]], axis=1)
    tri_segs = np.concatenate([closed[:, k:k + 2] for k in range(3)])
    ax.add_collection(LineCollection(tri_segs, colors=np.tile(colours, 3), linewidths=0.5 * lw, alpha=0.8))
    drawn = bool(circles or (circles is None and emp.n_triangles <= 300))
    if drawn:
        finite = np.isfinite(emp.radii)
        cs = [Circle(c, r) for c, r in zip(emp.centers[finite], emp.radii[finite])]
        ax.add_collection(PatchCollection(cs, facecolor="none", edgecolor=colours[finite],
                                          linewidths=0.4 * lw, alpha=0.6))
    out = []
    what = "centroid triangle + circumcircle" if drawn else "centroid triangle"
    nonempty = np.asarray(emp.nonempty, bool)
    for colour, sel, label in (("lime", ~nonempty, f"{what}: empty ({int((~nonempty).sum())})"),
                               ("red", nonempty, f"{what}: holds another centroid, p = {int(nonempty.sum())}"
                                                 f"/{emp.n_triangles}")):
        if sel.any():
            line = Line2D([], [], color=colour, lw=1.0)
            ring = Line2D([], [], color=colour, marker="o", mfc="none", ms=9, ls="none")
            out.append(((line, ring) if drawn else line, label))
    return out


def _hausdorff(ax, hd, units, lw) -> list:
    """The Voronoi diagram of the centroids (dashed) and the arrow where d_H is attained."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    from matplotlib import patheffects

    # white dashes outlined in black, visible on light ground and on dark cracks alike
    outline = [patheffects.withStroke(linewidth=1.4 * lw, foreground="k")]
    ax.add_collection(LineCollection(hd.voronoi_segments, colors="white", linewidths=0.7 * lw,
                                     linestyles=(0, (3, 3)), alpha=0.9, path_effects=outline))
    a, b = hd.location
    span = float(np.ptp(hd.voronoi_segments.reshape(-1, 2), axis=0).max()) if len(hd.voronoi_segments) else 1.0
    zero = hd.d_H <= 1e-9 * span   # rounding noise of a mosaic that is its own Voronoi diagram
    if not zero:
        ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="->", color="red", lw=1.5 * lw))
    # the label on the side of the arrow towards the middle of the mosaic, so it stays inside the figure
    left = a[0] > float(np.mean(hd.voronoi_segments[..., 0])) if len(hd.voronoi_segments) else False
    value = "0" if zero else f"{hd.d_H:.3g}" + ("" if units == "1" else f" {units}")
    ax.annotate(f"d_H = {value}", xy=a, xytext=(-6 if left else 6, 6), textcoords="offset points",
                ha="right" if left else "left", color="red", fontsize=8, fontweight="bold")
    out = [(Line2D([], [], color="white", lw=1.0, ls=(0, (3, 3)), path_effects=outline),
            "Voronoi diagram of the centroids")]
    if not zero:
        out.append((Line2D([0, 1], [0, 0], color="red", lw=1.5, marker=">", markevery=[1]),
                    "d_H: farthest crack point → nearest Voronoi point"))
    return out


def _nodes(ax, mosaic, tau, lw) -> list:
    """The centroids of the interior cells and the interior junctions, coloured by type."""
    from matplotlib.lines import Line2D

    from .metrics import junction_types

    inner = mosaic.interior
    cen = mosaic.cell_centroids
    P = mosaic.nodes
    ax.plot(cen[inner, 0], cen[inner, 1], "o", color="cyan", ms=max(1.0, 1.8 * lw), mec="k", mew=0.3)
    out = [(Line2D([], [], color="cyan", marker="o", ls="none", mec="k", mew=0.3, ms=5), "centroid of an interior cell")]
    types = junction_types(mosaic, tau=tau)
    nodes = mosaic.interior_nodes
    for t, c in TYPE_COLOURS.items():
        sel = nodes & (types == t)
        if sel.any():
            ax.plot(P[sel, 0], P[sel, 1], "o", color=c, ms=max(1.5, 2.6 * lw), mec="k", mew=0.3)
            out.append((Line2D([], [], color=c, marker="o", ls="none", mec="k", mew=0.3, ms=6),
                        f"{t} junction: {JUNCTION_MEANING[t].format(tau=tau)} ({int(sel.sum())})"))
    return out


JUNCTION_MEANING = {"T": "one angle within {tau:g}° of 180°", "Y": "three corners", "X": "four or more cells"}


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
    info = {} if isinstance(result, Mosaic) or not result.info else result.info
    fig = draw_overlay(mosaic, image=image, pixel_size=pixel_size, tau=tau_, title=title, network=network,
                       set_aside=info.get("off_lattice"), untraced=info.get("untraced_evidence"))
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
