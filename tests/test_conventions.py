"""The ecosystem's conventions: the caller's matplotlib left alone, licence and citation files, typing marker."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parent.parent


def test_overlays_and_figures_leave_the_callers_backend_and_figures_alone():
    # a notebook's backend (here matplotlib's non-interactive 'template') must survive an overlay
    code = (
        "import matplotlib; matplotlib.use('template')\n"
        "import matplotlib.pyplot as plt\n"
        "plt.figure()\n"
        "from crackvision.synth import hexagon_lattice\n"
        "from crackvision.overlay import draw_overlay, overlay_png\n"
        "m = hexagon_lattice(4, 4)\n"
        "fig = draw_overlay(m); png = overlay_png(m)\n"
        "print(matplotlib.get_backend(), len(plt.get_fignums()), png[:4] == b'\\x89PNG')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": "", "MPLBACKEND": ""}, check=True)
    assert out.stdout.split() == ["template", "1", "True"]


def test_licence_citation_and_typing_marker_ship():
    assert "MIT License" in (ROOT / "LICENSE").read_text()
    cff = (ROOT / "CITATION.cff").read_text()
    assert "cff-version:" in cff and "2305.01991" in cff   # the project and the paper it implements
    assert (ROOT / "crackvision" / "py.typed").exists()


def test_networkx_graphs_of_a_square_grid():
    import networkx as nx

    from crackvision.graphs import cell_graph, crack_graph
    from crackvision.synth import square_lattice

    m = square_lattice(3, 3)
    side = float(np.sqrt(m.cell_areas[0]))
    cracks = crack_graph(m)
    # a 3 x 3 grid of squares: 4 x 4 junctions, 2 * 3 * 4 edges, Euler V - E + F = 1
    assert (cracks.number_of_nodes(), cracks.number_of_edges()) == (16, 24)
    assert cracks.number_of_nodes() - cracks.number_of_edges() + m.n_cells == 1
    assert nx.is_connected(cracks)
    centre = [i for i, d in cracks.nodes(data=True) if d["junction"] == "X"]
    assert len(centre) == 4   # the inner crossings, where four cells meet
    cells = cell_graph(m)
    # rook adjacency: 2 * 3 * 2 shared sides, each one square side long
    assert cells.number_of_edges() == 12
    assert np.allclose([d["length"] for *_, d in cells.edges(data=True)], side)
    assert sorted(d for _, d in cells.degree()) == [2] * 4 + [3] * 4 + [4]
    # Mosaic.to_networkx is the crack graph, attributes and all
    g = m.to_networkx()
    assert dict(g.nodes(data=True)) == dict(cracks.nodes(data=True))
    assert {frozenset((u, v)): d for u, v, d in g.edges(data=True)} == \
        {frozenset((u, v)): d for u, v, d in cracks.edges(data=True)}


def test_the_core_never_imports_the_simulator_except_the_command_line():
    """sim/ imports crackvision; crackvision reads what sim writes (trajectory.csv, ensemble.json) through its own
    readers and imports sim only in cli.py, lazily, for the simulate command."""
    import ast

    offenders = []
    for path in sorted((ROOT / "crackvision").rglob("*.py")):
        if path.name == "cli.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            offenders += [f"{path.relative_to(ROOT)}:{node.lineno} {n}" for n in names if n.split(".")[0] == "sim"]
    assert offenders == []
