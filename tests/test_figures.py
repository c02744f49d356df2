"""Figures a reader understands without the docs: every mark in the overlay's legend, no text cut.

The text check draws each figure with the Agg renderer and asks every text artist
(titles, labels, legend entries, annotations) for its window extent, which must lie
inside the figure's pixel box.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text

from crackvision.measure import measure
from crackvision.overlay import draw_overlay
from crackvision.render import render_mosaic
from crackvision.synth import hexagon_lattice, poisson_voronoi
from sim import run_simulation
from sim.plots import figure_mosaics


def texts_outside(fig) -> list[tuple[str, list[float]]]:
    """(text, extents) of every visible, non-empty text artist not wholly inside the figure."""
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    out = []
    for t in fig.findobj(Text):
        if t.get_visible() and t.get_text():
            b = t.get_window_extent(renderer)
            if b.x0 < 0 or b.y0 < 0 or b.x1 > W or b.y1 > H:
                out.append((t.get_text(), [round(v, 1) for v in b.extents]))
    return out


def test_texts_outside_finds_a_cut_title():
    """The check itself: a title pushed above the figure's top edge is found."""
    fig = draw_overlay(hexagon_lattice(3, 3))
    fig.axes[0].set_title("cut", y=1.5)
    assert [t for t, _ in texts_outside(fig)] == ["cut"]


@pytest.fixture(scope="module")
def photo_result():
    """A synthetic photo of 40 Poisson–Voronoi cells, measured (its overlay has every kind of mark)."""
    img, _ = render_mosaic(poisson_voronoi(40, size=(480, 400), rng=3), crack_width=4, blur=1.0, rng=1)
    return measure(img, n_boot=0, keep_image=True)


def _legend(fig) -> list[str]:
    return [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def test_overlay_of_a_photo_has_no_cut_text(photo_result):
    r = photo_result
    fig = draw_overlay(r.mosaic, image=r.image, title="a title as long as the one overlay_png writes: "
                       "n=2.900 v=4.909 D=0.319 λ=0.628 p=0.304 cells=22", network=r.network)
    assert texts_outside(fig) == []


def test_overlay_legend_names_every_mark_with_counts_from_the_metrics(photo_result):
    """Each class of mark the overlay draws has its entry; counts agree with the measured metrics."""
    r = photo_result
    d = r.metrics.to_dict()
    labels = _legend(draw_overlay(r.mosaic, image=r.image, network=r.network))
    text = "\n".join(labels)
    for mark in ("interior cell", "border cell", "traced crack", "centroid triangle + circumcircle: empty",
                 "centroid triangle + circumcircle: holds another centroid", "Voronoi diagram of the centroids",
                 "d_H:", "centroid of an interior cell"):
        assert mark in text, (mark, labels)
    interior = int(re.search(r"interior cell, measured \((\d+)\)", text).group(1))
    assert interior == d["cells"]
    border = int(re.search(r"border cell .*\((\d+)\)", text).group(1))
    assert interior + border == d["total_cells"]
    # p is the fraction of the centroid triangles whose circumcircle holds another centroid
    k, n = map(int, re.search(r"p = (\d+)/(\d+)", text).groups())
    assert n == d["triangles"] and k / n == pytest.approx(d["p"], abs=1e-12)
    empty = int(re.search(r"circumcircle: empty \((\d+)\)", text).group(1))
    assert empty + k == n
    # the junction entries: one per type present, with the metrics' counts
    found = {m.group(1): int(m.group(2)) for m in re.finditer(r"^([TYX]) junction: .* \((\d+)\)$", text, re.M)}
    assert found == {t: c for t, c in d["junctions"].items() if c}
    assert sum(found.values()) == d["interior_nodes"]


def test_overlay_shades_the_cells_set_aside_apart_from_the_border_cells():
    """Two cells away from the frame set aside (given): their own entry; the border cells keep theirs."""
    m = hexagon_lattice(6, 5)
    inner = m.interior.copy()
    aside = np.flatnonzero(inner)[[0, 3]]
    inner[aside] = False
    assert "set aside" not in "\n".join(_legend(draw_overlay(m.with_interior(inner))))   # not said: not shown
    set_aside = np.zeros(m.n_cells, bool)
    set_aside[aside] = True
    text = "\n".join(_legend(draw_overlay(m.with_interior(inner), set_aside=set_aside)))
    assert int(re.search(r"interior cell, measured \((\d+)\)", text).group(1)) == inner.sum()
    assert int(re.search(r"cell set aside .*\((\d+)\)", text).group(1)) == 2
    assert int(re.search(r"border cell .*\((\d+)\)", text).group(1)) == (~m.interior).sum()


def test_overlay_marks_the_line_evidence_left_untraced():
    """Given (info["untraced_evidence"]): its own entry with the count of pixels drawn; not given, none."""
    m = hexagon_lattice(6, 5)
    assert not any("not traced" in s for s in _legend(draw_overlay(m)))
    pts = np.array([[1.0, 1.0], [1.5, 1.2], [2.0, 1.4]])
    text = "\n".join(_legend(draw_overlay(m, untraced=pts)))
    assert int(re.search(r"line evidence not traced.*\((\d+) px\)", text).group(1)) == 3


def test_overlay_of_a_bare_mosaic_lists_only_what_it_draws():
    """Regular hexagons: every triangle empty (no red entry), only Y junctions, d_H exactly 0."""
    fig = draw_overlay(hexagon_lattice(6, 5))
    labels = _legend(fig)
    assert not any("holds another centroid" in s for s in labels)
    assert [s.split(":")[0] for s in labels if "junction" in s] == ["Y junction"]
    assert "crack edge of an interior cell" in labels
    assert "d_H = 0" in [t.get_text() for t in fig.axes[0].texts]
    assert not any(s.startswith("d_H:") for s in labels)      # no arrow drawn, none in the legend
    assert texts_outside(fig) == []


def test_run_mosaics_figure_has_no_cut_text():
    """The run's mosaics.png: both panel titles (with T, cycle and the metrics) and the note inside the figure."""
    run = run_simulation(n_seeds=30, size=10.0, rng=1, hausdorff=False)
    fig = figure_mosaics(run)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0].startswith("initial") and titles[1].startswith("final")
    assert texts_outside(fig) == []
    assert np.isfinite(run.trajectory["lambda"][-1])
