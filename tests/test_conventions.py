"""The ecosystem's conventions: the caller's matplotlib left alone, licence and citation files, typing marker."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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
